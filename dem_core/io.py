"""HDF5 state and trajectory I/O (h5py), in an H5MD-like layout.

Two kinds of file:

* a *snapshot* (:func:`save_snapshot` / :func:`load_snapshot`): the complete :class:`System` and
  :class:`State` of a simulation, enough to continue it bit for bit (neighbour list, tangential
  springs, rebuild flag, drive phase and energy ledger included). Prepared packings are cached in
  this format (:mod:`dem_core.cache`), and a run can be checkpointed and resumed with it.
* a *trajectory* (:class:`TrajectoryWriter` / :func:`read_trajectory`): the intruder's time series
  (position, velocity, spin, drive force, energy ledger) and, optionally, full-particle frames.

Every file is written under a temporary name in the target directory and renamed onto its final
name only once complete (:func:`write_atomic`), so a crash or an exception leaves either the old
file or the new one, never a half-written one. Snapshots also carry a SHA-256 of their content, so
a file damaged later (truncated, bytes overwritten) raises :class:`SnapshotError` on load instead of
silently giving a different simulation.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import hashlib
import json
import os
import re
import secrets
import socket
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from . import integrator as _k
from .simulation import Simulation, State, init_state
from .system import Bodies, ContactTable, System

SNAPSHOT_FORMAT = "undulate-snapshot"
SNAPSHOT_VERSION = 1
TRAJECTORY_FORMAT = "undulate-trajectory"
TRAJECTORY_VERSION = 1

PathLike = str | os.PathLike[str]

#: Root attributes written by :func:`save_snapshot`; user attrs may not reuse these names.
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
    "max_overlap_ratio",
    "skin",
    "intruder",
)
_SYSTEM_HANDLED = frozenset(
    {"bodies", "contacts", "box", "target_x", "kind_names", "metadata", *_SYSTEM_SCALARS}
)
_TRUNCATED = ("nbr_j", "nbr_xi")  # neighbour-list arrays: only the first nbr_start[-1] are live


class SnapshotError(Exception):
    """A snapshot file cannot be used: missing, truncated, corrupt, or of another format."""

    def __init__(self, path: PathLike, reason: str):
        super().__init__(f"{os.fspath(path)}: {reason}")
        self.path = os.fspath(path)
        self.reason = reason


# ------------------------------------------------------------------------------ atomic writes
def _temp_path(path: Path) -> Path:
    """A unique hidden name next to ``path`` (same filesystem, so the final rename is atomic):
    ``.<name>.tmp-<host>-<pid>-<hex>``. The host is in the name because a pid means nothing on
    another machine: a cleaner on shared storage may only judge its own host's files by pid."""
    host = re.sub(r"[^A-Za-z0-9.]+", "_", socket.gethostname()) or "host"
    return path.with_name(f".{path.name}.tmp-{host}-{os.getpid()}-{secrets.token_hex(4)}")


def _fsync_path(path: Path, directory: bool = False) -> None:
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        if directory:
            return  # some platforms cannot open a directory; the rename itself is still atomic
        raise
    try:
        os.fsync(fd)
    except OSError:
        if not directory:
            raise
    finally:
        os.close(fd)


def _commit(tmp: Path, path: Path) -> None:
    """Make the closed temp file durable, then atomically put it in place of ``path``."""
    _fsync_path(tmp)
    os.replace(tmp, path)
    _fsync_path(path.parent, directory=True)


def write_atomic(path: PathLike, writer_fn: Callable[[h5py.File], Any]) -> None:
    """Write an HDF5 file through ``writer_fn(h5file)`` so that ``path`` is never half-written.

    The file is built under a temporary name in the same directory, flushed, closed, fsynced and
    renamed onto ``path`` with :func:`os.replace`. On any exception (including KeyboardInterrupt)
    the temporary file is deleted, the previous ``path`` (if any) is left untouched, and the
    exception propagates.
    """
    path = Path(path)
    tmp = _temp_path(path)
    try:
        with h5py.File(tmp, "w") as f:
            writer_fn(f)
            f.flush()
        _commit(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


# ------------------------------------------------------------------------------ helpers
def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (set, frozenset)):
        return sorted(value)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def to_json(value: Any) -> str:
    """Canonical JSON (sorted keys, no spaces; floats by repr, so they round-trip exactly)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=_json_default)


def _attr_value(value: Any) -> Any:
    """An h5py-storable form of a user attribute: mappings and nested lists become JSON."""
    if isinstance(value, (str, bytes, bool, int, float, np.generic, np.ndarray)):
        return value
    if isinstance(value, (list, tuple)) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        return np.asarray(value)
    return to_json(value)


def _decode(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    return value


def _content_hash(arrays: Mapping[str, np.ndarray], scalars: Mapping[str, Any]) -> str:
    """SHA-256 over every array (name, dtype, shape, bytes; sorted by name) and the scalars."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    h.update(to_json(scalars).encode())
    return h.hexdigest()


