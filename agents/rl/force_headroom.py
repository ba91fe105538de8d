"""The headroom of an unknown drive force: what knowing F0 is worth to an open loop.

    python -m agents.rl.force_headroom search [--trials 24]
    python -m agents.rl.force_headroom evaluate
    python -m agents.rl.force_headroom report

The unknown-medium task draws the packing fraction per episode, and there the robust open loop
is within a few hundredths of the schedule tuned for each medium
(``docs/unknown_medium_headroom.md``).
This study asks the same question of the drive force: `GranularIntruder-v1` at phi = 0.80 with
F0 drawn from :data:`FORCES`, as a robot whose actuator strength varies from run to run (RMA's
motor-strength randomisation). ``search`` runs the leaderboard's CMA-ES search of the schedule
family once per force (``OUT/F0_<F0>/``) and once on the mixture of forces (``OUT/mixture/``:
every trial plays each training packing under each force and scores the mean), with the budget
of the unknown-medium searches (24 trials on training packings 0-3). The search at the
preset's own F0 (0.8 N) at phi = 0.80 is the unknown-medium study's ``phi_0.8`` search, the same
search on the same packings with the same seed and budget, so it is read from there.
``evaluate`` replays every tuned schedule, and the unknown-medium study's robust schedule, under
each force on the validation packings (the test packings 100-163 are refused). ``report``
writes the paired gain of the schedule tuned for each force over the force mixture's, and that
of each bar of :mod:`agents.rl.medium_bars` played on this task (``--task unknown_force``: its
search in ``OUT/<bar>/``, its rows in the episodes CSV).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from dem_core.support.files import write_text_atomic
from undulate_env import UNKNOWN_FORCE_DRIVE_FORCES, UNKNOWN_FORCE_PACKING_FRACTIONS

from ..common.outputs import read_rows
from .leaderboard import play_schedule, tune
from .medium_headroom import (
    FORCE_PROBE_CSV,
    ROOT,
    SEARCH_DIR,
    TASK_F0,
    TRAIN_PACKINGS,
    VALIDATION,
    bars_section,
    best_schedule,
    gain_over_robust,
    gains_table,
    pm,
    replay,
    returns_table,
    row_force,
)

#: The drive forces (N) of the study, at the packing fraction :data:`PHI` of the small preset:
#: those of the registered task.
FORCES = tuple(float(f) for f in UNKNOWN_FORCE_DRIVE_FORCES)
(PHI,) = (float(p) for p in UNKNOWN_FORCE_PACKING_FRACTIONS)
OUT = ROOT / "docs" / "force_search"
EPISODES_CSV = ROOT / "docs" / "unknown_force_headroom_episodes.csv"
REPORT_MD = ROOT / "docs" / "unknown_force_headroom.md"
ROBUST = "tuned_force_mixture"  # the robust open loop of this study
MEDIUM_ROBUST = "tuned_mixture"  # the unknown-medium study's robust schedule


def search_dir(out: Path, force: float | None) -> Path:
    """Where the search for ``force`` (None: the mixture) lives."""
    if force is not None and math.isclose(force, TASK_F0):  # the preset's own F0
        return SEARCH_DIR / f"phi_{PHI:g}"
    return out / ("mixture" if force is None else f"F0_{force:g}")


def search(out: str | Path = OUT, *, trials: int = 24, packings: Sequence[int] = TRAIN_PACKINGS,
           seed: int = 0, verbose: bool = True) -> dict[str, dict[str, Any]]:  # fmt: skip
    """Every search (per force, then the mixture), each resumable; the best trials."""
    out = Path(out)
    best = {}
    for force in (*FORCES, None):
        where = search_dir(out, force)
        if verbose:
            print(f"search {where}: {trials} trials on packings {list(packings)}", flush=True)
        if force is None:
            conds = [{"packing_fraction": PHI, "F0": f} for f in FORCES]
            res = tune(where, trials=trials, packings=packings, workers=0, seed=seed,
                       verbose=verbose, conditions=conds)  # fmt: skip
        else:
            res = tune(where, trials=trials, packings=packings, workers=0, seed=seed,
                       verbose=verbose, env_kwargs={"packing_fraction": PHI, "F0": force})
        best[str(where.relative_to(ROOT) if where.is_relative_to(ROOT) else where)] = res
    return best


def schedules(out: str | Path = OUT) -> list[tuple[str, Any]]:
    """``(policy, schedule)`` of every finished search (``tuned_F0_<F0>``, the mixture's
    :data:`ROBUST`) and the unknown-medium study's robust schedule."""
    out = Path(out)
    found = [(f"tuned_F0_{f:g}", best_schedule(search_dir(out, f))) for f in FORCES]
    found += [(ROBUST, best_schedule(search_dir(out, None))),
              (MEDIUM_ROBUST, best_schedule(SEARCH_DIR / "mixture"))]  # fmt: skip
    return [(p, s) for p, s in found if s is not None]


