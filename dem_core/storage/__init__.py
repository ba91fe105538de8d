"""State on disk: the H5MD layout of run and trajectory files, HDF5 helpers, snapshots of a
:class:`~dem_core.Simulation` and trajectory files.
"""
