"""Checkpoints of one run (:func:`agents.sweeps.run.execute`), so that a long run survives
interruption and a finished one can be extended to a longer time cap.

A checkpoint is one HDF5 file, ``ckpt-<step>.h5`` in the run's checkpoint folder, written
atomically: a complete :mod:`dem_core.storage.snapshot` snapshot of the simulation (``/system``,
``/state``: it loads with :func:`dem_core.storage.snapshot.load_snapshot`) plus a group ``/run``
with everything the run itself has accumulated at that step: the intruder and near-intruder series
sampled so far, the kernel's per-step log of the intruder, the jam detector and the policy. The
run's settings are stored with it (``spec_json``) and each part carries a SHA-256 of its content,
so a damaged file is detected and skipped, never resumed from.

A checkpoint is taken at step k once everything the run does at k (control, samples, jam test)
is done, and before the extra intruder sample a run takes when its time cap falls between two
samples. So the state at k is exactly that of any run with the same settings and a time cap at
or beyond k: resuming it, with the same cap or a longer one, gives the same bits as a run that
was never interrupted (the kernel's steps split freely between calls, ``dem_core.Simulation``).
Runs with the same settings but different time caps therefore share their checkpoints
(:func:`lineage`); ``time_cap`` is the one setting a resume may change.
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from dem_core import Simulation
from dem_core.configuration.config import ConfigError
from dem_core.storage.snapshot import SnapshotError, read_snapshot, save_snapshot
from dem_core.support.hashing import content_hash, json_hash, to_json
from dem_core.support.schema import check_arguments

CHECKPOINT_FORMAT = "undulate-run-checkpoint"
CHECKPOINT_VERSION = 1
_NAME = re.compile(r"^ckpt-(\d{12})\.h5$")

#: The RunSpec fields a resume may change: the cap only says where the run stops.
EXTENSIBLE = ("time_cap",)

#: ``undulate run`` options of the RunSpec fields, for messages that name what to change.
OPTION_OF = {
    "packing_fraction": "--phi", "omega": "--omega", "F0": "--F0", "seed": "--seed",
    "preset": "--preset", "policy": "--policy", "time_cap": "--time-cap",
    "jam_window": "--jam-window", "jam_min_progress": "--jam-min-progress",
    "packing_protocol": "--packing-protocol", "basal_rule": "--basal-rule",
    "packing_basal_rule": "--packing-basal-rule", "initial_speed": "--initial-speed",
    "intruder_basal_rule": "--intruder-basal-rule", "sample_every": "--sample-every",
    "contact_every": "--contact-every",
}  # fmt: skip


class CheckpointError(ValueError):
    """A resume that cannot be done as asked (other settings, a checkpoint past the cap)."""


@dataclass(frozen=True)
class Checkpointing:
    """Where and how often a run writes its checkpoints.

    ``every``: physical time between checkpoints (s; None: not by physical time); ``minutes``:
    wall-clock minutes between checkpoints (None: not by wall time); a checkpoint is written at
    the first step at which either is due. ``keep``: how many of the newest checkpoints are kept
    while the run goes (older ones are deleted once a newer one is on disk); when the run ends
    only the newest is kept. ``final``: write a checkpoint at the time cap, from which the run
    can be extended to a longer cap (None: only if the run wrote a checkpoint before, so that
    short runs leave no folder behind).
    """

    directory: str
    every: float | None = None
    minutes: float | None = 10.0
    keep: int = 2
    final: bool | None = None

    def __post_init__(self) -> None:
        for name, value in check_arguments(self, _RULES, ConfigError, "checkpoint").items():
            object.__setattr__(self, name, value)

    @classmethod
    def of(cls, value: Checkpointing | Mapping[str, Any]) -> Checkpointing:
        return value if isinstance(value, Checkpointing) else cls(**dict(value))

    def every_steps(self, dt: float) -> int | None:
        """``every`` in steps of ``dt`` (at least one), None if not set."""
        return None if self.every is None else max(1, round(self.every / dt))


_RULES: dict[str, dict[str, Any]] = {
    "directory": {"path": True},
    "every": {"lo": 0.0, "lo_open": True},
    "minutes": {"lo": 0.0, "lo_open": True},
    "keep": {"lo": 1},
}


def lineage(identity: Mapping[str, Any]) -> dict[str, Any]:
    """A run's settings without those a resume may change: equal for runs that share
    checkpoints."""
    return {k: v for k, v in identity.items() if k not in EXTENSIBLE}


def lineage_key(identity: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of :func:`lineage`."""
    return json_hash(lineage(identity))


