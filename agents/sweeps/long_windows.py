"""The long windows of docs/long_runs.md as the verdict reads them: the newest kept checkpoint of
the 40 s ``stop`` window, the run files of the other ``stop`` windows at phi = 0.807 (omega = 10,
a constant force) and those of the 10 s ``coulomb_before_drive`` windows. Absent files are
skipped. ``python -m agents.sweeps.long_windows`` writes the table of every window's run file,
``docs/long_runs.csv``, with the columns of the basal study's per-run tables."""

from __future__ import annotations

import argparse
import glob
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: The 40 s `stop` window at phi = 0.807: its kept checkpoints.
LONG_STOP = Path("long_runs") / "stop_0807"
#: The other `stop` windows at phi = 0.807 (another omega or policy): one run file per folder.
LONG_STOP_RUNS = "long_runs/stop_0807_*/run.h5"
#: The long `coulomb_before_drive` windows: one run file per folder.
LONG_HOLD = "long_runs/cbd_*/run.h5"
#: Every long window: one run file per folder of docs/long_runs/.
LONG_RUNS = "long_runs/*/run.h5"
#: The table of those run files (docs/), one row per file.
LONG_RUNS_TABLE = "long_runs.csv"


def long_stop_window(docs: str | Path) -> dict[str, float] | None:
    """The long `stop` window at phi = 0.807 (docs/long_runs.md), from its newest kept checkpoint:
    physical time reached, held fraction of the steps, largest speed per step, x-progress, and the
    mean load along x over the last second."""
    paths = sorted(glob.glob(str(Path(docs) / LONG_STOP / "ckpt-*.h5")))
    if not paths:
        return None
    import h5py

    with h5py.File(paths[-1], "r") as f:
        log = f["run/driven_log"][()]  # steps, held steps, first step above v' (0: none), max speed
        t, x, fcx = (f[f"run/intruder/{k}"][()] for k in ("time", "x", "fcx"))
        reached = float(f.attrs["time"])
    return {"held_fraction": float(log[1] / log[0]), "first_above": float(log[2]),
            **_motion(reached, float(log[3]), t, x, fcx)}  # fmt: skip


def _motion(reached: float, max_speed: float, t, x, fcx) -> dict[str, float]:
    """What every `stop` window reports from its intruder series: physical time reached, largest
    speed per step, x-progress, and the mean load along x over the last second."""
    return {"time": reached, "max_speed": max_speed, "delta_x": float(x[-1] - x[0]),
            "load_x_last_second": float(np.mean(fcx[t > reached - 1.0]))}  # fmt: skip


def long_stop_runs(docs: str | Path) -> list[dict[str, Any]]:
    """The other `stop` windows at phi = 0.807 (docs/long_runs.md), one dict per run file: omega,
    policy, first breakout time (nan: none) and the fields of :func:`long_stop_window`, the held
    fraction from the run's ``unheld_fraction``. Sorted constant force last, then by omega down."""
    from .run import load_run

    out = []
    for path in sorted(glob.glob(str(Path(docs) / LONG_STOP_RUNS))):
        run = load_run(path)
        a, m, i = run["attrs"], run["metrics"], run["intruder"]
        if a.get("basal_rule") != "stop" or a.get("intruder_basal_rule") not in (None, "stop"):
            continue
        out.append({"omega": float(a["omega"]), "policy": str(a["policy"]),
                    "F0": float(a["F0"]), "packing_fraction": float(a["packing_fraction"]),
                    "held_fraction": 1.0 - float(m["unheld_fraction"]),
                    "first_breakout_time": float(m["first_breakout_time"]),
                    **_motion(float(a["physical_time"]), float(m["max_speed_per_step"]),
                              i["time"], i["x"], i["fcx"])})  # fmt: skip
    return sorted(out, key=lambda w: (w["policy"] == "constant", -w["omega"]))


def drive_label(w: Mapping[str, Any]) -> str:
    """'omega 10' for a sinusoid, 'constant force' for a constant one."""
    return "constant force" if w["policy"] == "constant" else f"omega {w['omega']:g}"


def _broke_out(w: Mapping[str, Any]) -> bool:
    return math.isfinite(w["first_breakout_time"]) or w["held_fraction"] < 1.0


def long_hold_windows(docs: str | Path) -> list[dict[str, Any]]:
    """The long `coulomb_before_drive` windows (docs/long_runs.md), one dict per run file:
    packing fraction, seed, time cap, first breakout time (nan: none), outcome and duration."""
    from .run import load_run

    out = []
    for path in sorted(glob.glob(str(Path(docs) / LONG_HOLD))):
        run = load_run(path)
        a, m = run["attrs"], run["metrics"]
        if a.get("basal_rule") != "coulomb_before_drive" or a.get("intruder_basal_rule") not in (
                None, "coulomb_before_drive"):  # fmt: skip
            continue
        out.append({"packing_fraction": float(a["packing_fraction"]), "seed": int(a["seed"]),
                    "time_cap": float(a["time_cap"]), "outcome": str(a["outcome"]),
                    "first_breakout_time": float(m["first_breakout_time"]),
                    "delta_t": float(m["delta_t"])})  # fmt: skip
    return sorted(out, key=lambda w: (w["packing_fraction"], w["seed"]))


