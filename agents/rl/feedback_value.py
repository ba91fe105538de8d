"""What feedback is worth on GranularIntruder-v1: the oracle and the dither probe of
:mod:`agents.rl.oracle` around the leaderboard's tuned best, on validation packings.

    python -m agents.rl.feedback_value run --out runs/feedback_value [--packings 8 ... 23]
                                           [--policies tuned_best oracle_h8_k5 ...]
    python -m agents.rl.feedback_value collect --out runs/feedback_value
    python -m agents.rl.feedback_value report

``run`` plays every policy of :data:`POLICIES` (or those named) on every packing, packing by
packing, one JSON file per finished episode under ``OUT/<policy>/``, written atomically: a
killed run resumes and plays only the episodes it has no file for. ``collect`` writes
``docs/feedback_value_episodes.csv`` (one row per episode) and
``docs/feedback_value_probes.csv`` (one row per probe of the dither test); ``report`` writes
``docs/feedback_value.md`` from those two files.

Everything runs on the registered task (``gym.make("GranularIntruder-v1")``, keyword defaults,
``n_packings`` widened to reach the packing numbers), in its ``"angle"`` mode, the bar being
the leaderboard's tuned best (``docs/leaderboard_search/best.json``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dem_core.support.files import write_text_atomic

from .oracle import (
    Branch,
    Correction,
    default_corrections,
    dither_episode,
    null_corrections,
    oracle_episode,
)

ENV_ID = "GranularIntruder-v1"
#: Validation packings (the test packings 100-163 are never used here).
VALIDATION = tuple(range(8, 24))
ROOT = Path(__file__).resolve().parents[2]
BEST_JSON = ROOT / "docs" / "leaderboard_search" / "best.json"
EPISODES_CSV = ROOT / "docs" / "feedback_value_episodes.csv"
PROBES_CSV = ROOT / "docs" / "feedback_value_probes.csv"
DECISIONS_CSV = ROOT / "docs" / "feedback_value_decisions.csv"
REPORT_MD = ROOT / "docs" / "feedback_value.md"
BAR = "tuned_best"
#: The dither test: antithetic pairs of these corrections, every 10 intervals, for 10.
DITHERS = {"bias": Correction(bias=math.radians(5.0)), "swing": Correction(swing=0.15)}
PROBE = "dither_probe"
PROBE_EVERY = 10
PROBE_HORIZON = 10


def swing_corrections(swing: float = 0.5) -> tuple[Correction, ...]:
    """The bar, its swing x (1 + ``swing``) (harder) and x (1 - ``swing``) (straighter)."""
    return (Correction(), Correction(swing=swing), Correction(swing=-swing))


def wide_corrections() -> tuple[Correction, ...]:
    """Nine candidates: the bar, bias +-15 and +-30 deg, swing x 0.5, x 1.5, x 2 (clipped to
    90 deg) and the push along the bias (swing x 0)."""
    b15, b30 = math.radians(15.0), math.radians(30.0)
    return (Correction(), Correction(bias=b15), Correction(bias=-b15), Correction(bias=b30),
            Correction(bias=-b30), Correction(swing=0.5), Correction(swing=-0.5),
            Correction(swing=1.0), Correction(swing=-1.0))  # fmt: skip


@dataclass(frozen=True)
class PolicySpec:
    """A policy of this study: candidate corrections, horizon, commit and pick rule
    (:func:`agents.rl.oracle.oracle_episode`; the probe's are the dither test's)."""

    corrections: tuple[Correction, ...]
    horizon: int
    commit: int
    pick: str = "best"
    hold: int | None = None


#: The policies in the order they are run; the bar is the oracle with nothing to choose.
POLICIES: dict[str, PolicySpec] = {
    BAR: PolicySpec((Correction(),), 1, 1),
    "oracle_h8_k5": PolicySpec(default_corrections(), 8, 8),
    "oracle_null_h8_k5": PolicySpec(null_corrections(5), 8, 8),
    PROBE: PolicySpec((), PROBE_HORIZON, PROBE_EVERY),
    "oracle_h25_k5": PolicySpec(default_corrections(), 25, 25),
    "oracle_h8_k9": PolicySpec(wide_corrections(), 8, 8),
    "random_h8_k5": PolicySpec(default_corrections(), 8, 8, pick="random"),
    # open-loop controls: the bar with one correction for the whole episode
    "fixed_swing_x0.5": PolicySpec((Correction(swing=-0.5),), 1, 1),
    "fixed_swing_x1.5": PolicySpec((Correction(swing=0.5),), 1, 1),
    # rollouts of the bar to the time cap (250 intervals): a decision every 50, on the swing
    "oracle_r50_k3": PolicySpec(swing_corrections(), 250, 50, hold=50),
    "oracle_null_r50_k3": PolicySpec(null_corrections(3), 250, 50, hold=50),
}


#: Policies run together, packing by packing (the paired comparisons come in whole packings).
GROUPS = ((BAR, "oracle_h8_k5", "oracle_null_h8_k5", "fixed_swing_x0.5"),
          ("oracle_r50_k3", "oracle_null_r50_k3"))


#: The tasks of this study: the env id and the bar's ``best.json`` (a search's best trial).
#: On the unknown-medium task the bar is the schedule tuned on the mixture of media, and the
#: medium of packing k is the one ``reset(seed=k)`` draws; on the unknown-force task the bar is
#: the schedule tuned on the mixture of drive forces, and the force is the one that reset draws.
TASKS = {
    "v1": (ENV_ID, BEST_JSON),
    "unknown_medium": ("GranularIntruderUnknownMedium-v0",
                       ROOT / "docs" / "unknown_medium_search" / "mixture" / "best.json"),
    "unknown_force": ("GranularIntruderUnknownForce-v0",
                      ROOT / "docs" / "force_search" / "mixture" / "best.json"),
}  # fmt: skip


def bar_schedule(path: str | os.PathLike[str] = BEST_JSON):
    """The bar: a search's best schedule (``schedule`` in its ``best.json``; the search's
    ``params`` if that file holds no schedule)."""
    from undulate_env import Schedule

    from .leaderboard import trial_schedule

    best = json.loads(Path(path).read_text())
    if "schedule" in best:
        return Schedule.from_dict(best["schedule"])
    return trial_schedule(best["params"])


def make_start(packing: int, env_id: str = ENV_ID) -> tuple[Branch, Any]:
    """A branch at the start of the episode ``reset(seed=packing)`` of ``env_id``, and the env's
    task."""
    import gymnasium as gym

    import undulate_env  # noqa: F401  (registers the ids)

    env = gym.make(env_id, n_packings=max(8, int(packing) + 1))
    try:
        obs, _ = env.reset(seed=int(packing))
        max_steps = int(env.spec.max_episode_steps)
        return Branch.from_env(env, obs), (env.unwrapped.task, max_steps)
    finally:
        env.close()


def play(policy: str, packing: int, task_name: str = "v1") -> dict[str, Any]:
    """One episode of ``policy`` (a name of :data:`POLICIES`) on ``packing`` of the task
    ``task_name`` (a key of :data:`TASKS`): its record."""
    spec = POLICIES[policy]
    corrections, horizon, commit = spec.corrections, spec.horizon, spec.commit
    env_id, best = TASKS[task_name]
    base = bar_schedule(best)
    start, (task, max_steps) = make_start(packing, env_id)
    if policy == PROBE:
        rec = dither_episode(start, base, list(DITHERS.values()), every=commit, horizon=horizon,
                             max_steps=max_steps)  # fmt: skip
    else:
        rec = oracle_episode(start, base, corrections, horizon=horizon, commit=commit,
                             max_steps=max_steps, pick=spec.pick, seed=int(packing),
                             hold=spec.hold)  # fmt: skip
    rec.update(policy=policy, packing=int(packing), env_id=env_id, horizon=horizon,
               packing_fraction=task.packing_fraction,
               commit=commit, n_candidates=len(corrections), pick=spec.pick, hold=spec.hold,
               corrections=[c.label() for c in corrections], F0=task.F0,
               intruder_diameter=task.intruder_diameter, omega=base.omega,
               dt=task.control_interval, dithers=list(DITHERS))  # fmt: skip
    return rec


def episode_path(out: str | os.PathLike[str], policy: str, packing: int) -> Path:
    return Path(out) / policy / f"packing_{int(packing)}.json"


def run(out: str | os.PathLike[str], packings: Sequence[int] = VALIDATION,
        policies: Sequence[str] | None = None, verbose: bool = True,
        task_name: str = "v1") -> int:  # fmt: skip
    """Every (policy, packing) without a file, packing by packing within each phase (a phase is
    a policy, or a group of :data:`GROUPS`, in the order of ``policies``); returns the number of
    episodes played. One ``out`` folder holds one task's episodes."""
    if task_name not in TASKS:
        raise ValueError(f"task: got {task_name!r}; must be one of {list(TASKS)}")
    names = list(POLICIES) if policies is None else list(policies)
    unknown = [n for n in names if n not in POLICIES]
    if unknown:
        raise ValueError(f"policies: unknown {unknown}; known {list(POLICIES)}")
    bad = [p for p in packings if 100 <= int(p) <= 163]
    if bad:
        raise ValueError(f"packings {bad}: 100-163 are the held-out test set")
    phases: list[list[str]] = []
    for n in names:  # a group's policies run packing by packing together
        group = next((g for g in GROUPS if n in g), (n,))
        if not any(n in ph for ph in phases):
            phases.append([m for m in names if m in group])
    played = 0
    for phase in phases:
        for p in packings:
            for name in phase:
                path = episode_path(out, name, p)
                if path.exists():
                    continue
                t0 = time.perf_counter()
                rec = play(name, int(p), task_name)
                path.parent.mkdir(parents=True, exist_ok=True)
                write_text_atomic(path, json.dumps(rec) + "\n")
                played += 1
                if verbose:
                    print(f"{name} packing {p}: return {rec['return']:.4f}, "
                          f"{rec['sim_steps']} env steps, {time.perf_counter() - t0:.0f} s",
                          flush=True)  # fmt: skip
    return played


