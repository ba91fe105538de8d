"""HDF5 building blocks shared by snapshots (:mod:`dem_core.storage.snapshot`) and trajectories
(:mod:`dem_core.storage.trajectory`): attribute encoding, the :class:`System` <-> group mapping, the
format check and the one error type of unusable files.

Numbers and flags are stored as native attributes (readable with ``h5dump``); mappings, lists of
names and ``None`` as canonical JSON (:func:`dem_core.support.hashing.to_json`) under
``{name}_json``.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping, Sequence
from typing import Any

import h5py
import numpy as np

from ..configuration.system import Bodies, ContactTable, System
from ..support.hashing import to_json

PathLike = str | os.PathLike[str]

#: Root attributes the snapshot and trajectory formats write; user attrs may not reuse them.
RESERVED_ATTRS = frozenset(
    {
        "format",
        "format_version",
        "code_version",
        "created",
        "content_sha256",
        "n_bodies",
        "step",
        "time",
        "nbr_capacity",
        "strips",
    }
)

#: System fields stored as scalar attributes of ``/system`` (the arrays live in sub-groups).
_SYSTEM_SCALARS = (
    "dt",
    "gravity",
    "speed_threshold",
    "spin_torque",
    "basal_rule",
    "intruder_basal_rule",
    "max_overlap_ratio",
    "skin",
    "intruder",
)
_SYSTEM_HANDLED = frozenset(
    {"bodies", "contacts", "box", "target_x", "kind_names", "metadata", *_SYSTEM_SCALARS}
)

class SnapshotError(Exception):
    """A snapshot file cannot be used: missing, truncated, corrupt, or of another format."""

    def __init__(self, path: PathLike, reason: str):
        super().__init__(f"{os.fspath(path)}: {reason}")
        self.path = os.fspath(path)
        self.reason = reason



def attr_value(value: Any) -> Any:
    """An h5py-storable form of a user attribute: mappings and nested lists become JSON."""
    if isinstance(value, (str, bytes, bool, int, float, np.generic, np.ndarray)):
        return value
    if isinstance(value, (list, tuple)) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        return np.asarray(value)
    return to_json(value)


def decode(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    return value


def decoded_attrs(obj: h5py.HLObject) -> dict[str, Any]:
    """Every attribute of a file, group or dataset, decoded (:func:`decode`), read at once."""
    return {k: decode(v) for k, v in obj.attrs.items()}


def read_fields(
    group: h5py.Group, names: Sequence[str], path: PathLike
) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """The fields ``names`` of a record stored under ``group``, read at once: each a dataset
    (as a contiguous array) where the group holds one, else a float attribute; a
    :class:`SnapshotError` on ``path`` naming the first field stored as neither."""
    arrays: dict[str, np.ndarray] = {}
    scalars: dict[str, float] = {}
    for name in names:
        if name in group:
            arrays[name] = np.ascontiguousarray(group[name][()])
        elif name in group.attrs:
            scalars[name] = float(decode(group.attrs[name]))
        else:
            where = group.name.rstrip("/")
            raise SnapshotError(path, f"required dataset or attribute {where}/{name} missing")
    return arrays, scalars


def field_names(cls) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


# ------------------------------------------------------------------------------ System <-> HDF5
def system_payload(system: System) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The System as {dataset path: array} and {attribute: JSON-able scalar}."""
    unknown = set(field_names(System)) - _SYSTEM_HANDLED
    if unknown:
        raise TypeError(
            f"snapshots do not know how to store System field(s) {sorted(unknown)}"
        )
    arrays: dict[str, np.ndarray] = {}
    for name in field_names(Bodies):
        arrays[f"bodies/{name}"] = np.asarray(getattr(system.bodies, name))
    for name in field_names(ContactTable):
        arrays[f"contacts/{name}"] = np.asarray(getattr(system.contacts, name))
    if system.box is not None:
        arrays["box"] = np.asarray(system.box, dtype=np.float64)
    scalars: dict[str, Any] = {
        "dt": float(system.dt),
        "gravity": float(system.gravity),
        "speed_threshold": float(system.speed_threshold),
        "spin_torque": bool(system.spin_torque),
        "basal_rule": str(system.basal_rule),
        # only when set, so that a one-rule system's snapshot (and its checksum) is as before
        **({"intruder_basal_rule": str(system.intruder_basal_rule)}
           if system.intruder_basal_rule is not None else {}),
        "max_overlap_ratio": float(system.max_overlap_ratio),
        "skin": float(system.skin),
        "intruder": int(system.intruder),
        "has_box": system.box is not None,
        "target_x": None if system.target_x is None else float(system.target_x),
        "kind_names": list(system.kind_names),
        "metadata": json.loads(to_json(system.metadata)),
    }
    return arrays, scalars


#: Units (H5MD notation, "1": dimensionless) of the System's float arrays; integer kinds and flags
#: carry none.
SYSTEM_UNITS: dict[str, str] = {
    "bodies/radius": "m", "bodies/height": "m", "bodies/mass": "kg", "bodies/inertia": "kg m+2",
    "bodies/basal_static": "1", "bodies/basal_dynamic": "1", "box": "m",
    **{f"contacts/{w}_{c}": u for w in ("pair", "wall")
       for c, u in (("Ec", "Pa"), ("g", "1"), ("beta", "1"), ("mu", "1"))},
}  # fmt: skip


def write_arrays(group: h5py.Group, arrays: Mapping[str, np.ndarray]) -> None:
    for name, a in arrays.items():
        ds = group.create_dataset(name, data=a)  # contiguous, uncompressed: exact and fast
        if name in SYSTEM_UNITS:
            ds.attrs["unit"] = SYSTEM_UNITS[name]