def evaluate(out: str | Path = OUT, *, packings: Sequence[int] = VALIDATION,
             csv: str | Path = EPISODES_CSV, verbose: bool = True) -> int:
    """Replay the schedules under each force on ``packings`` (resumed by key); new rows."""
    entries = [(p, "schedule", s, play_schedule) for p, s in schedules(out)]
    media = [{"packing_fraction": PHI, "F0": f} for f in FORCES]
    return replay(entries, media, packings=packings, csv=csv, verbose=verbose)


def report(csv: str | Path = EPISODES_CSV, out_md: str | Path = REPORT_MD,
           out: str | Path = OUT, probe_csv: str | Path = FORCE_PROBE_CSV) -> str:  # fmt: skip
    """Write the force study (Markdown) from the probe's and the study's episodes CSVs; return
    it."""
    rows, probe = read_rows(csv), read_rows(probe_csv)
    if not rows and not probe:
        raise ValueError(f"{csv}, {probe_csv}: no episodes; run `python -m "
                         "agents.rl.force_headroom evaluate`")  # fmt: skip
    lines = [
        "# An unknown drive force: what knowing F0 is worth to an open loop", "",
        f"`GranularIntruder-v1` at φ = {PHI:g} (small preset, a reduced domain) with the drive "
        f"force F0 drawn from {', '.join(f'{f:g}' for f in FORCES)} N, as a robot whose "
        "actuator strength varies between runs: the registered task "
        "`GranularIntruderUnknownForce-v0`, whose observation does not state F0. Returns are "
        "the episode's progress per energy "
        "on validation packings 8-23 (never the test packings 100-163); intervals are 95% "
        "Student t over packings, paired per packing.",
    ]  # fmt: skip
    if probe:
        lines += _probe_section(probe)
    if rows:
        lines += _headroom_section(rows)
        lines += bars_section(rows, Path(out), "unknown_force")  # those with rows
    lines += _searches_section(Path(out))
    text = "\n".join(lines) + "\n"
    write_text_atomic(Path(out_md), text)
    return text


