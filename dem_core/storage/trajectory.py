"""Trajectories: a run's intruder time series and, optionally, full-particle frames, in one HDF5
file in the H5MD 1.1 layout (:class:`TrajectoryWriter` / :func:`read_trajectory`; see
:mod:`dem_core.storage.h5md`). Files of format version 1 (intruder series under ``/observables``)
are still read.

The file is built under a temporary name and renamed onto its final name only when the writer
closes cleanly (:mod:`dem_core.support.files`), so a crash leaves the previous file, never half of
one.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..engine import layout as _k
from ..engine.simulation import Simulation
from ..support.files import commit, discard, temp_path
from ..support.hashing import to_json
from ..support.version import code_version
from . import h5md
from .hdf5 import RESERVED_ATTRS, PathLike, SnapshotError, attr_value, decode, write_system

TRAJECTORY_FORMAT = "undulate-trajectory"
TRAJECTORY_VERSION = 2  # 2: H5MD 1.1 (particles/intruder, units); 1 is still read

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

    Intruder samples (the particles group ``/particles/intruder``, one body:
    ``{position,velocity,omega,drive_force}``, values of shape (samples, 1, ...)) and the
    energy ledger (``/observables/energy/ledger``; with ``energies`` also the kinetic and elastic
    energies and the balance error) are taken at steps that are multiples of ``intruder_every``;
    full frames (``/particles/all/{position,velocity,omega}``) at multiples of ``frames_every``
    (0: no frames). Each H5MD element has ``value``, ``step`` and ``time`` (hard links to one shared
    pair per sampling) and every physical quantity a ``unit``; both particles groups have a
    ``box``. ``drive_force`` at a sample is the force the next step applies, i.e.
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
        self._tmp = temp_path(self.path)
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
            commit(self._tmp, self.path)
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
        discard(self._tmp)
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
        h5md.write_header(f, code_version())
        f.attrs["format"] = TRAJECTORY_FORMAT
        f.attrs["format_version"] = TRAJECTORY_VERSION
        f.attrs["code_version"] = code_version()
        f.attrs["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        for key, value in self.attrs.items():
            if key in RESERVED_ATTRS:
                raise ValueError(f"TrajectoryWriter: attr {key!r} is reserved by the format")
            f.attrs[key] = attr_value(value)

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

        # The intruder's samples: particles group `intruder` (1 body); its position element owns
        # the sampling's step and time, the other elements hard-link them (H5MD allows this).
        intr = f.create_group("particles/intruder")
        h5md.write_box(intr, sim.system.box)
        self._series: dict[str, h5py.Dataset] = {}
        for name, width in _SERIES.items():
            g = intr.create_group(name)
            if not self._series:
                step = self._make(g, "step", (), np.int64, 1024)
                time = h5md.set_unit(self._make(g, "time", (), np.float64, 1024), "s")
                self._series.update(step=step, time=time)
            else:
                g["step"], g["time"] = step, time
            tail = (1,) if width is None else (1, width)
            value = self._make(g, "value", tail, np.float64, 1024)
            self._series[name] = h5md.set_unit(value, h5md.STATE_UNITS[name])
        energy = f.create_group("observables/energy")
        groups = [("ledger", len(LEDGER_COLUMNS))]
        if self.energies:
            groups += [("mechanical", len(ENERGY_COLUMNS)), ("balance_error", None)]
        for name, width in groups:
            g = energy.create_group(name)
            g["step"] = step
            g["time"] = time
            tail = () if width is None else (width,)
            value = self._make(g, "value", tail, np.float64, 1024)
            self._series[name] = h5md.set_unit(value, "J")
        energy["ledger"].attrs["columns"] = to_json(list(LEDGER_COLUMNS))
        if self.energies:
            energy["mechanical"].attrs["columns"] = to_json(list(ENERGY_COLUMNS))

        part = f.create_group("particles/all")
        h5md.write_fixed(part, "radius", sim.system.bodies.radius, "m")
        h5md.write_fixed(part, "species", sim.system.bodies.kind, None)
        h5md.write_box(part, sim.system.box)
        self._frames: dict[str, h5py.Dataset] = {}
        if self.frames_every:
            chunk = max(1, min(64, (1 << 20) // (16 * n)))  # about 1 MiB per chunk
            for name, tail in (("position", (n, 2)), ("velocity", (n, 2)), ("omega", (n,))):
                g = part.create_group(name)
                if not self._frames:
                    fstep = self._make(g, "step", (), np.int64, 256)
                    ftime = h5md.set_unit(self._make(g, "time", (), np.float64, 256), "s")
                    self._frames.update(step=fstep, time=ftime)
                else:
                    g["step"], g["time"] = fstep, ftime
                value = self._make(g, "value", tail, np.float64, chunk)
                self._frames[name] = h5md.set_unit(value, h5md.STATE_UNITS[name])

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
            ((st.x[i], st.y[i]),),
            ((st.vx[i], st.vy[i]),),
            (st.omega[i],),
            ((fx, fy),),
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
    from ..configuration.config import SimulationConfig, config_to_dict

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
            got = decode(f.attrs.get("format", "<none>"))
            if got != TRAJECTORY_FORMAT:
                raise SnapshotError(path, f"format is {got!r}, expected {TRAJECTORY_FORMAT!r}")
            if "particles/intruder" in f:  # format version 2 (H5MD 1.1): one body, (T, 1, ...)
                intr = f["particles/intruder"]
                cut = {k: intr[f"{k}/value"][()][:, 0] for k in _SERIES}
                out: dict[str, Any] = {
                    "step": intr["position/step"][()], "time": intr["position/time"][()]
                }
            else:  # format version 1: the series under observables/intruder
                intr = f["observables/intruder"]
                cut = {k: intr[f"{k}/value"][()] for k in _SERIES}
                out = {"step": intr["step"][()], "time": intr["time"][()]}
            pos, vel, force = cut["position"], cut["velocity"], cut["drive_force"]
            out.update(x=pos[:, 0], y=pos[:, 1], vx=vel[:, 0], vy=vel[:, 1])
            out.update(omega=cut["omega"], fx=force[:, 0], fy=force[:, 1])
            energy = f["observables/energy"]
            out["ledger"] = energy["ledger/value"][()]
            out["ledger_columns"] = tuple(json.loads(decode(energy["ledger"].attrs["columns"])))
            if "mechanical" in energy:
                out["mechanical"] = energy["mechanical/value"][()]
                out["balance_error"] = energy["balance_error/value"][()]
            part = f["particles/all"]
            out["radius"] = part["radius"][()]
            out["kind"] = part["species"][()]
            if "position" in part:
                p, v = part["position/value"][()], part["velocity/value"][()]
                frame = part["position"] if "frame_step" not in part else {
                    "step": part["frame_step"], "time": part["frame_time"]}  # version 1
                out.update(frame_step=frame["step"][()], frame_time=frame["time"][()])
                out.update(frame_x=p[..., 0], frame_y=p[..., 1], frame_vx=v[..., 0])
                out.update(frame_vy=v[..., 1], frame_omega=part["omega/value"][()])
            attrs = {k: decode(v) for k, v in f.attrs.items()}
            for k, v in f["parameters"].attrs.items():
                v = decode(v)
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
    "TRAJECTORY_FORMAT",
    "TRAJECTORY_VERSION",
    "TrajectoryWriter",
    "read_trajectory",
]