def code_version() -> str:
    """``dem_core.__version__`` (imported late: this module may be imported by the package)."""
    from . import __version__

    return __version__


def _field_names(cls) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


# ------------------------------------------------------------------------------ System <-> HDF5
def _system_payload(system: System) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The System as {dataset path: array} and {attribute: JSON-able scalar}."""
    unknown = set(_field_names(System)) - _SYSTEM_HANDLED
    if unknown:
        raise TypeError(f"dem_core.io does not know how to store System field(s) {sorted(unknown)}")
    arrays: dict[str, np.ndarray] = {}
    for name in _field_names(Bodies):
        arrays[f"bodies/{name}"] = np.asarray(getattr(system.bodies, name))
    for name in _field_names(ContactTable):
        arrays[f"contacts/{name}"] = np.asarray(getattr(system.contacts, name))
    if system.box is not None:
        arrays["box"] = np.asarray(system.box, dtype=np.float64)
    scalars: dict[str, Any] = {
        "dt": float(system.dt),
        "gravity": float(system.gravity),
        "speed_threshold": float(system.speed_threshold),
        "spin_torque": bool(system.spin_torque),
        "max_overlap_ratio": float(system.max_overlap_ratio),
        "skin": float(system.skin),
        "intruder": int(system.intruder),
        "has_box": system.box is not None,
        "target_x": None if system.target_x is None else float(system.target_x),
        "kind_names": list(system.kind_names),
        "metadata": json.loads(to_json(system.metadata)),
    }
    return arrays, scalars


def _write_arrays(group: h5py.Group, arrays: Mapping[str, np.ndarray]) -> None:
    for name, a in arrays.items():
        group.create_dataset(name, data=a)  # contiguous, uncompressed: exact and fast


def _write_scalars(group: h5py.Group, scalars: Mapping[str, Any], types: Mapping[str, type]):
    """Numbers and flags as native attributes (readable with h5dump); ``object`` ones as JSON."""
    for name, value in scalars.items():
        kind = types[name]
        if kind is object:
            group.attrs[f"{name}_json"] = to_json(value)
        elif kind is bool:
            group.attrs[name] = np.uint8(value)
        elif kind is int:
            group.attrs[name] = np.int64(value)
        else:
            group.attrs[name] = np.float64(value)


def _read_scalars(group: h5py.Group, names: dict[str, type]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, kind in names.items():
        if kind is object:
            out[name] = json.loads(_decode(group.attrs[f"{name}_json"]))
        else:
            out[name] = kind(_decode(group.attrs[name]))
    return out


_SYSTEM_SCALAR_TYPES: dict[str, type] = {
    "dt": float,
    "gravity": float,
    "speed_threshold": float,
    "spin_torque": bool,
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
    arrays, scalars = _system_payload(system)
    _write_arrays(group, arrays)
    _write_scalars(group, scalars, _SYSTEM_SCALAR_TYPES)


def _read_system(group: h5py.Group) -> tuple[System, dict[str, np.ndarray], dict[str, Any]]:
    scalars = _read_scalars(group, _SYSTEM_SCALAR_TYPES)
    arrays: dict[str, np.ndarray] = {}
    for name in _field_names(Bodies):
        arrays[f"bodies/{name}"] = _dataset(group, f"bodies/{name}")
    for name in _field_names(ContactTable):
        arrays[f"contacts/{name}"] = _dataset(group, f"contacts/{name}")
    if scalars["has_box"]:
        arrays["box"] = _dataset(group, "box")
    bodies = Bodies(**{n: arrays[f"bodies/{n}"] for n in _field_names(Bodies)})
    contacts = ContactTable(**{n: arrays[f"contacts/{n}"] for n in _field_names(ContactTable)})
    n = bodies.n
    for name in _field_names(Bodies):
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
        max_overlap_ratio=scalars["max_overlap_ratio"],
        skin=scalars["skin"],
        intruder=scalars["intruder"],
        target_x=scalars["target_x"],
        kind_names=tuple(scalars["kind_names"]),
        metadata=scalars["metadata"],
    )
    return system, arrays, scalars


def read_system(group: h5py.Group) -> System:
    """The :class:`System` stored by :func:`write_system` under ``group``."""
    return _read_system(group)[0]


def _dataset(group: h5py.Group, name: str) -> np.ndarray:
    if name not in group:
        raise KeyError(f"required dataset {group.name.rstrip('/')}/{name} is missing")
    return np.ascontiguousarray(group[name][()])


# ------------------------------------------------------------------------------ State <-> HDF5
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
def save_snapshot(sim: Simulation, path: PathLike, attrs: Mapping[str, Any] | None = None) -> None:
    """Write the complete System and State of ``sim`` to ``path`` (atomically).

    ``attrs`` are extra root attributes (str, numbers, numeric arrays; mappings are stored as
    JSON). The neighbour list is stored truncated to its live pairs, with its capacity, so that
    :func:`load_snapshot` rebuilds the exact same arrays.
    """
    attrs = dict(attrs or {})
    clash = RESERVED_ATTRS & set(attrs)
    if clash:
        raise ValueError(f"save_snapshot: attrs {sorted(clash)} are reserved by the format")
    st = sim.state
    sys_arrays, sys_scalars = _system_payload(sim.system)
    st_arrays, st_scalars = _state_payload(st)
    digest = _content_hash(
        {**{f"system/{k}": v for k, v in sys_arrays.items()},
         **{f"state/{k}": v for k, v in st_arrays.items()}},
        {"system": sys_scalars, "state": st_scalars},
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
            f.attrs[key] = _attr_value(value)
        g = f.create_group("system")
        _write_arrays(g, sys_arrays)
        _write_scalars(g, sys_scalars, _SYSTEM_SCALAR_TYPES)
        s = f.create_group("state")
        _write_arrays(s, st_arrays)
        _write_scalars(s, st_scalars, dict.fromkeys(st_scalars, float))
        # Diagnostics of the last step (not part of the physics; restored best-effort).
        s.attrs["last_stats_json"] = to_json(stats)

    write_atomic(path, writer)


def _check_format(f: h5py.File, name: str, version: int) -> None:
    got = _decode(f.attrs.get("format", "<none>"))
    if got != name:
        raise SnapshotError(f.filename, f"format is {got!r}, expected {name!r}")
    v = int(_decode(f.attrs.get("format_version", -1)))
    if not 1 <= v <= version:
        raise SnapshotError(f.filename, f"format version {v} is not supported (1..{version})")


def _read(path: Path, verify: bool) -> tuple[Simulation, dict[str, Any]]:
    with h5py.File(path, "r") as f:
        _check_format(f, SNAPSHOT_FORMAT, SNAPSHOT_VERSION)
        attrs = {k: _decode(v) for k, v in f.attrs.items()}
        for group in ("system", "state"):
            if group not in f:
                raise SnapshotError(path, f"required group /{group} is missing")
        system, sys_arrays, sys_scalars = _read_system(f["system"])
        g = f["state"]
        st_arrays: dict[str, np.ndarray] = {}
        st_scalars: dict[str, Any] = {}
        for fld in dataclasses.fields(State):
            if fld.name in g:
                st_arrays[fld.name] = _dataset(g, fld.name)
            elif fld.name in g.attrs:
                st_scalars[fld.name] = float(_decode(g.attrs[fld.name]))
            else:
                raise SnapshotError(
                    path, f"required dataset or attribute /state/{fld.name} missing"
                )
        stats = json.loads(_decode(g.attrs.get("last_stats_json", "{}")))
    if verify:
        digest = _content_hash(
            {**{f"system/{k}": v for k, v in sys_arrays.items()},
             **{f"state/{k}": v for k, v in st_arrays.items()}},
            {"system": sys_scalars, "state": st_scalars},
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
    buf = getattr(sim, "_stats", None)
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


def read_snapshot(path: PathLike, *, verify: bool = True) -> tuple[Simulation, dict[str, Any]]:
    """The Simulation stored in ``path`` and the file's root attributes (user attrs included).

    Raises :class:`SnapshotError` if the file is missing, not HDF5, truncated, of another format or
    version, lacks a required dataset, or (``verify``) fails its content checksum.
    """
    path = Path(path)
    if not path.is_file():
        raise SnapshotError(path, "no such file")
    try:
        return _read(path, verify)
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
            _check_format(f, SNAPSHOT_FORMAT, SNAPSHOT_VERSION)
            return {k: _decode(v) for k, v in f.attrs.items()}
    except SnapshotError:
        raise
    except (OSError, KeyError, ValueError) as exc:
        raise SnapshotError(path, f"unreadable snapshot ({type(exc).__name__}: {exc})") from exc


def copy_simulation(sim: Simulation) -> Simulation:
    """An independent copy with the same System and State (same bits, shared nothing)."""
    _system_payload(sim.system)  # rejects System fields this module does not know
    system = dataclasses.replace(
        sim.system,
        bodies=Bodies(**{n: getattr(sim.system.bodies, n).copy() for n in _field_names(Bodies)}),
        contacts=ContactTable(
            **{n: getattr(sim.system.contacts, n).copy() for n in _field_names(ContactTable)}
        ),
        metadata=json.loads(to_json(sim.system.metadata)),
    )
    arrays, scalars = _state_payload(sim.state)
    stats = dataclasses.asdict(sim.stats())
    copy = _build_simulation(
        Path("<copy>"), system, dict(arrays), scalars, int(sim.state.nbr_j.shape[0]), stats
    )
    copy.strips = sim.strips
    return copy


# ------------------------------------------------------------------------------ trajectories
LEDGER_COLUMNS: tuple[str, ...] = tuple(
    name
    for _, name in sorted(
        (getattr(_k, const), name)
        for const, name in (
            ("DRIVE_WORK", "drive_work"),
            ("BASAL", "dissipated_basal"),
            ("NORMAL_DAMPING", "dissipated_normal_damping"),
            ("TANGENTIAL_DAMPING", "dissipated_tangential_damping"),
            ("COULOMB_SLIP", "dissipated_coulomb_slip"),
        )
    )
)
ENERGY_COLUMNS = ("kinetic", "kinetic_rotational", "elastic_normal", "elastic_tangential")

# (H5MD element path, width or None for scalars) of the intruder series.
_SERIES = {
    "position": 2,
    "velocity": 2,
    "omega": None,
    "drive_force": 2,
}


class TrajectoryWriter:
    """Record a run into one HDF5 file, written atomically when the context exits cleanly.

        with TrajectoryWriter("run.h5", sim, intruder_every=100, frames_every=10_000) as tw:
            tw.run(sim, 1_000_000)           # or: sim.run(k); tw.record(sim)

    Intruder samples (``/observables/intruder/{position,velocity,omega,drive_force}``) and the
    energy ledger (``/observables/energy/ledger``; with ``energies`` also the kinetic and elastic
    energies and the balance error) are taken at steps that are multiples of ``intruder_every``;
    full frames (``/particles/all/{position,velocity,omega}``) at multiples of ``frames_every``
    (0: no frames). Each H5MD element has ``value``, ``step`` and ``time`` (hard links to one shared
    pair per series). ``drive_force`` at a sample is the force the next step applies, i.e.
    F(t) at t = step * dt. The initial state is recorded on entry (``record_initial``).

    Samples are buffered in memory and appended in blocks. On an exception inside the ``with``
    block the temporary file is deleted and any previous file at ``path`` is kept.
    """

    def __init__(
        self,
        path: PathLike,
        sim: Simulation,
        *,
        intruder_every: int = 100,
        frames_every: int = 0,
        attrs: Mapping[str, Any] | None = None,
        config: Any = None,
        energies: bool = True,
        record_initial: bool = True,
        compression: str | None = "gzip",
        buffer_size: int = 4096,
    ):
        if intruder_every < 1:
            raise ValueError(f"intruder_every = {intruder_every}: must be >= 1")
        if frames_every < 0:
            raise ValueError(f"frames_every = {frames_every}: must be >= 0 (0 = no frames)")
        if sim.system.intruder < 0:
            raise ValueError("TrajectoryWriter: the system has no intruder (System.intruder = -1)")
        self.path = Path(path)
        self.sim = sim
        self.intruder_every = int(intruder_every)
        self.frames_every = int(frames_every)
        self.attrs = dict(attrs or {})
        self.config = config
        self.energies = bool(energies)
        self.record_initial = bool(record_initial)
        self.compression = compression
        self.buffer_size = int(buffer_size)
        self._file: h5py.File | None = None
        self._tmp: Path | None = None
        self._buf: list[tuple] = []
        self._last_sample = -1
        self._last_frame = -1
        self.n_samples = 0
        self.n_frames = 0

    # ---------------------------------------------------------------- lifecycle
    def __enter__(self) -> TrajectoryWriter:
        self.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False

    def open(self) -> None:
        """Create the temporary file and its layout (called by ``__enter__``)."""
        if self._file is not None:
            raise RuntimeError("TrajectoryWriter is already open")
        self._tmp = _temp_path(self.path)
        try:
            self._file = h5py.File(self._tmp, "w")
            self._layout()
            if self.record_initial:
                self.record(self.sim)
        except BaseException:
            self.abort()
            raise

    def close(self) -> None:
        """Flush buffered samples, close, and atomically rename onto ``path``."""
        if self._file is None:
            return
        try:
            self._flush()
            f = self._file
            f["parameters"].attrs["final_energy_json"] = to_json(self.sim.energy().as_dict())
            f["parameters"].attrs["final_step"] = self.sim.state.step
            f.flush()
            f.close()
            self._file = None
            _commit(self._tmp, self.path)
            self._tmp = None
        except BaseException:
            self.abort()
            raise

    def abort(self) -> None:
        """Discard the temporary file; any previous file at ``path`` is left as it was."""
        if self._file is not None:
            with contextlib.suppress(Exception):
                self._file.close()
            self._file = None
        if self._tmp is not None:
            with contextlib.suppress(FileNotFoundError):
                self._tmp.unlink()
            self._tmp = None

    # ---------------------------------------------------------------- layout
    def _make(self, group: h5py.Group, name: str, tail: tuple[int, ...], dtype, chunk: int):
        return group.create_dataset(
            name,
            shape=(0, *tail),
            maxshape=(None, *tail),
            dtype=dtype,
            chunks=(chunk, *tail),
            compression=self.compression,
            shuffle=self.compression is not None,
        )

    def _layout(self) -> None:
        f = self._file
        sim = self.sim
        n = sim.system.n
        h5md = f.create_group("h5md")
        h5md.attrs["version"] = np.array([1, 1])
        creator = h5md.create_group("creator")
        creator.attrs["name"] = "undulate dem_core"
        creator.attrs["version"] = code_version()
        f.attrs["format"] = TRAJECTORY_FORMAT
        f.attrs["format_version"] = TRAJECTORY_VERSION
        f.attrs["code_version"] = code_version()
        f.attrs["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        for key, value in self.attrs.items():
            if key in RESERVED_ATTRS:
                raise ValueError(f"TrajectoryWriter: attr {key!r} is reserved by the format")
            f.attrs[key] = _attr_value(value)

        params = f.create_group("parameters")
        params.attrs["code_version"] = code_version()
        params.attrs["dt"] = sim.system.dt
        params.attrs["intruder"] = sim.system.intruder
        params.attrs["intruder_every"] = self.intruder_every
        params.attrs["frames_every"] = self.frames_every
        params.attrs["start_step"] = sim.state.step
        params.attrs["ledger_columns"] = to_json(list(LEDGER_COLUMNS))
        params.attrs["drive_json"] = to_json([float(v) for v in sim.state.drive])
        if self.config is not None:
            params.attrs["config_json"] = to_json(_config_dict(self.config))
        write_system(params.create_group("system"), sim.system)

        obs = f.create_group("observables")
        intr = obs.create_group("intruder")
        step = self._make(intr, "step", (), np.int64, 1024)
        time = self._make(intr, "time", (), np.float64, 1024)
        self._series: dict[str, h5py.Dataset] = {"step": step, "time": time}
        for name, width in _SERIES.items():
            g = intr.create_group(name)
            g["step"] = step  # hard links: one step/time pair per series (H5MD allows this)
            g["time"] = time
            tail = () if width is None else (width,)
            self._series[name] = self._make(g, "value", tail, np.float64, 1024)
        energy = obs.create_group("energy")
        groups = [("ledger", len(LEDGER_COLUMNS))]
        if self.energies:
            groups += [("mechanical", len(ENERGY_COLUMNS)), ("balance_error", None)]
        for name, width in groups:
            g = energy.create_group(name)
            g["step"] = step
            g["time"] = time
            tail = () if width is None else (width,)
            self._series[name] = self._make(g, "value", tail, np.float64, 1024)
        energy["ledger"].attrs["columns"] = to_json(list(LEDGER_COLUMNS))
        if self.energies:
            energy["mechanical"].attrs["columns"] = to_json(list(ENERGY_COLUMNS))

        part = f.create_group("particles").create_group("all")
        part.create_dataset("radius", data=sim.system.bodies.radius)
        part.create_dataset("species", data=sim.system.bodies.kind)
        box = part.create_group("box")
        box.attrs["dimension"] = 2
        box.attrs["boundary"] = np.array([b"none", b"none"])
        if sim.system.box is not None:
            x_lo, x_hi, y_lo, y_hi = sim.system.box
            box.create_dataset("edges", data=np.array([x_hi - x_lo, y_hi - y_lo]))
            box.create_dataset("offset", data=np.array([x_lo, y_lo]))
        self._frames: dict[str, h5py.Dataset] = {}
        if self.frames_every:
            chunk = max(1, min(64, (1 << 20) // (16 * n)))  # about 1 MiB per chunk
            fstep = self._make(part, "frame_step", (), np.int64, 256)
            ftime = self._make(part, "frame_time", (), np.float64, 256)
            self._frames["step"] = fstep
            self._frames["time"] = ftime
            for name, tail in (("position", (n, 2)), ("velocity", (n, 2)), ("omega", (n,))):
                g = part.create_group(name)
                g["step"] = fstep
                g["time"] = ftime
                self._frames[name] = self._make(g, "value", tail, np.float64, chunk)

    # ---------------------------------------------------------------- recording
    def record(self, sim: Simulation | None = None, *, frame: bool | None = None) -> None:
        """Take an intruder sample now; also a frame if ``frame`` (default: if the step is due).

        A second call at the same step adds nothing, so series steps are strictly increasing.
        """
        sim = self.sim if sim is None else sim
        self._check_sim(sim)
        self._sample(sim)
        due = self.frames_every > 0 and sim.state.step % self.frames_every == 0
        if frame or (frame is None and due):
            self._frame(sim)

    def run(self, sim: Simulation | None = None, n_steps: int = 0) -> None:
        """Advance ``sim`` by ``n_steps``, recording at every multiple of the intervals."""
        sim = self.sim if sim is None else sim
        self._check_sim(sim)
        if n_steps < 0:
            raise ValueError(f"n_steps = {n_steps}: must be >= 0")
        target = sim.state.step + int(n_steps)
        while sim.state.step < target:
            step = sim.state.step
            nxt = min(target, (step // self.intruder_every + 1) * self.intruder_every)
            if self.frames_every:
                nxt = min(nxt, (step // self.frames_every + 1) * self.frames_every)
            sim.run(nxt - step)
            step = sim.state.step
            if step % self.intruder_every == 0:
                self._sample(sim)
            if self.frames_every and step % self.frames_every == 0:
                self._frame(sim)

    def _check_sim(self, sim: Simulation) -> None:
        if self._file is None:
            raise RuntimeError("TrajectoryWriter is not open (use it as a context manager)")
        if sim.system.n != self.sim.system.n:
            raise ValueError(f"record: {sim.system.n} bodies, the file holds {self.sim.system.n}")

    def _sample(self, sim: Simulation) -> None:
        st = sim.state
        step = st.step
        if step <= self._last_sample:
            return
        i = sim.system.intruder
        fx, fy = sim.drive_force()
        row = [
            step,
            step * sim.system.dt,
            (st.x[i], st.y[i]),
            (st.vx[i], st.vy[i]),
            st.omega[i],
            (fx, fy),
            st.ledger.copy(),
        ]
        if self.energies:
            e = sim.energy()
            row.append((e.kinetic, e.kinetic_rotational, e.elastic_normal, e.elastic_tangential))
            row.append(e.balance_error)
        self._buf.append(tuple(row))
        self._last_sample = step
        self.n_samples += 1
        if len(self._buf) >= self.buffer_size:
            self._flush()

    def _flush(self) -> None:
        if not self._buf:
            return
        names = ["step", "time", *_SERIES, "ledger"]
        if self.energies:
            names += ["mechanical", "balance_error"]
        cols = list(zip(*self._buf, strict=True))
        for name, col in zip(names, cols, strict=True):
            ds = self._series[name]
            old = ds.shape[0]
            ds.resize(old + len(col), axis=0)
            ds[old:] = np.asarray(col, dtype=ds.dtype)
        self._buf.clear()

    def _frame(self, sim: Simulation) -> None:
        st = sim.state
        if st.step <= self._last_frame:
            return
        k = self.n_frames
        for name in self._frames:
            self._frames[name].resize(k + 1, axis=0)
        self._frames["step"][k] = st.step
        self._frames["time"][k] = st.step * sim.system.dt
        self._frames["position"][k] = np.stack([st.x, st.y], axis=1)
        self._frames["velocity"][k] = np.stack([st.vx, st.vy], axis=1)
        self._frames["omega"][k] = st.omega
        self._last_frame = st.step
        self.n_frames += 1


def _config_dict(config: Any) -> Any:
    from .config import SimulationConfig, config_to_dict

    if isinstance(config, SimulationConfig):
        return config_to_dict(config)
    return config


def read_trajectory(path: PathLike) -> dict[str, Any]:
    """All series of a :class:`TrajectoryWriter` file as numpy arrays.

    Keys: ``step``, ``time``, ``x``, ``y``, ``vx``, ``vy``, ``omega``, ``fx``, ``fy`` (the intruder
    series), ``ledger`` (samples x 5, columns ``ledger_columns``), with energies also
    ``mechanical`` (samples x 4) and ``balance_error``; frames as ``frame_step``, ``frame_time``,
    ``frame_x``, ``frame_y``, ``frame_vx``, ``frame_vy``, ``frame_omega`` (frames x bodies);
    ``radius`` and ``kind``; and ``attrs``, a dict of the file's and ``/parameters`` attributes
    (JSON attributes decoded, ``config`` among them when one was given).
    """
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            got = _decode(f.attrs.get("format", "<none>"))
            if got != TRAJECTORY_FORMAT:
                raise SnapshotError(path, f"format is {got!r}, expected {TRAJECTORY_FORMAT!r}")
            intr = f["observables/intruder"]
            out: dict[str, Any] = {
                "step": intr["step"][()],
                "time": intr["time"][()],
            }
            pos, vel = intr["position/value"][()], intr["velocity/value"][()]
            force = intr["drive_force/value"][()]
            out.update(x=pos[:, 0], y=pos[:, 1], vx=vel[:, 0], vy=vel[:, 1])
            out.update(omega=intr["omega/value"][()], fx=force[:, 0], fy=force[:, 1])
            energy = f["observables/energy"]
            out["ledger"] = energy["ledger/value"][()]
            out["ledger_columns"] = tuple(json.loads(_decode(energy["ledger"].attrs["columns"])))
            if "mechanical" in energy:
                out["mechanical"] = energy["mechanical/value"][()]
                out["balance_error"] = energy["balance_error/value"][()]
            part = f["particles/all"]
            out["radius"] = part["radius"][()]
            out["kind"] = part["species"][()]
            if "position" in part:
                p, v = part["position/value"][()], part["velocity/value"][()]
                out.update(frame_step=part["frame_step"][()], frame_time=part["frame_time"][()])
                out.update(frame_x=p[..., 0], frame_y=p[..., 1], frame_vx=v[..., 0])
                out.update(frame_vy=v[..., 1], frame_omega=part["omega/value"][()])
            attrs = {k: _decode(v) for k, v in f.attrs.items()}
            for k, v in f["parameters"].attrs.items():
                v = _decode(v)
                if k.endswith("_json"):
                    attrs[k[: -len("_json")]] = json.loads(v)
                else:
                    attrs[k] = v
            out["attrs"] = attrs
            return out
    except SnapshotError:
        raise
    except (OSError, KeyError, ValueError) as exc:
        raise SnapshotError(path, f"unreadable trajectory ({type(exc).__name__}: {exc})") from exc


__all__ = [
    "ENERGY_COLUMNS",
    "LEDGER_COLUMNS",
    "SNAPSHOT_FORMAT",
    "SNAPSHOT_VERSION",
    "TRAJECTORY_FORMAT",
    "TRAJECTORY_VERSION",
    "SnapshotError",
    "TrajectoryWriter",
    "copy_simulation",
    "load_snapshot",
    "read_snapshot",
    "read_system",
    "read_trajectory",
    "save_snapshot",
    "snapshot_attrs",
    "to_json",
    "write_atomic",
    "write_system",
]