def _probe_section(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The unknown-medium study's schedules (tuned at 0.8 N) replayed under other forces."""
    forces = sorted({row_force(r) for r in rows})
    lines = ["", "## First look: the unknown-medium schedules under other forces", "",
             "The schedules of the unknown-medium study (each tuned at F0 = 0.8 N, for one "
             f"packing fraction or for their mixture) replayed at φ = {PHI:g} under "
             f"{', '.join(f'{f:g}' for f in forces)} N (`python -m agents.rl.medium_headroom "
             "evaluate --phis 0.80 --F0 ...`, rows in "
             f"`docs/{FORCE_PROBE_CSV.name}`), paired with `{MEDIUM_ROBUST}`. None was tuned "
             "at these forces, and the best of them is picked on these same packings, so the "
             "best gain is a first look, not a measured headroom.", "",
             "| policy | " + " | ".join(f"F0 = {f:g} N: return | gain" for f in forces) + " |",
             "|---|" + "---|---|" * len(forces)]  # fmt: skip
    return lines + gains_table(rows, forces, key="F0", robust=MEDIUM_ROBUST)


def _headroom_section(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    gains = gain_over_robust(rows, lambda f: f"tuned_F0_{f:g}", FORCES, key="F0", robust=ROBUST)
    medium = gain_over_robust(rows, MEDIUM_ROBUST, FORCES, key="F0", robust=ROBUST)
    lines = [
        "", "## Headroom of a force-aware open loop", "",
        "Each schedule was found by the same CMA-ES search of the open-loop family (waveform, "
        "ω, swing, bias), 24 trials on training packings 0-3 (`python -m "
        "agents.rl.force_headroom search`): `tuned_F0_<F0>` for one force, as if it were "
        f"known, and `{ROBUST}` on all three (each trial plays every training packing under "
        "every force and scores the mean). The search at 0.8 N is the unknown-medium study's "
        "search at φ = 0.80.", "",
        f"| F0 (N) | gain of the force's own schedule over `{ROBUST}` | gain of the "
        f"unknown-medium study's `{MEDIUM_ROBUST}` | pairs |",
        "|---|---|---|---|",
    ]  # fmt: skip
    for key in [f"{f:g}" for f in FORCES] + ["pooled"]:
        m, h, n = gains[key]
        mm, mh_, _ = medium[key]
        lines.append(f"| {key} | {pm(m, h)} | {pm(mm, mh_)} | {n} |")
    lines += ["", "## Every schedule under every force", "",
              "Mean validation return ± 95% CI (mean velocity, mm/s).", "",
              "| policy | schedule | " + " | ".join(f"F0 = {f:g} N" for f in FORCES) + " |",
              "|---|---|" + "---|" * len(FORCES)]  # fmt: skip
    return lines + returns_table(rows, FORCES, key="F0")


def _searches_section(out: Path) -> list[str]:
    found = []
    for force in (*FORCES, None):
        where = search_dir(out, force)
        trials = read_rows(where / "trials.csv")
        if not trials:
            continue
        n = len({r["trial"] for r in trials})
        name = "mixture" if force is None else f"F0 = {force:g} N"
        f = where / "best.json"
        best = json.loads(f.read_text()) if f.is_file() else None
        found.append(f"| {name} | {n} | {best['number'] if best else '-'} | "
                     f"{best['value']:.4f} |" if best else f"| {name} | {n} | - | - |")
    if not found:
        return []
    return ["", "## The searches", "",
            "Each search is resumable: `python -m agents.rl.force_headroom search` continues "
            "it. Its best trial is picked on the training packings, so its training return is "
            "biased upward.", "",
            "| search | trials | best trial | training return |", "|---|---|---|---|", *found]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m agents.rl.force_headroom",
                                description=__doc__.split("\n\n")[0])  # fmt: skip
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("search", help="the CMA-ES searches (per force, mixture)")
    s.add_argument("--out", type=Path, default=OUT)
    s.add_argument("--trials", type=int, default=24)
    s.add_argument("--seed", type=int, default=0)
    e = sub.add_parser("evaluate", help="replay the schedules on validation packings")
    e.add_argument("--out", type=Path, default=OUT)
    e.add_argument("--packings", type=int, nargs="+", default=list(VALIDATION))
    e.add_argument("--csv", type=Path, default=EPISODES_CSV)
    r = sub.add_parser("report", help="write the report from the episodes CSV")
    r.add_argument("--csv", type=Path, default=EPISODES_CSV)
    r.add_argument("--md", type=Path, default=REPORT_MD)
    r.add_argument("--out", type=Path, default=OUT)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "search":
        for name, res in search(args.out, trials=args.trials, seed=args.seed).items():
            print(f"{name}: trial {res['number']} mean training return {res['value']:.4f}")
        return 0
    if args.command == "evaluate":
        from ..common.cli_args import run_with_one_line_errors

        return run_with_one_line_errors(
            "python -m agents.rl.force_headroom evaluate",
            lambda: evaluate(args.out, packings=args.packings, csv=args.csv) and 0,
        )
    from ..common.cli_args import run_report

    return run_report("python -m agents.rl.force_headroom report", args.md, REPORT_MD,
                      [(args.csv, EPISODES_CSV)], lambda: report(args.csv, args.md, args.out))


if __name__ == "__main__":
    sys.exit(main())