@dataclass
class Loaded:
    """A checkpoint read back: the simulation, the run's step count ``k`` since its start, its
    series, the kernel's per-step log and the JSON-able rest (``scalars``)."""

    path: Path
    sim: Simulation
    k: int
    intruder: dict[str, np.ndarray]
    contacts: dict[str, np.ndarray]
    driven_log: np.ndarray
    scalars: dict[str, Any]
    spec: dict[str, Any]


def restore_series(start: Loaded, intr: dict[str, list], cont: dict[str, list]) -> None:
    """Put a checkpoint's series back into the run's lists, as the run itself built them (Python
    floats and ints, bools, one sector array per sample): the same bits come out at the end."""
    for key in intr:
        a = start.intruder[key]
        intr[key] = [bool(v) for v in a] if key == "held" else a.tolist()
    for key in cont:
        a = start.contacts[key]
        cont[key] = [row.copy() for row in a] if key == "sectors" else a.tolist()


def path_for(directory: str | os.PathLike[str], k: int) -> Path:
    return Path(directory) / f"ckpt-{k:012d}.h5"


def checkpoints(directory: str | os.PathLike[str]) -> list[tuple[int, Path]]:
    """(k, path) of the checkpoint files in ``directory``, newest (largest k) first."""
    d = Path(directory)
    if not d.is_dir():
        return []
    found = []
    for p in d.iterdir():
        m = _NAME.match(p.name)
        if m is not None and p.is_file():
            found.append((int(m.group(1)), p))
    return sorted(found, reverse=True)


def write(
    directory: str | os.PathLike[str],
    sim: Simulation,
    k: int,
    spec_identity: Mapping[str, Any],
    intruder: Mapping[str, np.ndarray],
    contacts: Mapping[str, np.ndarray],
    driven_log: np.ndarray,
    scalars: Mapping[str, Any],
) -> Path:
    """Write the checkpoint of step ``k`` (steps since the run's start) atomically; its path."""
    path = path_for(directory, k)
    path.parent.mkdir(parents=True, exist_ok=True)
    log = np.array(driven_log, dtype=np.float64)
    digest = _run_digest(intruder, contacts, log, scalars)
    spec_json = to_json(dict(spec_identity))

    def extra(f: h5py.File) -> None:
        g = f.create_group("run")
        for name, arrays in (("intruder", intruder), ("contacts", contacts)):
            sub = g.create_group(name)
            for key, value in arrays.items():
                sub.create_dataset(key, data=value)
        g.create_dataset("driven_log", data=log)
        g.attrs["scalars_json"] = to_json(dict(scalars))
        g.attrs["run_sha256"] = digest

    attrs = {
        "checkpoint_format": CHECKPOINT_FORMAT,
        "checkpoint_format_version": CHECKPOINT_VERSION,
        "spec_json": spec_json,
        "lineage_key": lineage_key(spec_identity),
        "run_step": int(k),
    }
    save_snapshot(sim, path, attrs, extra=extra)
    return path


def _run_digest(intruder, contacts, log, scalars) -> str:
    return content_hash(dict(intruder), dict(contacts), {"driven_log": log},
                        scalars=dict(scalars))  # fmt: skip


