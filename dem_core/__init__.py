"""dem_core: the discrete-element physics of Carvalho & Franklin, PRE 113, 055422 (2026).

Disks with Herman's contact law, Hertz-Mindlin damping and tangential history, frictional lateral
walls, static/dynamic basal friction with a speed threshold, and an oscillating drive on the
intruder. Numba kernels over structure-of-arrays state; no Gymnasium or torch here.

The parts, in their order of dependence (:data:`LAYERS`: a module imports only from its own
part or the ones above it):

* support: ``errors``, ``files``, ``hashing``, ``jit`` (compilation flags), ``jit_cache``,
  ``validation``, ``schema`` (the input types), ``notices`` (first-use messages), ``version``;
* the contact law: ``contact`` (Herman's law, damping, the tangential spring);
* configuration: ``presets`` (the shipped presets by name), ``timestep``, ``config`` (presets and
  their validation), ``system`` (the bodies and contact tables of a configuration);
* the other physics terms, one function each: ``walls``, ``basal`` (the basal friction rules),
  ``drive`` (the force on the intruder), ``neighbors`` (the neighbour list);
* the kernel: ``integrator`` (the time step), ``kernel`` (its bundles and entry points),
  ``energy``;
* the simulator: ``simulation``, ``builders``;
* state files: ``h5md``, ``hdf5``, ``snapshot``, ``trajectory``, ``io``;
* preparation and measurement: ``packing``, ``cache``, ``observables``, ``jam``,
  ``minimum_model``.

The public API is this package's names and the modules of :data:`PUBLIC_MODULES`; the other
modules are the core's inside, which the environment and the agents do not import.
"""

from .builders import disk_against_wall, disk_on_plate, two_disks
from .config import BASAL_RULES, ConfigError, SimulationConfig, load_config
from .energy import EnergyReport
from .simulation import Simulation, SimulationError, State, init_state
from .system import GRAIN, INTRUDER, Bodies, ContactTable, Material, System, system_from_config
from .version import __version__, code_version

#: dem_core's modules by part, in the order of dependence (see the module docstring).
LAYERS = (
    ("support", ("errors", "files", "hashing", "jit", "jit_cache", "validation", "schema",
                 "notices", "version")),
    ("contact law", ("contact",)),
    ("configuration", ("presets", "timestep", "config", "system")),
    ("physics terms", ("walls", "basal", "drive", "neighbors")),
    ("kernel", ("integrator", "kernel", "energy")),
    ("simulator", ("simulation", "builders")),
    ("state files", ("h5md", "hdf5", "snapshot", "trajectory", "io")),
    ("preparation and measurement", ("packing", "cache", "observables", "jam", "minimum_model")),
)

#: The modules other packages may import besides ``dem_core`` itself: each is a public API.
PUBLIC_MODULES = (
    "dem_core.basal",  # the basal friction force law (basal_force), the rules' names
    "dem_core.cache",  # prepared packings on disk (cached_packing, cache_path)
    "dem_core.config",  # presets and their validation
    "dem_core.files",  # atomic file writes
    "dem_core.h5md",  # the H5MD layout of run and trajectory files
    "dem_core.hashing",  # content hashes (run and cache keys)
    "dem_core.io",  # a Simulation's snapshots (save_snapshot, read_snapshot, SnapshotError)
    "dem_core.jam",  # how a run ends: outcomes, the jam detector
    "dem_core.jit",  # the compilation flags and the cache guard, for kernels built on the core
    "dem_core.kernel",  # the kernel's bundles, batch entry point, return codes, ledger slots
    "dem_core.minimum_model",  # omega_0, the natural frequency
    "dem_core.notices",  # first-use messages (a cold compile, a packing prepared)
    "dem_core.observables",  # contact forces and near-intruder observables
    "dem_core.packing",  # packing preparation (PackingProtocol, prepare_packing)
    "dem_core.presets",  # the shipped presets and configs, by name
    "dem_core.schema",  # the input types and their checks
    "dem_core.timestep",  # the time step against the contact and Rayleigh times
    "dem_core.trajectory",  # trajectory files
    "dem_core.validation",  # number parsing for inputs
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
    "disk_on_plate",
    "__version__",
    "code_version",
    "init_state",
    "load_config",
    "system_from_config",
    "two_disks",
]
