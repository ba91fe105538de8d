"""The time step and the simulator: the integrator (one step as a fixed sequence of named
phases), the kernel's bundles and entry points, the energy sums, :class:`.simulation.Simulation`
and small builders (a disk on a plate, two disks, a disk against a wall).
"""