def read(path: str | os.PathLike[str]) -> Loaded:
    """Read one checkpoint; :class:`SnapshotError` if it is damaged or not a checkpoint."""
    path = Path(path)
    sim, attrs = read_snapshot(path)  # the simulation's own checksum is verified here
    if attrs.get("checkpoint_format") != CHECKPOINT_FORMAT:
        raise SnapshotError(path, "a snapshot, but not a run checkpoint")
    if int(attrs.get("checkpoint_format_version", -1)) != CHECKPOINT_VERSION:
        raise SnapshotError(
            path, f"checkpoint format version {attrs.get('checkpoint_format_version')!r}, "
            f"this code reads {CHECKPOINT_VERSION}",
        )  # fmt: skip
    try:
        with h5py.File(path, "r") as f:
            g = f["run"]
            intruder = {k: g["intruder"][k][()] for k in g["intruder"]}
            contacts = {k: g["contacts"][k][()] for k in g["contacts"]}
            log = g["driven_log"][()]
            scalars = json.loads(_text(g.attrs["scalars_json"]))
            digest = _text(g.attrs["run_sha256"])
    except (OSError, KeyError, ValueError) as exc:
        raise SnapshotError(path, f"unreadable run group ({type(exc).__name__}: {exc})") from exc
    if _run_digest(intruder, contacts, log, scalars) != digest:
        raise SnapshotError(path, "content checksum mismatch in /run: the file is corrupt")
    return Loaded(
        path=path, sim=sim, k=int(attrs["run_step"]), intruder=intruder, contacts=contacts,
        driven_log=log, scalars=scalars, spec=json.loads(attrs["spec_json"]),
    )  # fmt: skip


def _text(v: Any) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def differences(stored: Mapping[str, Any], wanted: Mapping[str, Any]) -> list[str]:
    """The settings (RunSpec fields) in which two identities differ, a resume excepted."""
    a, b = lineage(stored), lineage(wanted)
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def describe_difference(stored: Mapping[str, Any], wanted: Mapping[str, Any], key: str) -> str:
    option = OPTION_OF.get(key)
    name = f"{key} ({option})" if option else key
    return f"{name}: the checkpoint has {stored.get(key, '(default)')!r}, this run " \
           f"{wanted.get(key, '(default)')!r}"  # fmt: skip


def latest(
    directory: str | os.PathLike[str],
    spec_identity: Mapping[str, Any],
    cap_steps: int,
    warn=None,
) -> Loaded | None:
    """The newest intact checkpoint in ``directory`` that a run with ``spec_identity`` and a cap
    of ``cap_steps`` steps can resume from; None if the folder holds none.

    Damaged files are skipped with a warning (``warn(line)``, default stderr). Raises
    :class:`CheckpointError` if the newest intact checkpoint was made with other settings (it
    names them), if every checkpoint lies beyond the cap (a shorter cap than one already run:
    the run's result is then the one of that shorter cap, computed afresh), or if there are
    checkpoints and none of them can be read (rather than silently starting hours of work again).
    """
    warn = warn or (lambda line: print(line, file=sys.stderr))
    beyond: int | None = None
    found = checkpoints(directory)
    unreadable = 0
    for k, path in found:
        try:
            loaded = read(path)
        except SnapshotError as exc:
            warn(f"checkpoint {path.name}: skipped: {exc}")
            unreadable += 1
            continue
        diff = differences(loaded.spec, spec_identity)
        if diff:
            lines = "; ".join(describe_difference(loaded.spec, spec_identity, d) for d in diff)
            raise CheckpointError(
                f"--resume: the checkpoints in {directory} belong to a run with other settings "
                f"({lines}); resume with the checkpoint's settings, or give another "
                "--checkpoint-dir to start this run afresh"
            )
        if loaded.k > cap_steps:
            beyond = k if beyond is None else beyond
            continue
        return loaded
    if found and unreadable == len(found):
        raise CheckpointError(
            f"--resume: none of the {len(found)} checkpoint(s) in {directory} can be read (see "
            "the lines above); move them away to start this run from the beginning"
        )
    if beyond is not None:
        raise CheckpointError(
            f"--resume: every checkpoint in {directory} lies beyond this run's time cap (the "
            f"newest usable is at step {beyond}, past {cap_steps}); give a time cap at or above "
            "it, or another --checkpoint-dir to run the shorter cap afresh"
        )
    return None


def prune(directory: str | os.PathLike[str], keep: int) -> None:
    """Delete all but the ``keep`` newest checkpoints (best effort: a file already gone is
    fine)."""
    for _, path in checkpoints(directory)[keep:]:
        try:
            path.unlink()
        except FileNotFoundError:
            pass


__all__ = [
    "CHECKPOINT_FORMAT",
    "CHECKPOINT_VERSION",
    "CheckpointError",
    "Checkpointing",
    "Loaded",
    "checkpoints",
    "latest",
    "lineage",
    "lineage_key",
    "prune",
    "read",
    "restore_series",
    "write",
]
