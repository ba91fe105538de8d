"""Is a larger DEM time step safe for training on GranularIntruder-v1? A paired check.

    python benchmarks/time_step_check.py [--time-step 6.25e-6] [--out docs/benchmarks/time_step]

Plays the leaderboard's tuned best schedule, the omega = 500 rad/s sinusoid and the constant push
on the leaderboard's 16 held-out packings (8-23) at the preset's time step (3.2 us, 625 DEM steps
per 2 ms env step) and at ``--time-step`` (the same packings, the same 2 ms control interval),
and compares each policy's return, mean velocity and progress per energy paired by packing: mean
difference (larger - preset dt) with its 95% Student t interval. The acceptance rule is that of
the issue it answers: every paired mean return difference within +-0.01. Writes
``OUT/episodes.csv`` (one row per episode) and ``OUT/summary.json``, and prints the summary.
The restitution and energy-balance checks at the same time step are tests
(``tests/test_time_step.py``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from agents.common.stats import mean_ci  # noqa: E402
from agents.rl.leaderboard import HELD_OUT, run_schedules, tuned_entries  # noqa: E402
from undulate_env.schedules import Schedule  # noqa: E402

METRICS = ("return", "mean_velocity", "progress_per_energy")
TOLERANCE = 0.01


def policies(tune_dir: Path) -> list[tuple[str, Schedule]]:
    best = dict(tuned_entries(tune_dir))["tuned_best"]
    return [
        ("tuned_best", best),
        ("sinusoid_w500", Schedule.paper_sinusoid(500.0)),
        ("constant_push", Schedule.constant_push()),
    ]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--time-step", type=float, default=6.25e-6)
    p.add_argument("--packings", type=int, nargs="+", default=list(HELD_OUT))
    p.add_argument("--tune", default=str(ROOT / "docs" / "leaderboard_search"))
    p.add_argument("--out", default=str(ROOT / "docs" / "benchmarks" / "time_step"))
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    entries = policies(Path(args.tune))
    packings = [int(k) for k in args.packings]
    schedules = [s for _, s in entries for _ in packings]
    episode_packings = packings * len(entries)
    rows = []
    wall = {}
    for label, kwargs in (("preset", {}), ("larger", {"time_step": args.time_step})):
        t0 = time.perf_counter()
        summaries = run_schedules(schedules, episode_packings, kwargs)
        wall[label] = time.perf_counter() - t0
        for k, summ in enumerate(summaries):
            rows.append({
                "time_step": args.time_step if label == "larger" else 3.2e-6,
                "dt_label": label, "policy": entries[k // len(packings)][0],
                **{m: float(summ[m]) for m in ("packing", *METRICS)},
            })  # fmt: skip

    import csv

    tmp = out / "episodes.csv.tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    tmp.replace(out / "episodes.csv")

    summary: dict = {"time_step": args.time_step, "packings": packings, "wall_s": wall,
                     "tolerance_return": TOLERANCE, "policies": {}}  # fmt: skip
    accepted = True
    for name, _ in entries:
        by = {lab: {int(r["packing"]): r for r in rows if r["policy"] == name
                    and r["dt_label"] == lab} for lab in ("preset", "larger")}  # fmt: skip
        res = {}
        for m in METRICS:
            a = np.array([by["preset"][k][m] for k in packings])
            b = np.array([by["larger"][k][m] for k in packings])
            mean, half, _ = mean_ci(b - a)
            res[m] = {"preset_mean": float(a.mean()), "larger_mean": float(b.mean()),
                      "paired_diff": float(mean), "ci95_half": float(half),
                      "paired_sd": float(np.std(b - a, ddof=1))}  # fmt: skip
        res["accepted"] = abs(res["return"]["paired_diff"]) <= TOLERANCE
        accepted &= res["accepted"]
        summary["policies"][name] = res
    summary["accepted"] = bool(accepted)
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
