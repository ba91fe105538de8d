"""dem_core: the discrete-element physics of Carvalho & Franklin, PRE 113, 055422 (2026).

Disks with Herman's contact law, Hertz-Mindlin damping and tangential history, frictional lateral
walls, static/dynamic basal friction with a speed threshold, and an oscillating drive on the
intruder. Numba kernels over structure-of-arrays state; no Gymnasium or torch here.

The code is grouped in seven parts, one subpackage each, listed in their order of dependence
(:data:`LAYERS`: a module imports only from its own part or the parts above it):

``support``
    What every part uses and no physics: ``errors``, ``files`` (atomic writes), ``hashing``,
    ``jit`` (the compilation flags, in one place), ``jit_cache``, ``validation`` and ``schema``
    (the input types and their checks), ``notices`` (first-use messages), ``version``.
``physics``
    One function per term of the model (docs/model.md), pure functions of numbers: ``contact``
    (Herman's law, the damping, the tangential spring), ``walls``, ``basal`` (the basal friction
    rules and their names), ``drive`` (the force on the intruder), ``neighbors`` (the neighbour
    list).
``configuration``
    What a simulation is made of: ``presets`` (the shipped files by name), ``timestep`` (the step
    against the contact and Rayleigh times), ``config`` (a validated configuration), ``scenario``
    (a preset, its overrides, the packing and the rules resolved once for a run),
    ``run_defaults`` (the defaults and ranges of a run's settings that every entrance shares),
    ``system`` (the bodies and contact tables of a configuration).
``engine``
    The time step and the simulator: ``layout`` (the kernel arrays' slots and return codes),
    ``forces`` (a step's force phase: contact loops and their tables), ``integrator`` (one step
    as a fixed sequence of phases: neighbour list, forces, drive, basal rule, integration),
    ``kernel`` (its bundles and entry points), ``energy``, ``simulation`` (:class:`Simulation`),
    ``builders`` (small set-ups).
``measurement``
    What is measured on a running simulation: ``observables`` (contact forces, the near-intruder
    observables), ``jam`` (how a run ends), ``minimum_model`` (the natural frequency omega_0).
``storage``
    State on disk: ``h5md`` (the H5MD layout), ``hdf5``, ``snapshot``, ``trajectory``, ``io``.
``preparation``
    Packings: ``packing`` (the preparation protocol), ``cache`` (prepared packings on disk).

The public API is this package's names and the modules of :data:`PUBLIC_MODULES`; the other
modules are the core's inside, which the environment and the agents do not import.
"""

from .configuration.config import ConfigError, SimulationConfig, load_config
from .configuration.disks import disk_mass
from .configuration.system import (
    GRAIN,
    INTRUDER,
    Bodies,
    ContactTable,
    Material,
    System,
    system_from_config,
)
from .engine.builders import disk_against_wall, disk_on_plate, two_disks
from .engine.energy import EnergyReport
from .engine.simulation import Simulation, SimulationError, State, init_state
from .physics.basal import BASAL_RULES
from .support.version import __version__, code_version

#: dem_core's parts (its subpackages) with their modules, in the order of dependence (see the
#: module docstring).
LAYERS = (
    ("support", ("errors", "files", "hashing", "jit", "jit_cache", "validation", "schema",
                 "notices", "version")),
    ("physics", ("contact", "walls", "basal", "drive", "neighbors")),
    ("configuration", ("disks", "presets", "timestep", "config", "run_defaults", "scenario",
                       "system")),
    ("engine", ("layout", "forces", "integrator", "kernel", "energy", "simulation", "builders")),
    ("measurement", ("observables", "jam", "minimum_model")),
    ("storage", ("h5md", "hdf5", "snapshot", "trajectory")),
    ("preparation", ("packing", "cache")),
)  # fmt: skip

#: The modules other packages may import besides ``dem_core`` itself: each is a public API.
PUBLIC_MODULES = (
    "dem_core.physics.basal",  # the basal friction force law (basal_force), the rules' names
    "dem_core.preparation.cache",  # prepared packings on disk (cached_packing, cache_path)
    "dem_core.configuration.config",  # presets and their validation
    "dem_core.configuration.scenario",  # a run's starting point, resolved once (Scenario)
    "dem_core.configuration.run_defaults",  # the defaults and ranges every run entrance shares
    "dem_core.support.files",  # atomic file writes
    "dem_core.storage.h5md",  # the H5MD layout of run and trajectory files
    "dem_core.support.hashing",  # content hashes (run and cache keys)
    "dem_core.storage.snapshot",  # snapshots (save_snapshot, read_snapshot, SnapshotError)
    "dem_core.measurement.jam",  # how a run ends: outcomes, the jam detector
    "dem_core.support.jit",  # compilation flags and cache guard, for kernels built on the core
    "dem_core.engine.kernel",  # the bundles, batch entry point, return codes, ledger slots
    "dem_core.measurement.minimum_model",  # omega_0, the natural frequency
    "dem_core.support.notices",  # first-use messages (a cold compile, a packing prepared)
    "dem_core.measurement.observables",  # contact forces and near-intruder observables
    "dem_core.preparation.packing",  # packing preparation (PackingProtocol, prepare_packing)
    "dem_core.configuration.presets",  # the shipped presets and configs, by name
    "dem_core.support.schema",  # the input types and their checks
    "dem_core.configuration.timestep",  # the time step against the contact and Rayleigh times
    "dem_core.storage.trajectory",  # trajectory files
    "dem_core.support.validation",  # number parsing for inputs
)

__all__ = [
    "GRAIN",
    "INTRUDER",
    "LAYERS",
    "PUBLIC_MODULES",
    "Bodies",
    "BASAL_RULES",
    "ConfigError",
    "ContactTable",
    "EnergyReport",
    "Material",
    "Simulation",
    "SimulationConfig",
    "SimulationError",
    "State",
    "System",
    "disk_against_wall",
    "disk_mass",
    "disk_on_plate",
    "__version__",
    "code_version",
    "init_state",
    "load_config",
    "system_from_config",
    "two_disks",
]