def long_stop_runs_held_text(windows: Sequence[Mapping[str, Any]]) -> str:
    """F4's phrase for the other `stop` windows: the held fraction, and a burst if any; one
    phrase for all when they share their length and held fraction and none broke out."""
    if not windows:
        return ""
    held = {(w["time"], round(100 * w["held_fraction"])) for w in windows}
    if len(held) == 1 and not any(_broke_out(w) for w in windows):
        ((time, pct),) = held
        return (f"{' and '.join(drive_label(w) for w in windows)}, {time:g} s"
                f"{' each' if len(windows) > 1 else ''} from rest: held at {pct}% of steps, "
                "no burst (docs/long_runs.md)")  # fmt: skip
    parts = []
    for w in windows:
        tb = w["first_breakout_time"]
        parts.append(f"{drive_label(w)}, {w['time']:g} s from rest: held at "
                     f"{100 * w['held_fraction']:.0f}% of steps"
                     + (f", first breakout at {tb:.2g} s" if math.isfinite(tb) else ""))
    return "; ".join(parts) + " (docs/long_runs.md)"


def long_stop_runs_creep_text(windows: Sequence[Mapping[str, Any]], F_leave: float) -> str:
    """F5's phrase for the other `stop` windows: each one's creep and whether it was held, and,
    when every one was held at a force below the breakout force from rest, why."""
    parts = []
    for w in windows:
        text = f"{drive_label(w)}: {1e3 * w['delta_x']:.1f} mm in {w['time']:g} s, "
        if _broke_out(w):
            tb = w["first_breakout_time"]
            text += (f"first breakout at {tb:.2g} s" if math.isfinite(tb) else
                     f"held at {100 * w['held_fraction']:.0f}% of steps")
        else:
            text += "held" + (" (by construction)" if w["F0"] < F_leave else "")
        parts.append(text)
    text = "; ".join(parts)
    if windows and all(not _broke_out(w) and w["F0"] < F_leave for w in windows):
        text += f": a breakout from rest needs m v'/dt = {F_leave:.2g} N > F0"
    return text


def _seconds(t: float) -> str:
    """Two significant digits, one decimal from 10 s on (a breakout at 13.0 s, x_f at 13.5 s)."""
    return f"{t:.1f}" if t >= 10 else f"{t:.2g}"


def long_hold_text(windows: Sequence[Mapping[str, Any]]) -> str:
    """One phrase for the long windows: when each broke out and whether it reached x_f."""
    parts = []
    for w in windows:
        tb = w["first_breakout_time"]
        text = (f"{w['packing_fraction']:g} (packing {w['seed']}): "
                + (f"first breakout at {_seconds(tb)} s" if math.isfinite(tb) else "no breakout"))
        if w["outcome"] == "reached_target":
            text += f", x_f at {_seconds(w['delta_t'])} s"
        parts.append(text)
    caps = sorted({w["time_cap"] for w in windows})
    text = (f"{'/'.join(f'{c:g}' for c in caps)} s windows from rest, omega 20 "
            f"(docs/long_runs.md): " + "; ".join(parts))
    late = [w for w in windows if w["first_breakout_time"] > 1.0]  # nan compares False
    if late:
        text += (f" ({len(late)} of {len(windows)} held past 1 s and then broke out: a 1 s "
                 "window's 'held' can be a delay)")  # fmt: skip
    return text


def long_runs_rows(docs: str | Path) -> list[dict[str, Any]]:
    """One row per finished, intact run file of ``docs/long_runs/*/`` in the columns of the basal
    study's per-run tables (``docs/basal_bd_runs.csv``), their meanings too: ``sweep`` is the
    window's folder (``long_runs/<name>``) and ``file`` the run file's name in it; ``dt``, the
    drive's work and the basal share of the dissipation as the study adds them. Other files are
    skipped."""
    from .basal_before_drive import add_energy_shares
    from .basal_study import run_dt
    from .run_file import validate_run_file

    docs = Path(docs)
    rows = []
    for path in sorted(docs.glob(LONG_RUNS)):
        row = validate_run_file(path)
        if row is not None:
            rows.append({**row, "sweep": f"long_runs/{path.parent.name}", "dt": run_dt(path)})
    add_energy_shares(rows, docs)
    return rows


