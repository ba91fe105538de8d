"""dem_core: the discrete-element physics of Carvalho & Franklin, PRE 113, 055422 (2026).

Disks with Herman's contact law, Hertz-Mindlin damping and tangential history, frictional lateral
walls, static/dynamic basal friction with a speed threshold, and an oscillating drive on the
intruder. Numba kernels over structure-of-arrays state; no Gymnasium or torch here.
"""

from .builders import disk_against_wall, disk_on_plate, two_disks
from .config import BASAL_RULES, ConfigError, SimulationConfig, load_config
from .energy import EnergyReport
from .simulation import Simulation, SimulationError, State, init_state
from .system import GRAIN, INTRUDER, Bodies, ContactTable, Material, System, system_from_config
from .version import __version__, code_version

__all__ = [
    "GRAIN",
    "INTRUDER",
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
