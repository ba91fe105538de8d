"""A training's checkpoints: their names, atomic saves, and the newest intact one to resume from.

A checkpoint is ``checkpoints/ppo_N_steps.zip`` (the model after N env steps, whatever the
algorithm: the names are those of every training) with, when the training normalises,
``checkpoints/ppo_vecnormalize_N_steps.pkl`` beside it. An off-policy training (SAC, TQC) also
writes ``ppo_random_state_N_steps.pkl`` (the random generators' states) and
``ppo_replay_buffer_N_steps.pkl`` (SB3's ``save_replay_buffer``), which ``--resume`` needs to
continue the same learning; the replay buffer is large (its capacity times an observation, twice)
and is kept beside the newest checkpoint only. Every file is written atomically (the others
first, so a zip never stands without them): a full disk or a kill leaves the previous checkpoints
and no half-written one. A folder written before, or by other tools, may still hold a torn file:
:func:`find_checkpoint` skips it and names it.
"""

from __future__ import annotations

import io
import os
import pickle
import pickletools
import re
import zipfile
from pathlib import Path
from typing import Any, NamedTuple

from dem_core.support.files import write_bytes_atomic

PREFIX = "ppo"
#: The members every SB3 model zip holds.
MODEL_MEMBERS = ("data", "policy.pth")


class Checkpoint(NamedTuple):
    """A model to resume from: its env steps, its zip, its VecNormalize pickle (or None), and
    for an off-policy training its replay buffer and random state (or None)."""

    steps: int
    model: Path
    vecnormalize: Path | None
    replay_buffer: Path | None = None
    random_state: Path | None = None


def checkpoint_steps(zip_path: str | os.PathLike[str]) -> int | None:
    """The env steps of a checkpoint zip (``ppo_N_steps.zip``), None for any other file."""
    m = re.fullmatch(rf"{PREFIX}_(\d+)_steps\.zip", Path(zip_path).name)
    return int(m.group(1)) if m else None


def checkpoint_vecnormalize(zip_path: str | os.PathLike[str], steps: int) -> Path:
    """The VecNormalize pickle saved beside checkpoint ``zip_path`` (it may not exist)."""
    return Path(zip_path).with_name(f"{PREFIX}_vecnormalize_{steps}_steps.pkl")


def checkpoint_replay_buffer(zip_path: str | os.PathLike[str], steps: int) -> Path:
    """The replay buffer saved beside checkpoint ``zip_path`` (it may not exist)."""
    return Path(zip_path).with_name(f"{PREFIX}_replay_buffer_{steps}_steps.pkl")


def checkpoint_random_state(zip_path: str | os.PathLike[str], steps: int) -> Path:
    """The random generators' states saved beside checkpoint ``zip_path`` (it may not exist)."""
    return Path(zip_path).with_name(f"{PREFIX}_random_state_{steps}_steps.pkl")


def intact_model(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a complete SB3 model zip (every member readable, CRCs right)."""
    try:
        with zipfile.ZipFile(path) as z:
            return set(MODEL_MEMBERS) <= set(z.namelist()) and z.testzip() is None
    except (OSError, zipfile.BadZipFile, EOFError, ValueError):
        return False


def intact_pickle(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a complete pickle (read to its STOP opcode; nothing is executed)."""
    try:
        with open(path, "rb") as f:
            for _ in pickletools.genops(f):
                pass
        return True
    except (OSError, ValueError, EOFError):
        return False


def find_checkpoint(
    out: str | os.PathLike[str], need_vecnormalize: bool = False, need_replay_buffer: bool = False
) -> tuple[Checkpoint | None, list[Path]]:
    """The newest intact checkpoint in ``out/checkpoints`` (None if there is none) and the torn
    files passed over to find it (a zip that is not a whole model, or with ``need_vecnormalize``
    a missing or torn VecNormalize pickle beside it, or with ``need_replay_buffer`` a missing or
    torn replay buffer or random state), newest first."""
    found = sorted(((n, p) for p in (Path(out) / "checkpoints").glob(f"{PREFIX}_*_steps.zip")
                    if (n := checkpoint_steps(p)) is not None), reverse=True)  # fmt: skip
    skipped: list[Path] = []
    for steps, zip_path in found:
        norm = checkpoint_vecnormalize(zip_path, steps)
        if not intact_model(zip_path):
            skipped.append(zip_path)
            continue
        if norm.exists() and not intact_pickle(norm):
            skipped.append(norm)
            continue
        if need_vecnormalize and not norm.exists():
            skipped.append(norm)
            continue
        extra = (checkpoint_replay_buffer(zip_path, steps),
                 checkpoint_random_state(zip_path, steps))  # fmt: skip
        if need_replay_buffer:
            torn = [p for p in extra if not (p.exists() and intact_pickle(p))]
            if torn:
                skipped.extend(torn)
                continue
        buffer, state = (p if p.exists() else None for p in extra)
        return Checkpoint(steps, zip_path, norm if norm.exists() else None, buffer, state), skipped
    return None, skipped


def latest_checkpoint(out: str | os.PathLike[str]) -> Checkpoint | None:
    """The newest intact checkpoint in ``out/checkpoints`` (None if there is none)."""
    return find_checkpoint(out)[0]


def save_model(model: Any, path: str | os.PathLike[str]) -> None:
    """``model.save`` to ``path`` atomically (built in memory, then renamed into place)."""
    buffer = io.BytesIO()
    model.save(buffer)
    write_bytes_atomic(path, buffer.getvalue())


def save_vecnormalize(venv: Any, path: str | os.PathLike[str]) -> None:
    """What ``VecNormalize.save`` writes (the pickled wrapper), atomically."""
    write_bytes_atomic(path, pickle.dumps(venv))


def save_checkpoint(model: Any, directory: str | os.PathLike[str], steps: int) -> Path:
    """Checkpoint ``ppo_{steps}_steps`` of ``model`` in ``directory``: for an off-policy model
    its random state and replay buffer first (the older replay buffers deleted once the zip is
    written), then its VecNormalize, then the zip."""
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    from .algorithms import random_state_bytes, replay_buffer_bytes

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    zip_path = directory / f"{PREFIX}_{steps}_steps.zip"
    off_policy = isinstance(model, OffPolicyAlgorithm)
    if off_policy:
        write_bytes_atomic(checkpoint_random_state(zip_path, steps), random_state_bytes(model))
        write_bytes_atomic(checkpoint_replay_buffer(zip_path, steps), replay_buffer_bytes(model))
    norm = model.get_vec_normalize_env()
    if norm is not None:
        save_vecnormalize(norm, checkpoint_vecnormalize(zip_path, steps))
    save_model(model, zip_path)
    if off_policy:
        keep = checkpoint_replay_buffer(zip_path, steps)
        for old in directory.glob(f"{PREFIX}_replay_buffer_*_steps.pkl"):
            if old != keep:
                old.unlink(missing_ok=True)
    return zip_path


__all__ = [
    "Checkpoint",
    "checkpoint_random_state",
    "checkpoint_replay_buffer",
    "checkpoint_steps",
    "checkpoint_vecnormalize",
    "find_checkpoint",
    "intact_model",
    "intact_pickle",
    "latest_checkpoint",
    "save_checkpoint",
    "save_model",
    "save_vecnormalize",
]