# ------------------------------------------------------------------------------ collect
EPISODE_FIELDS = (
    "env_id", "policy", "packing", "packing_fraction", "F0", "return", "mean_velocity",
    "progress_per_energy", "net_progress", "total_positive_work", "total_charged_energy",
    "episode_time", "elapsed_steps", "outcome", "basal_rule", "horizon", "commit",
    "n_candidates", "corrections", "chosen_counts", "sim_steps", "sim_steps_per_step", "wall_s",
)  # fmt: skip
PROBE_HORIZONS = (5, 10)


def read_records(out: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Every episode record under ``out``, in (policy order, packing) order."""
    recs = []
    for name in POLICIES:
        d = Path(out) / name
        if d.is_dir():
            recs += [json.loads(f.read_text()) for f in d.glob("packing_*.json")]
    order = {n: i for i, n in enumerate(POLICIES)}
    return sorted(recs, key=lambda r: (order[r["policy"]], int(r["packing"])))


def episode_rows(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One CSV row per episode (the dither probe's is the bar's episode, probed on branches)."""
    rows = []
    for r in records:
        counts = np.bincount([d["chosen"] for d in r.get("decisions", [])],
                             minlength=r["n_candidates"]).astype(int)  # fmt: skip
        rows.append({
            **{k: r.get(k, "") for k in EPISODE_FIELDS},
            "corrections": " ".join(r["corrections"]),
            "chosen_counts": " ".join(str(int(c)) for c in counts),
            "sim_steps_per_step": r["sim_steps"] / max(int(r["elapsed_steps"]), 1),
        })  # fmt: skip
    return rows


def probe_rows(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One CSV row per probe: the observation at the branch point, the waveform's argument
    there, and the running ratios after 5 and 10 intervals of the base and of every dither."""
    rows = []
    for r in records:
        if r["policy"] != PROBE:
            continue
        for pr in r["probes"]:
            k = int(pr["step"])
            row: dict[str, Any] = {
                "env_id": r["env_id"], "packing": r["packing"], "step": k,
                "phase": (r["omega"] * k * r["dt"]) % (2.0 * math.pi),
                "ratio_before": pr["ratio_before"], "energy_before": pr["energy_before"],
                "energy_after": pr["energy_after"], "F0": r["F0"],
                "intruder_diameter": r["intruder_diameter"],
            }  # fmt: skip
            row.update({f"obs_{i}": v for i, v in enumerate(pr["obs"])})
            for h in PROBE_HORIZONS:
                base = pr["base"]
                row[f"base_h{h}"] = base[h - 1] if len(base) >= h else ""
                for j, name in enumerate(r["dithers"]):
                    for key in ("plus", "minus"):
                        seq = pr[key][j]
                        row[f"{name}_{key}_h{h}"] = seq[h - 1] if len(seq) >= h else ""
            rows.append(row)
    return rows


def decision_rows(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One CSV row per decision of an oracle (``pick="best"``): the observation, the
    schedule's phase, the running ratio before and every candidate's after the horizon, the
    candidate kept, and the episode's mean charged power (to scale a ratio to an energy)."""
    rows = []
    for r in records:
        if r["policy"] == PROBE or r.get("pick", "best") != "best" or r["n_candidates"] < 2:
            continue
        power = float(r["total_charged_energy"]) / float(r["episode_time"])
        for d in r["decisions"]:
            k = int(d["step"])
            row: dict[str, Any] = {
                "env_id": r["env_id"], "policy": r["policy"], "packing": r["packing"],
                "step": k, "horizon_steps": min(int(r["horizon"]), int(r["max_steps"]) - k),
                "phase": (r["omega"] * k * r["dt"]) % (2.0 * math.pi), "dt": r["dt"],
                "ratio_before": d["ratio_before"], "chosen": d["chosen"],
                "mean_charged_power": power, "F0": r["F0"],
                "intruder_diameter": r["intruder_diameter"],
            }  # fmt: skip
            row.update({f"obs_{i}": v for i, v in enumerate(d["obs"])})
            row.update({f"ratio_{j}": v for j, v in enumerate(d["ratios"])})
            rows.append(row)
    return rows


def write_csv(path: str | os.PathLike[str], rows: Sequence[Mapping[str, Any]]) -> None:
    import csv
    import io

    if not rows:
        raise ValueError(f"{path}: no rows")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    write_text_atomic(path, buf.getvalue())


def collect(out: str | os.PathLike[str], episodes_csv: str | os.PathLike[str] = EPISODES_CSV,
            probes_csv: str | os.PathLike[str] = PROBES_CSV,
            decisions_csv: str | os.PathLike[str] = DECISIONS_CSV) -> None:  # fmt: skip
    """The CSVs from the episode files under ``out``."""
    recs = read_records(out)
    write_csv(episodes_csv, episode_rows(recs))
    for path, rows in ((probes_csv, probe_rows(recs)), (decisions_csv, decision_rows(recs))):
        if rows:
            write_csv(path, _uniform(rows))


def _uniform(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows with the union of their keys (blank where a row has none), in first-seen order."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    return [{k: r.get(k, "") for k in keys} for r in rows]


# ------------------------------------------------------------------------------ CLI
def build_parser() -> argparse.ArgumentParser:
    from ..common.cli_args import OneLineParser, integer

    p = OneLineParser(prog="python -m agents.rl.feedback_value",
                      description=__doc__.splitlines()[0])  # fmt: skip
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="play the oracle, its controls and the probe")
    r.add_argument("--out", required=True, help="folder of the episode files (resumed)")
    r.add_argument("--packings", type=integer(0), nargs="+", default=list(VALIDATION),
                   help="packing numbers (default: the validation packings 8-23)")
    r.add_argument("--policies", nargs="+", default=None, choices=list(POLICIES),
                   help="policies to play, in this order (default: all)")
    r.add_argument("--task", default="v1", choices=list(TASKS),
                   help="v1 (bar: the leaderboard's tuned best), unknown_medium or "
                        "unknown_force (bar: the schedule tuned on the mixture of media or of "
                        "drive forces)")  # fmt: skip
    c = sub.add_parser("collect", help="the episode and probe CSVs from a run directory")
    c.add_argument("--out", required=True, help="the run's folder of episode files")
    c.add_argument("--episodes-csv", default=str(EPISODES_CSV), help="one row per episode")
    c.add_argument("--probes-csv", default=str(PROBES_CSV), help="one row per dither probe")
    c.add_argument("--decisions-csv", default=str(DECISIONS_CSV),
                   help="one row per oracle decision")
    m = sub.add_parser("report", help="docs/feedback_value.md from the CSVs")
    m.add_argument("--episodes-csv", default=str(EPISODES_CSV), help="one row per episode")
    m.add_argument("--probes-csv", default=str(PROBES_CSV), help="one row per dither probe")
    m.add_argument("--decisions-csv", default=str(DECISIONS_CSV),
                   help="one row per oracle decision")
    m.add_argument("--md", default=str(REPORT_MD), help="the report to write")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    if args.command == "run":
        n = run(args.out, args.packings, args.policies, task_name=args.task)
        print(f"{n} episodes played")
    elif args.command == "collect":
        collect(args.out, args.episodes_csv, args.probes_csv, args.decisions_csv)
    else:
        from ..common.cli_args import run_with_one_line_errors
        from ..common.outputs import refuse_a_partial_report
        from .feedback_report import write_report

        def write() -> int:
            refuse_a_partial_report(args.md, REPORT_MD, [
                (args.episodes_csv, EPISODES_CSV), (args.probes_csv, PROBES_CSV),
                (args.decisions_csv, DECISIONS_CSV)])  # fmt: skip
            write_report(args.episodes_csv, args.probes_csv, args.md, args.decisions_csv)
            return 0

        return run_with_one_line_errors("python -m agents.rl.feedback_value report", write)
    return 0


if __name__ == "__main__":
    sys.exit(main())
