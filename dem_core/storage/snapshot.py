"""Snapshots: the complete :class:`System` and :class:`State` of a simulation in one HDF5 file.

A snapshot (:func:`save_snapshot` / :func:`load_snapshot`) holds enough to continue a run bit for
bit: neighbour list, tangential springs, rebuild flag, drive phase and energy ledger included.
Prepared packings are cached in this format (:mod:`dem_core.preparation.cache`), and a run can be
checkpointed and resumed with it. Files are written atomically (:mod:`dem_core.support.files`) and
carry a SHA-256 of their content (:func:`dem_core.support.hashing.content_hash`), so a file damaged
later (truncated, bytes overwritten) raises :class:`SnapshotError` on load instead of silently
giving a different simulation.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..configuration.system import System
from ..engine import layout as _k
from ..engine.simulation import Simulation, State, init_state
from ..support.files import write_hdf5_atomic
from ..support.hashing import content_hash, to_json
from ..support.version import code_version
from .hdf5 import (
    RESERVED_ATTRS,
    SYSTEM_SCALAR_TYPES,
    PathLike,
    SnapshotError,
    attr_value,
    check_format,
    decode,
    decoded_attrs,
    read_fields,
    read_system_parts,
    system_payload,
    write_arrays,
    write_scalars,
)

SNAPSHOT_FORMAT = "undulate-snapshot"
SNAPSHOT_VERSION = 1

_TRUNCATED = ("nbr_j", "nbr_xi")  # neighbour-list arrays: only the first nbr_start[-1] are live
_STATE_FIELDS = tuple(f.name for f in dataclasses.fields(State))


def _state_payload(state: State) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    arrays: dict[str, np.ndarray] = {}
    scalars: dict[str, Any] = {}
    n_pairs = int(state.nbr_start[-1])
    for f in dataclasses.fields(State):
        value = getattr(state, f.name)
        if isinstance(value, np.ndarray):
            arrays[f.name] = value[:n_pairs] if f.name in _TRUNCATED else value
        else:
            scalars[f.name] = float(value)
    return arrays, scalars


# ------------------------------------------------------------------------------ snapshots
def save_snapshot(
    sim: Simulation,
    path: PathLike,
    attrs: Mapping[str, Any] | None = None,
    *,
    extra: Callable[[h5py.File], None] | None = None,
) -> None:
    """Write the complete System and State of ``sim`` to ``path`` (atomically).

    ``attrs`` are extra root attributes (str, numbers, numeric arrays; mappings are stored as
    JSON). The neighbour list is stored truncated to its live pairs, with its capacity, so that
    :func:`load_snapshot` rebuilds the exact same arrays. ``extra(f)``, if given, writes further
    groups into the same file inside the same atomic write (a run checkpoint stores its sampled
    series beside the simulation this way, so the two can never come from different moments);
    they must not use the names ``system`` and ``state``, and :func:`read_snapshot` ignores them.
    """
    attrs = dict(attrs or {})
    clash = RESERVED_ATTRS & set(attrs)
    if clash:
        raise ValueError(f"save_snapshot: attrs {sorted(clash)} are reserved by the format")
    st = sim.state
    sys_arrays, sys_scalars = system_payload(sim.system)
    st_arrays, st_scalars = _state_payload(st)
    digest = content_hash(
        {**{f"system/{k}": v for k, v in sys_arrays.items()},
         **{f"state/{k}": v for k, v in st_arrays.items()}},
        scalars={"system": sys_scalars, "state": st_scalars},
    )  # fmt: skip
    stats = dataclasses.asdict(sim.stats())

    def writer(f: h5py.File) -> None:
        f.attrs["format"] = SNAPSHOT_FORMAT
        f.attrs["format_version"] = SNAPSHOT_VERSION
        f.attrs["code_version"] = code_version()
        f.attrs["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        f.attrs["content_sha256"] = digest
        f.attrs["n_bodies"] = sim.system.n
        f.attrs["step"] = st.step
        f.attrs["time"] = sim.time
        f.attrs["nbr_capacity"] = int(st.nbr_j.shape[0])
        f.attrs["strips"] = sim.strips  # fixes the force summation order, hence the bits
        for key, value in attrs.items():
            f.attrs[key] = attr_value(value)
        g = f.create_group("system")
        write_arrays(g, sys_arrays)
        write_scalars(g, sys_scalars, SYSTEM_SCALAR_TYPES)
        s = f.create_group("state")
        write_arrays(s, st_arrays)
        write_scalars(s, st_scalars, dict.fromkeys(st_scalars, float))
        # Diagnostics of the last step (not part of the physics; restored best-effort).
        s.attrs["last_stats_json"] = to_json(stats)
        if extra is not None:
            extra(f)

    write_hdf5_atomic(path, writer)


def _read(
    path: Path, verify: bool, rules: Mapping[str, int] | None
) -> tuple[Simulation, dict[str, Any]]:
    with h5py.File(path, "r") as f:
        check_format(f, SNAPSHOT_FORMAT, SNAPSHOT_VERSION)
        attrs = decoded_attrs(f)
        for group in ("system", "state"):
            if group not in f:
                raise SnapshotError(path, f"required group /{group} is missing")
        system, sys_arrays, sys_scalars = read_system_parts(f["system"], rules)
        g = f["state"]
        # the State record read at once (arrays and scalar attributes), not field by field
        st_arrays, st_scalars = read_fields(g, _STATE_FIELDS, path)
        stats = json.loads(decode(g.attrs.get("last_stats_json", "{}")))
    if verify:
        digest = content_hash(
            {**{f"system/{k}": v for k, v in sys_arrays.items()},
             **{f"state/{k}": v for k, v in st_arrays.items()}},
            scalars={"system": sys_scalars, "state": st_scalars},
        )  # fmt: skip
        if "content_sha256" not in attrs:
            raise SnapshotError(path, "the content checksum attribute is missing")
        if digest != attrs["content_sha256"]:
            raise SnapshotError(path, "content checksum mismatch: the file is corrupt")
    capacity = max(int(attrs.get("nbr_capacity", 0)), st_arrays["nbr_j"].shape[0])
    sim = _build_simulation(path, system, st_arrays, st_scalars, capacity, stats)
    sim.strips = int(attrs.get("strips", 1))
    return sim, attrs


def _build_simulation(
    path: Path,
    system: System,
    arrays: dict[str, np.ndarray],
    scalars: dict[str, Any],
    capacity: int,
    stats: Mapping[str, int],
) -> Simulation:
    """A Simulation whose state is exactly the stored one.

    ``Simulation.__init__`` rejects any disk that pokes past a wall (``_validate``), but a relaxed
    dense packing presses grains into the walls by a few micrometres; so the constructor is given
    positions clamped inside the box and the true ones are written back afterwards. Every field
    is then overwritten in place from the file, so nothing the constructor (re)computes survives.
    """
    n = system.n
    template = init_state(system, np.zeros(n), np.zeros(n))
    values: dict[str, Any] = {}
    for fld in dataclasses.fields(State):
        if fld.name in scalars:
            values[fld.name] = scalars[fld.name]
            continue
        a = arrays[fld.name]
        ref = getattr(template, fld.name)
        if fld.name in _TRUNCATED:
            full = np.zeros(capacity, dtype=ref.dtype)
            full[: a.shape[0]] = a
            a = full
        expected = ref.shape if fld.name not in _TRUNCATED else (capacity,)
        if a.shape != expected:
            raise SnapshotError(path, f"/state/{fld.name} has shape {a.shape}, expected {expected}")
        values[fld.name] = np.ascontiguousarray(a, dtype=ref.dtype).copy()
    n_pairs = int(values["nbr_start"][-1])
    live = arrays["nbr_j"].shape[0]
    if n_pairs != live or n_pairs > capacity or np.any(np.diff(values["nbr_start"]) < 0):
        raise SnapshotError(path, "/state/nbr_start is not a valid CSR index")
    state = State(**values)
    x, y = state.x.copy(), state.y.copy()
    if system.box is not None:
        x_lo, x_hi, y_lo, y_hi = system.box
        r = system.bodies.radius
        state.x = np.clip(x, np.minimum(x_lo + r, x_hi), np.maximum(x_hi - r, x_lo))
        state.y = np.clip(y, np.minimum(y_lo + r, y_hi), np.maximum(y_hi - r, y_lo))
    sim = Simulation(system, state.x, state.y, state=state)
    for name, value in values.items():
        if name == "x":
            value = x
        elif name == "y":
            value = y
        current = getattr(sim.state, name)
        if isinstance(current, np.ndarray) and current.shape == np.shape(value):
            current[...] = value
        else:
            setattr(sim.state, name, value)
    _restore_stats(sim, stats)
    return sim


def _restore_stats(sim: Simulation, stats: Mapping[str, int]) -> None:
    """Best effort: put back the last-step counters so ``sim.stats()`` reads as before saving."""
    buf = sim.workspace.stats
    slots = {
        "contacts": "N_CONTACTS",
        "sliding_contacts": "N_SLIDING",
        "held_bodies": "N_HELD",
        "neighbour_rebuilds": "N_REBUILDS",
    }
    if not isinstance(buf, np.ndarray):
        return
    for key, slot in slots.items():
        index = getattr(_k, slot, None)
        if key in stats and index is not None and index < buf.shape[0]:
            buf[index] = int(stats[key])


def read_snapshot(
    path: PathLike, *, verify: bool = True, rules: Mapping[str, int] | None = None
) -> tuple[Simulation, dict[str, Any]]:
    """The Simulation stored in ``path`` and the file's root attributes (user attrs included).

    Raises :class:`SnapshotError` if the file is missing, not HDF5, truncated, of another format or
    version, lacks a required dataset, holds a basal rule name that is no rule, or (``verify``)
    fails its content checksum.

    ``rules``: basal rule names the caller has checked, with their kernel indices (a scenario's
    :attr:`~dem_core.configuration.scenario.Scenario.rule_indices`, for the packing that scenario
    keys): a stored name equal to one of them takes its index; any other stored name is resolved
    and checked, and a file read without ``rules`` is checked in full.
    """
    path = Path(path)
    if not path.is_file():
        raise SnapshotError(path, "no such file")
    try:
        return _read(path, verify, rules)
    except SnapshotError:
        raise
    except Exception as exc:  # h5py reports damage as OSError, KeyError, RuntimeError, ...
        raise SnapshotError(path, f"unreadable snapshot ({type(exc).__name__}: {exc})") from exc


def load_snapshot(path: PathLike, *, verify: bool = True) -> Simulation:
    """Restore a :func:`save_snapshot` file; continuing it reproduces the run bit for bit."""
    return read_snapshot(path, verify=verify)[0]


def snapshot_attrs(path: PathLike) -> dict[str, Any]:
    """Root attributes of a snapshot without loading it (raises :class:`SnapshotError`)."""
    try:
        with h5py.File(path, "r") as f:
            check_format(f, SNAPSHOT_FORMAT, SNAPSHOT_VERSION)
            return decoded_attrs(f)
    except SnapshotError:
        raise
    except (OSError, KeyError, ValueError) as exc:
        raise SnapshotError(path, f"unreadable snapshot ({type(exc).__name__}: {exc})") from exc


__all__ = [
    "SNAPSHOT_FORMAT",
    "SNAPSHOT_VERSION",
    "SnapshotError",
    "load_snapshot",
    "read_snapshot",
    "save_snapshot",
    "snapshot_attrs",
]