def write_long_runs_table(docs: str | Path, check: bool = False) -> tuple[Path, bool]:
    """Write ``docs/long_runs.csv`` from :func:`long_runs_rows` (atomically; refusing a table of
    fewer rows than the one there, as the study's other tables do); with ``check``, write
    nothing. Returns the path and whether the table on disk was up to date."""
    import csv
    import io

    from ..common.outputs import refuse_fewer_rows
    from .basal_study import PART_RUN_FIELDS
    from .sweep import write_text_atomic

    path = Path(docs) / LONG_RUNS_TABLE
    rows = long_runs_rows(docs)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(PART_RUN_FIELDS), extrasaction="ignore",
                       lineterminator="\n")  # fmt: skip
    w.writeheader()
    w.writerows(rows)
    text = buf.getvalue()
    same = path.is_file() and path.read_text() == text
    if not check and not same:
        refuse_fewer_rows(path, len(rows))
        write_text_atomic(path, text)
    return path, same


#: The figure of the long windows' progress (docs/figures/).
LONG_RUNS_FIGURE = "long_windows.png"


def plot_long_runs(docs: str | Path, path: str | Path | None = None) -> Path:
    """The x-progress of every long window against time (log-log), from the run files: the
    ``coulomb_before_drive`` windows coloured by phi (a dot at each first breakout), and the
    ``stop`` windows (a dashed line where the packing kept its growth's stress). Written to
    ``path`` (default ``docs/figures/long_windows.png``)."""
    from ..common.figures import colormap, subplots
    from .run_file import load_run

    docs = Path(docs)
    path = Path(path) if path is not None else docs / "figures" / LONG_RUNS_FIGURE
    fig, (left, right) = subplots(1, 2, figsize=(10, 4), sharey=True)
    cmap = colormap("viridis")
    for f in sorted(docs.glob(LONG_RUNS)):
        run = load_run(f)
        spec, series = run["spec"], run["intruder"]
        t, dx = series["time"][1:], series["x"][1:] - series["x"][0]
        keep = dx > 0  # log axes: the samples before the first forward step are left out
        phi = float(spec["packing_fraction"])
        if spec.get("basal_rule") == "coulomb_before_drive":
            color = cmap((phi - 0.755) / 0.055)
            left.loglog(t[keep], dx[keep], color=color, lw=1, label=f"phi {phi:g}")
            tb = float(run["metrics"].get("first_breakout_time", float("nan")))
            if math.isfinite(tb) and tb > 0:
                left.loglog([tb], [np.interp(tb, t, np.maximum(dx, 1e-12))], "o", color=color,
                            ms=4)  # fmt: skip
        else:
            stressed = "relax_steps" in (spec.get("packing_protocol") or {})
            label = f"phi {phi:g}, " + (drive_label({"omega": spec["omega"],
                     "policy": spec["policy"]}) if not stressed else "kept stress")  # fmt: skip
            n_relaxed = sum(ln.get_linestyle() == "-" for ln in right.lines)
            color = (cmap((phi - 0.755) / 0.055) if stressed
                     else ("k", "tab:red", "tab:purple", "tab:brown")[n_relaxed % 4])  # fmt: skip
            right.loglog(t[keep], dx[keep], "--" if stressed else "-", lw=1, color=color,
                         label=label)  # fmt: skip
    for ax, title in ((left, "coulomb_before_drive, omega 20 (dots: first breakout)"),
                      (right, "stop (dashed: packing kept its growth's stress)")):  # fmt: skip
        ax.set_xlabel("t (s)")
        ax.set_title(title, fontsize=9)
        if ax.lines:
            handles, labels = ax.get_legend_handles_labels()
            uniq = dict(zip(labels, handles, strict=True))
            ax.legend(uniq.values(), uniq.keys(), fontsize=7)
    left.set_ylabel("x - x0 (m)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    return path


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.sweeps.long_windows",
                                description="the table of the long windows' run files")
    p.add_argument("--docs", default="docs", help="the folder holding long_runs/ (default docs)")
    p.add_argument("--check", action="store_true",
                   help="exit 1 if the table is not up to date; write nothing")  # fmt: skip
    p.add_argument("--figure", action="store_true",
                   help=f"also draw figures/{LONG_RUNS_FIGURE} from the run files")  # fmt: skip
    args = p.parse_args(argv)
    from ..common.outputs import ReplaceError

    try:
        path, same = write_long_runs_table(args.docs, check=args.check)
    except ReplaceError as exc:
        print(f"{p.prog}: {exc}", file=sys.stderr)
        return 2
    if args.check:
        print(f"{path}: {'up to date' if same else 'out of date'}")
        return 0 if same else 1
    print(f"{path}: {'unchanged' if same else 'written'}")
    if args.figure:
        print(f"wrote {plot_long_runs(args.docs)}")
    return 0


__all__ = [
    "LONG_HOLD", "LONG_RUNS", "LONG_RUNS_TABLE", "LONG_STOP", "LONG_STOP_RUNS", "drive_label",
    "long_hold_text", "long_runs_rows", "plot_long_runs", "write_long_runs_table",
    "long_hold_windows", "long_stop_runs", "long_stop_runs_creep_text", "long_stop_runs_held_text",
    "long_stop_window",
]  # fmt: skip


if __name__ == "__main__":
    raise SystemExit(main())
