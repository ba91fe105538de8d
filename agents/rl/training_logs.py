"""A training folder's logs across ``--resume`` (nothing before the checkpoint lost), its curves.

SB3's CSV logger opens ``tb/progress.csv`` for writing, which empties it; a resumed training
instead continues the file (:class:`ContinuingCSVOutputFormat`). A resumed training starts again
from its checkpoint's step, so the rows an interrupted training logged after that checkpoint are
dropped first (:func:`continue_logs`): each step is logged once. ``train_info.json`` keeps one
entry per finished segment of the training (:func:`training_info`), its totals over them all.
:func:`plot_learning_curves` draws the logs.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from stable_baselines3.common.logger import CSVOutputFormat, Logger, make_output_format

from dem_core.support.files import write_text_atomic

PROGRESS_FILE = Path("tb") / "progress.csv"
EPISODES_FILE = "episodes.csv"
INFO_FILE = "train_info.json"
#: The column of each CSV log that holds the env steps a row was logged at.
STEP_COLUMNS = {str(PROGRESS_FILE): "time/total_timesteps", EPISODES_FILE: "timesteps"}
#: Per-segment quantities whose totals train_info.json reports (summed over the segments).
SUMMED = ("wall_time_s", "rollout_s", "update_s", "env_step_s", "env_steps_timed")


class ContinuingCSVOutputFormat(CSVOutputFormat):
    """SB3's CSV writer on an existing file: its rows are kept and new rows appended under its
    header (a new column widens the old rows, as SB3 does within one training)."""

    def __init__(self, filename: str | os.PathLike[str]) -> None:
        path = Path(filename)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.touch()
        self.file = open(path, "r+")  # noqa: SIM115 (closed by SB3's logger, like its own)
        header = self.file.readline().rstrip("\n")
        self.keys: list[str] = header.split(",") if header else []
        self.file.seek(0, os.SEEK_END)
        self.separator = ","
        self.quotechar = '"'


def make_logger(folder: str | os.PathLike[str], verbose: int) -> Logger:
    """SB3's logger of a training (stdout when ``verbose``, TensorBoard, and the CSV continued)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    names = ["stdout", "tensorboard"] if verbose else ["tensorboard"]
    formats = [make_output_format(name, str(folder)) for name in names]
    return Logger(str(folder), [*formats, ContinuingCSVOutputFormat(folder / "progress.csv")])


def _step(value: str | None) -> float:
    try:
        return float(value) if value not in (None, "") else -math.inf
    except ValueError:
        return -math.inf


def trim_csv(path: Path, column: str, last_step: int) -> int:
    """Drop the rows of CSV ``path`` logged after env step ``last_step`` (by ``column``), and a
    last row cut off by a kill (no newline at its end); other rows without a step are kept.
    Returns the rows kept. A missing file is left missing."""
    if not path.is_file():
        return 0
    with open(path, newline="") as f:
        text = f.read()
    rows = list(csv.reader(io.StringIO(text)))
    # A row the killed training had begun to write: the rows appended next would continue its
    # line (and a step cut to its first digits would pass for an earlier one).
    torn = bool(rows) and not text.endswith("\n")
    if torn:
        rows.pop()
    if not rows or column not in rows[0]:
        kept, changed = rows[1:], torn
    else:
        i = rows[0].index(column)
        kept = [r for r in rows[1:] if _step(r[i] if i < len(r) else None) <= last_step]
        changed = torn or len(kept) < len(rows) - 1
    if changed:
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerows(rows[:1] + kept)
        write_text_atomic(path, buffer.getvalue())
    return len(kept)


def continue_logs(out: str | os.PathLike[str], last_step: int) -> None:
    """Before a training in ``out`` resumes from env step ``last_step``: drop the CSV rows logged
    after it (an interrupted training went on past its last checkpoint)."""
    out = Path(out)
    for name, column in STEP_COLUMNS.items():
        trim_csv(out / name, column, last_step)


def previous_segments(out: str | os.PathLike[str], last_step: int) -> list[dict[str, Any]]:
    """The finished segments of the training in ``out`` up to env step ``last_step`` (from its
    ``train_info.json``; [] if there is none or it is unreadable)."""
    try:
        info = json.loads((Path(out) / INFO_FILE).read_text())
    except (OSError, ValueError):
        return []
    if not isinstance(info, Mapping):
        return []
    segments = info.get("segments")
    if not isinstance(segments, list):  # written before segments were kept: one segment
        segments = [{k: info.get(k) for k in ("resumed_from", "timesteps", "episodes", *SUMMED)}]
    return [dict(s) for s in segments if isinstance(s, Mapping)
            and isinstance(s.get("timesteps"), int) and s["timesteps"] <= last_step]  # fmt: skip


def count_rows(path: Path) -> int:
    """Data rows of a CSV file (0 if it is missing)."""
    if not path.is_file():
        return 0
    with open(path, newline="") as f:
        return max(sum(1 for _ in csv.reader(f)) - 1, 0)


