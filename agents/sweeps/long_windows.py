"""The long windows of docs/long_runs.md as the verdict reads them: the newest kept checkpoint of
the 40 s ``stop`` window and the run files of the 10 s ``coulomb_before_drive`` windows."""

from __future__ import annotations

import glob
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: The 40 s `stop` window at phi = 0.807: its kept checkpoints.
LONG_STOP = Path("long_runs") / "stop_0807"
#: The long `coulomb_before_drive` windows: one run file per folder.
LONG_HOLD = "long_runs/cbd_*/run.h5"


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
    last = t > reached - 1.0
    return {
        "time": reached, "held_fraction": float(log[1] / log[0]), "first_above": float(log[2]),
        "max_speed": float(log[3]), "delta_x": float(x[-1] - x[0]),
        "load_x_last_second": float(np.mean(fcx[last])),
    }  # fmt: skip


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


def long_hold_text(windows: Sequence[Mapping[str, Any]]) -> str:
    """One phrase for the long windows: when each broke out and whether it reached x_f."""
    parts = []
    for w in windows:
        tb = w["first_breakout_time"]
        text = (f"{w['packing_fraction']:g} (packing {w['seed']}): "
                + (f"first breakout at {tb:.2g} s" if math.isfinite(tb) else "no breakout"))
        if w["outcome"] == "reached_target":
            text += f", x_f at {w['delta_t']:.2g} s"
        parts.append(text)
    caps = sorted({w["time_cap"] for w in windows})
    text = (f"{'/'.join(f'{c:g}' for c in caps)} s windows from rest, omega 20 "
            f"(docs/long_runs.md): " + "; ".join(parts))
    late = [w for w in windows if w["first_breakout_time"] > 1.0]  # nan compares False
    if late:
        text += (f" ({len(late)} of {len(windows)} held past 1 s and then broke out: a 1 s "
                 "window's 'held' can be a delay)")  # fmt: skip
    return text


__all__ = ["LONG_HOLD", "LONG_STOP", "long_hold_text", "long_hold_windows", "long_stop_window"]