def write_scalars(group: h5py.Group, scalars: Mapping[str, Any], types: Mapping[str, type]):
    """Numbers and flags as native attributes (readable with h5dump); ``object`` ones as JSON."""
    for name, value in scalars.items():
        kind = types[name]
        if kind is object:
            group.attrs[f"{name}_json"] = to_json(value)
        elif kind is bool:
            group.attrs[name] = np.uint8(value)
        elif kind is int:
            group.attrs[name] = np.int64(value)
        elif kind is str:
            group.attrs[name] = str(value)
        else:
            group.attrs[name] = np.float64(value)


#: Scalars added after files were first written, with the value every older file was made under.
SCALAR_DEFAULTS: dict[str, Any] = {"basal_rule": "coulomb"}
#: Scalars written only when set: absent, they are left out (their field takes its default).
OPTIONAL_SCALARS = frozenset({"intruder_basal_rule"})


def read_scalars(group: h5py.Group, names: dict[str, type]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, kind in names.items():
        if name in OPTIONAL_SCALARS and name not in group.attrs:
            continue
        if name in SCALAR_DEFAULTS and name not in group.attrs:
            out[name] = SCALAR_DEFAULTS[name]
        elif kind is object:
            out[name] = json.loads(decode(group.attrs[f"{name}_json"]))
        else:
            out[name] = kind(decode(group.attrs[name]))
    return out


SYSTEM_SCALAR_TYPES: dict[str, type] = {
    "dt": float,
    "gravity": float,
    "speed_threshold": float,
    "spin_torque": bool,
    "basal_rule": str,
    "intruder_basal_rule": str,
    "max_overlap_ratio": float,
    "skin": float,
    "intruder": int,
    "has_box": bool,
    "target_x": object,
    "kind_names": object,
    "metadata": object,
}


def write_system(group: h5py.Group, system: System) -> None:
    """Store ``system`` under ``group`` (arrays as datasets, scalars as attributes)."""
    arrays, scalars = system_payload(system)
    write_arrays(group, arrays)
    write_scalars(group, scalars, SYSTEM_SCALAR_TYPES)


def read_system_parts(
    group: h5py.Group, rules: Mapping[str, int] | None = None
) -> tuple[System, dict[str, np.ndarray], dict[str, Any]]:
    """The System stored under ``group``, its arrays and scalars. ``rules``: rule names the
    caller has checked, with their indices (``checked_rules`` of :class:`System`): a stored name
    that is one of them takes its index; any other is resolved and checked."""
    scalars = read_scalars(group, SYSTEM_SCALAR_TYPES)
    arrays: dict[str, np.ndarray] = {}
    for name in field_names(Bodies):
        arrays[f"bodies/{name}"] = dataset(group, f"bodies/{name}")
    for name in field_names(ContactTable):
        arrays[f"contacts/{name}"] = dataset(group, f"contacts/{name}")
    if scalars["has_box"]:
        arrays["box"] = dataset(group, "box")
    bodies = Bodies(**{n: arrays[f"bodies/{n}"] for n in field_names(Bodies)})
    contacts = ContactTable(**{n: arrays[f"contacts/{n}"] for n in field_names(ContactTable)})
    n = bodies.n
    for name in field_names(Bodies):
        if arrays[f"bodies/{name}"].shape != (n,):
            raise ValueError(f"system/bodies/{name} has shape {arrays[f'bodies/{name}'].shape}")
    system = System(
        bodies=bodies,
        contacts=contacts,
        dt=scalars["dt"],
        box=tuple(float(v) for v in arrays["box"]) if scalars["has_box"] else None,
        gravity=scalars["gravity"],
        speed_threshold=scalars["speed_threshold"],
        spin_torque=scalars["spin_torque"],
        basal_rule=scalars["basal_rule"],
        intruder_basal_rule=scalars.get("intruder_basal_rule"),
        max_overlap_ratio=scalars["max_overlap_ratio"],
        skin=scalars["skin"],
        intruder=scalars["intruder"],
        target_x=scalars["target_x"],
        kind_names=tuple(scalars["kind_names"]),
        metadata=scalars["metadata"],
        checked_rules=rules,
    )
    return system, arrays, scalars


def read_system(group: h5py.Group) -> System:
    """The :class:`System` stored by :func:`write_system` under ``group``."""
    return read_system_parts(group)[0]


def dataset(group: h5py.Group, name: str) -> np.ndarray:
    if name not in group:
        raise KeyError(f"required dataset {group.name.rstrip('/')}/{name} is missing")
    return np.ascontiguousarray(group[name][()])



def check_format(f: h5py.File, name: str, version: int) -> None:
    got = decode(f.attrs.get("format", "<none>"))
    if got != name:
        raise SnapshotError(f.filename, f"format is {got!r}, expected {name!r}")
    v = int(decode(f.attrs.get("format_version", -1)))
    if not 1 <= v <= version:
        raise SnapshotError(f.filename, f"format version {v} is not supported (1..{version})")




__all__ = [
    "RESERVED_ATTRS",
    "SYSTEM_SCALAR_TYPES",
    "SYSTEM_UNITS",
    "PathLike",
    "SnapshotError",
    "attr_value",
    "check_format",
    "dataset",
    "decode",
    "decoded_attrs",
    "field_names",
    "read_fields",
    "read_scalars",
    "read_system",
    "read_system_parts",
    "system_payload",
    "write_arrays",
    "write_scalars",
    "write_system",
]