def training_info(
    out: str | os.PathLike[str],
    segment: Mapping[str, Any],
    earlier: Sequence[Mapping[str, Any]],
    extra: Mapping[str, Any],
) -> dict[str, Any]:
    """``train_info.json`` of a training whose latest segment is ``segment``: the totals over
    ``earlier`` and it (wall time, timing; the episodes in ``episodes.csv``), the steps of the
    whole training, and ``segments`` (each with ``resumed_from``, ``timesteps``, its own wall
    time and episodes). Segments interrupted before they finished are not among them."""
    segments = [*map(dict, earlier), dict(segment)]
    totals = {k: float(sum(float(s.get(k) or 0.0) for s in segments)) for k in SUMMED}
    totals["env_steps_timed"] = int(totals["env_steps_timed"])
    steps = sum(int(s.get("timesteps") or 0) - int(s.get("resumed_from") or 0) for s in segments)
    wall = totals["wall_time_s"]
    return {
        **totals,
        "timesteps": int(segment["timesteps"]),
        "resumed_from": int(segment["resumed_from"]),
        "steps_per_s": steps / wall if wall > 0 else float("nan"),
        "episodes": count_rows(Path(out) / EPISODES_FILE),
        **extra,
        "segments": segments,
    }


def plot_learning_curves(
    run_dir: str | os.PathLike[str],
    path: str | os.PathLike[str] | None = None,
    baselines: Sequence[Mapping[str, Any]] | None = None,
    window: int = 20,
) -> Path | None:
    """Learning curves of a training directory (``episodes.csv``, ``tb/progress.csv``) to a PNG.

    Panels against env steps: episode return, progress per dissipated energy, mean velocity
    (running means over ``window`` episodes) and the outcome rates per rollout. ``baselines``
    (rows of ``agents.rl.evaluate``'s summary) are drawn as horizontal lines. Returns the path, or
    None if matplotlib is missing or nothing was logged.
    """
    import numpy as np
    import yaml

    from dem_core.measurement.jam import EPISODE_OUTCOMES, REACHED

    from .algorithms import algorithm_of

    try:
        import matplotlib  # noqa: F401  (an optional dependency: no figure without it)
    except ImportError:
        return None
    from ..common.figures import subplots

    run_dir = Path(run_dir)
    path = Path(path) if path is not None else run_dir / "learning_curves.png"
    with open(run_dir / "episodes.csv") as f:
        eps = list(csv.DictReader(f))
    if not eps:
        return None
    t = np.array([float(e["timesteps"]) for e in eps])
    saved = run_dir / "config.yaml"
    algorithm = algorithm_of(yaml.safe_load(saved.read_text()) or {}) if saved.is_file() else "ppo"

    def smooth(key: str) -> np.ndarray:
        v = np.array([float(e[key]) for e in eps])
        k = min(window, len(v))
        c = np.cumsum(np.insert(v, 0, 0.0))
        head = c[1:k] / np.arange(1, k)
        return np.concatenate([head, (c[k:] - c[:-k]) / k])

    fig, axes = subplots(2, 2, figsize=(10, 7), sharex=True)
    panels = [
        ("episode_return", "episode return", 1.0, None),
        ("progress_per_energy", "progress per energy F0 dx / E_diss", 1.0, "progress_per_energy"),
        ("mean_velocity", "mean velocity (mm/s)", 1e3, "mean_velocity"),
    ]
    for ax, (key, label, scale, base_key) in zip(axes.flat, panels, strict=False):
        v = np.array([float(e[key]) for e in eps])
        ax.plot(t, scale * v, ".", ms=2, alpha=0.3, color="C0")
        ax.plot(t, scale * smooth(key), color="C0",
                label=f"{algorithm.upper()} (mean of {window} episodes)")
        for i, b in enumerate(baselines or []):
            if base_key is None or b.get("policy") != "sinusoid":
                continue
            ax.axhline(
                scale * float(b[base_key]), ls="--", lw=0.8, color=f"C{i + 1}",
                label=f"sinusoid omega={float(b['omega']):g} (held-out)",
            )  # fmt: skip
        ax.set_ylabel(label)
    axes.flat[1].legend(fontsize=7)
    ax = axes.flat[3]
    prog = run_dir / "tb" / "progress.csv"
    if prog.exists():
        with open(prog) as f:
            rows = [r for r in csv.DictReader(f) if r.get(f"physics/rate_{REACHED}")]
        ts = [float(r["time/total_timesteps"]) for r in rows]
        for o in EPISODE_OUTCOMES:
            ax.plot(ts, [float(r[f"physics/rate_{o}"]) for r in rows], label=o)
        ax.legend(fontsize=8)
    ax.set_ylabel("outcome rate per rollout")
    for ax in axes[1]:
        ax.set_xlabel("env steps")
    fig.suptitle(f"{algorithm.upper()} training: {run_dir.name}")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


__all__ = [
    "ContinuingCSVOutputFormat",
    "continue_logs",
    "count_rows",
    "make_logger",
    "plot_learning_curves",
    "previous_segments",
    "training_info",
    "trim_csv",
]
