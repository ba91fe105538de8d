"""HDF5 state and trajectory I/O in one namespace (h5py, an H5MD-like layout).

The code lives in :mod:`dem_core.storage.snapshot` (the complete System and State of a simulation,
enough to continue it bit for bit) and :mod:`dem_core.storage.trajectory` (a run's intruder series
and frames); their shared HDF5 helpers in :mod:`dem_core.storage.hdf5`, atomic writes in
:mod:`dem_core.support.files`, JSON and content hashes in :mod:`dem_core.support.hashing`. This
module re-exports their public API, so that ``from dem_core.storage.io import save_snapshot,
TrajectoryWriter`` keeps working.
"""

from __future__ import annotations

from ..support.files import write_hdf5_atomic
from ..support.hashing import to_json
from ..support.version import code_version
from .hdf5 import RESERVED_ATTRS, SnapshotError, read_system, write_system
from .snapshot import (
    SNAPSHOT_FORMAT,
    SNAPSHOT_VERSION,
    load_snapshot,
    read_snapshot,
    save_snapshot,
    snapshot_attrs,
)
from .trajectory import (
    ENERGY_COLUMNS,
    LEDGER_COLUMNS,
    TRAJECTORY_FORMAT,
    TRAJECTORY_VERSION,
    TrajectoryWriter,
    read_trajectory,
)

__all__ = [
    "ENERGY_COLUMNS",
    "LEDGER_COLUMNS",
    "RESERVED_ATTRS",
    "SNAPSHOT_FORMAT",
    "SNAPSHOT_VERSION",
    "TRAJECTORY_FORMAT",
    "TRAJECTORY_VERSION",
    "SnapshotError",
    "TrajectoryWriter",
    "code_version",
    "load_snapshot",
    "read_snapshot",
    "read_system",
    "read_trajectory",
    "save_snapshot",
    "snapshot_attrs",
    "to_json",
    "write_hdf5_atomic",
    "write_system",
]
