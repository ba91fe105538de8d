"""The evaluation of learned controllers on GranularIntruderUnknownForce-v0 (docs/leaderboard.md,
"GranularIntruderUnknownForce-v0: the evaluation plan").

    python -m agents.rl.force_leaderboard curve --run RUN [--every 50000] [--workers N]
    python -m agents.rl.force_leaderboard distill --run RUN [--checkpoint N|final]
    python -m agents.rl.force_leaderboard evaluate --entry NAME=KIND:SOURCE ... \\
        [--packings 8 ... 23] [--test] [--csv docs/leaderboard_unknown_force_episodes.csv]
    python -m agents.rl.force_leaderboard report --csv ... --out docs/leaderboard_unknown_force.md

Every episode is the task's ``reset(seed=k, options={"F0": f})`` (v1's packing k at phi = 0.80
under the drive force f) for each f of 0.5, 0.8, 1.5 N, played with the task's reward: its
return is the episode's progress per energy. Training packings 0-7 are refused everywhere;
``curve`` and ``distill`` play the validation packings 8-23 only; ``evaluate`` plays the test
packings 100-163 only with ``--test``.

``curve`` replays every checkpoint of a training run (``undulate train``'s folder) whose env
steps are a multiple of ``--every``, and the last one, deterministically on the validation
packings under the three forces: one row per (checkpoint, packing, F0) in
``RUN/validation_curve.csv`` (rewritten atomically after each episode; rows there are not played
again), with the checkpoint's training wall time (:func:`wall_times`: from ``tb/progress.csv``'s
``time/time_elapsed``, else from the checkpoint files' mtimes; the ``wall_time_source`` column
says which). The checkpoint of best validation mean (each packing's mean over the forces,
averaged over the packings; complete checkpoints only, the earliest of equals) is named in
``RUN/validation_best.json``, with the final checkpoint's mean beside it.

``distill`` plays the model (``validation_best.json``'s checkpoint, or ``--checkpoint``)
deterministically on the validation packings under the three forces and writes
``RUN/distillation.json``: its mean action as a function of the base schedule's phase, in 16
bins. The phase of control interval k is psi_k = omega_base ((k + 1/2) dt) mod 2 pi, the
residual's base schedule at the interval's midpoint (where ``"schedule_residual"`` mode samples
the schedule: the angle held during interval k is the corrected schedule's at t = (k + 1/2) dt);
its bin is floor(16 psi_k / 2 pi). Each bin's action is the mean of the actions played (clipped
to [-1, 1], as the env applies them) over every step of every episode whose psi_k falls in it.
The base phase is the clock of the open loop: a model that changes omega moves its own
schedule's phase away from it, and the distillation is then what an open loop on the base's
clock can copy. The entry kind ``distilled`` plays it open loop.

``evaluate`` plays entries (:mod:`agents.rl.force_entries`: ``schedule``, ``clairvoyant``,
``learned``, ``stochastic``, ``zero_action``, ``distilled``) on packings x forces, one row per
(entry, train_seed, packing, F0) in the CSV, resumed by that key (a row of the key played by
another policy is refused, not replaced). ``report`` is :mod:`agents.rl.force_leaderboard_report`.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dem_core.support.files import write_text_atomic

from ..common.outputs import read_rows, replace_rows
from ..common.stats import mean_ci
from .force_entries import (
    ENV_ID,
    FORCES,
    N_BINS,
    ROW_FIELDS,
    VALIDATION,
    EntrySpec,
    check_packings,
    parse_entry,
    phase_bin,
    play_job,
    players,
    residual_base,
    row_key,
)

ROOT = Path(__file__).resolve().parents[2]
EPISODES_CSV = ROOT / "docs" / "leaderboard_unknown_force_episodes.csv"
REPORT_MD = ROOT / "docs" / "leaderboard_unknown_force.md"
CURVE_FILE = "validation_curve.csv"
BEST_FILE = "validation_best.json"
DISTILLATION_FILE = "distillation.json"
CURVE_FIELDS = ("steps", "wall_time_s", "wall_time_source", "packing", "F0", "return",
                "mean_velocity", "progress_per_energy", "outcome", "net_progress",
                "total_charged_energy", "elapsed_steps", "train_seed", "checkpoint_file",
                "env_id")  # fmt: skip


# ------------------------------------------------------------------------------ jobs
def run_jobs(jobs: Iterable[tuple], on_result: Callable[[dict[str, Any]], None],
             workers: int = 0) -> int:  # fmt: skip
    """``play_job(*job)`` for every job, ``on_result`` called in this process as each finishes
    (``workers`` spawned processes, 0: inline, one at a time); the number of jobs run."""
    from ..sweeps.sweep import make_executor

    n = 0
    with make_executor(int(workers)) as ex:
        pending: set[cf.Future] = set()
        window = max(1, 2 * int(workers))

        def drain(until: int) -> None:
            nonlocal pending
            while len(pending) > until:
                done, pending = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    on_result(fut.result())

        for job in jobs:
            pending.add(ex.submit(play_job, *job))
            n += 1
            drain(window - 1)
        drain(0)
    return n


class RowFile:
    """A CSV of rows keyed by ``key``, rewritten atomically (sorted by key) at every ``add``."""

    def __init__(self, path: str | Path, fields: Sequence[str],
                 key: Callable[[Mapping[str, Any]], tuple]) -> None:  # fmt: skip
        self.path, self.fields, self.key = Path(path), tuple(fields), key
        self.rows = {key(r): dict(r) for r in read_rows(self.path)}

    def add(self, row: Mapping[str, Any]) -> None:
        self.rows[self.key(row)] = dict(row)
        ordered = [self.rows[k] for k in sorted(self.rows, key=_sortable)]
        replace_rows(self.path, [], ordered, self.fields, self.key)


def _sortable(key: tuple) -> tuple:
    def one(v: str) -> tuple:
        try:
            return (0, float(v), "")
        except ValueError:
            return (1, 0.0, v)

    return tuple(one(str(v)) for v in key)


# ------------------------------------------------------------------------------ evaluate
def evaluate(entries: Sequence[EntrySpec], packings: Sequence[int] = VALIDATION, *,
             csv: str | Path = EPISODES_CSV, test: bool = False, workers: int = 0,
             overrides: Mapping[str, Any] | None = None, verbose: bool = True) -> int:  # fmt: skip
    """Every entry on ``packings`` x the task's forces, the episodes the CSV lacks; returns the
    number played. ``overrides`` (tests only) replace task keywords (shorter episodes)."""
    packings = check_packings(packings, test=test, command="evaluate")
    names = [e.name for e in entries]
    if not entries or len(set(names)) != len(names):
        raise ValueError(f"--entry: need at least one, each name once (got {names})")
    rows = RowFile(csv, ROW_FIELDS, row_key)
    if other := sorted({r.get("env_id", "") for r in rows.rows.values()} - {ENV_ID}):
        raise ValueError(f"{csv}: holds rows of {other}; this board is {ENV_ID} only")
    jobs = []
    for spec in entries:
        for i, player in enumerate(players(spec, overrides)):
            for force in FORCES:
                for p in packings:
                    key = row_key({"policy": spec.name, "train_seed": player.train_seed,
                                   "packing": p, "F0": force})  # fmt: skip
                    old = rows.rows.get(key)
                    if old is None:
                        jobs.append((spec, i, p, force, overrides))
                    elif old.get("identity") != player.identity:
                        raise ValueError(
                            f"{csv}: entry {spec.name!r} (train_seed {player.train_seed!r}) "
                            f"was played as {old.get('identity')!r}, now {player.identity!r}; "
                            "give the new one another name (or delete those rows)")
    t0 = time.perf_counter()

    def record(res: dict[str, Any]) -> None:
        r = res["row"]
        rows.add(r)
        if verbose:
            print(f"{r['policy']} seed {r['train_seed']!s:>2} packing {r['packing']:>3} F0 "
                  f"{r['F0']:g}: return {r['return']:.4f} ({time.perf_counter() - t0:.0f} s)",
                  flush=True)  # fmt: skip

    return run_jobs(jobs, record, workers)


# ------------------------------------------------------------------------------ curve
def curve_checkpoints(run: str | Path, every: int) -> list[tuple[int, Path]]:
    """(env steps, zip) of the run's checkpoints at multiples of ``every`` and of the last one
    (the final ``model.zip`` when no checkpoint has its steps)."""
    from .ppo_study import checkpoint_list

    found = [(t, z) for t, z, _ in checkpoint_list(run)]
    if not found:
        raise FileNotFoundError(f"{run}: no checkpoints/ppo_*_steps.zip and no model.zip")
    last = max(t for t, _ in found)
    return [(t, z) for t, z in found if t % int(every) == 0 or t == last]


def wall_times(run: str | Path, steps: Sequence[int]) -> tuple[dict[int, float | None], str]:
    """The training wall time (s) at which each of ``steps`` was reached, and its source.

    From ``tb/progress.csv`` where it has ``time/time_elapsed`` rows: SB3's seconds since the
    segment's ``learn()`` started, the segments of a resumed training added end to end (a
    decrease starts a new one), linearly interpolated between the logged steps from (0, 0), and
    extended to the final model by ``train_info.json``'s ``wall_time_s`` (steps beyond both:
    none). This counts the learning, not the set-up before it or the time between segments.
    Otherwise from file mtimes: a checkpoint's minus that of ``ppo_0_steps.zip`` (written when
    the training started), including any time the training was stopped."""
    run = Path(run)
    logged = [r for r in read_rows(run / "tb" / "progress.csv")
              if r.get("time/time_elapsed") not in (None, "")
              and r.get("time/total_timesteps") not in (None, "")]  # fmt: skip
    if logged:
        xs, ys, offset, last = [0.0], [0.0], 0.0, 0.0
        for r in logged:
            t, e = float(r["time/total_timesteps"]), float(r["time/time_elapsed"])
            if e < last:  # a resumed segment: its clock starts again
                offset += last
            last = e
            if t >= xs[-1]:
                xs.append(t)
                ys.append(offset + e)
        try:
            info = json.loads((run / "train_info.json").read_text())
            if float(info["timesteps"]) > xs[-1] and float(info["wall_time_s"]) >= ys[-1]:
                xs.append(float(info["timesteps"]))
                ys.append(float(info["wall_time_s"]))
        except (OSError, ValueError, KeyError, TypeError):
            pass
        return ({int(t): (float(np.interp(t, xs, ys)) if t <= xs[-1] else None) for t in steps},
                "progress.csv")  # fmt: skip
    from .ppo_study import checkpoint_list

    files = {t: z for t, z, _ in checkpoint_list(run)}
    start = run / "checkpoints" / "ppo_0_steps.zip"
    if not start.is_file():
        return {int(t): None for t in steps}, ""
    t0 = start.stat().st_mtime
    return {int(t): (files[t].stat().st_mtime - t0 if t in files else None) for t in steps}, "mtime"


def _curve_key(row: Mapping[str, Any]) -> tuple[str, str, str]:
    return (str(int(row["steps"])), str(int(row["packing"])), f"{float(row['F0']):g}")


def curve(run: str | Path, *, every: int = 50_000, packings: Sequence[int] = VALIDATION,
          workers: int = 0, overrides: Mapping[str, Any] | None = None,
          verbose: bool = True) -> dict[str, Any]:  # fmt: skip
    """The validation curve of a training run (module docstring); returns validation_best."""
    run = Path(run)
    packings = check_packings(packings, command="curve")
    if int(every) < 1:
        raise ValueError(f"--every: got {every}; must be >= 1 env step")
    cks = curve_checkpoints(run, every)
    walls, source = wall_times(run, [t for t, _ in cks])
    rows = RowFile(run / CURVE_FILE, CURVE_FIELDS, _curve_key)
    jobs, specs = [], {}
    for steps, _zip in cks:
        spec = EntrySpec(run.name, "learned", str(run), str(steps))
        specs[steps] = spec
        for force in FORCES:
            for p in packings:
                if _curve_key({"steps": steps, "packing": p, "F0": force}) not in rows.rows:
                    jobs.append((spec, 0, p, force, overrides))
    t0 = time.perf_counter()

    def record(res: dict[str, Any]) -> None:
        r = res["row"]
        steps = int(r["checkpoint"])
        wall = walls.get(steps)
        rows.add({**{k: r.get(k, "") for k in CURVE_FIELDS}, "steps": steps,
                  "wall_time_s": "" if wall is None else wall,
                  "wall_time_source": source if wall is not None else "",
                  "checkpoint_file": Path(r["source"]).relative_to(run).as_posix()})  # fmt: skip
        if verbose:
            print(f"{run.name} @ {steps}: packing {r['packing']} F0 {r['F0']:g} return "
                  f"{r['return']:.4f} ({time.perf_counter() - t0:.0f} s)", flush=True)

    run_jobs(jobs, record, workers)
    return write_best(run, [t for t, _ in cks], packings)


def checkpoint_means(rows: Iterable[Mapping[str, Any]], packings: Sequence[int],
                     forces: Sequence[float] = FORCES) -> dict[int, dict[str, Any]]:  # fmt: skip
    """Per checkpoint (env steps) with every (packing, force) of the validation set: the mean
    over packings of each packing's mean return over the forces, its 95% t half-width and the
    mean wall time."""
    by: dict[int, dict[tuple[int, str], float]] = {}
    wall: dict[int, str] = {}
    for r in rows:
        t = int(r["steps"])
        by.setdefault(t, {})[(int(r["packing"]), f"{float(r['F0']):g}")] = float(r["return"])
        wall[t] = r.get("wall_time_s", "")
    out = {}
    for t, got in sorted(by.items()):
        need = [(p, f"{f:g}") for p in packings for f in forces]
        if any(k not in got for k in need):
            continue
        per = [float(np.mean([got[(p, f"{f:g}")] for f in forces])) for p in packings]
        m, h, n = mean_ci(per)
        out[t] = {"steps": t, "mean": m, "ci95": h, "packings": n,
                  "wall_time_s": float(wall[t]) if wall.get(t) not in (None, "") else None}
    return out


def write_best(run: Path, steps: Sequence[int], packings: Sequence[int]) -> dict[str, Any]:
    """``RUN/validation_best.json`` from the run's curve (complete checkpoints of ``steps``)."""
    rows = read_rows(run / CURVE_FILE)
    means = {t: m for t, m in checkpoint_means(rows, packings).items() if t in set(steps)}
    source = next((r["wall_time_source"] for r in rows if r.get("wall_time_source")), "")
    if not means:
        raise ValueError(f"{run / CURVE_FILE}: no checkpoint played on every validation packing "
                         "under every force yet")  # fmt: skip
    best = max(means.values(), key=lambda m: (m["mean"], -m["steps"]))
    final = means.get(max(steps))
    from .force_entries import resolve_checkpoint

    zip_path, _ = resolve_checkpoint(run, str(best["steps"]))
    out = {
        "steps": best["steps"], "checkpoint": zip_path.relative_to(run).as_posix(),
        "validation_mean": best["mean"], "validation_ci95": best["ci95"],
        "wall_time_s": best["wall_time_s"], "wall_time_source": source, "env_id": ENV_ID,
        "packings": list(packings),
        "forces": list(FORCES),
        "rule": "the checkpoint of highest validation mean (each packing's mean return over the "
                "three forces, averaged over the packings; deterministic policy); the earliest "
                "of equal means",
        "final_steps": max(steps),
        "final_validation_mean": None if final is None else final["mean"],
        "final_validation_ci95": None if final is None else final["ci95"],
        "curve": list(means.values()),
    }  # fmt: skip
    out = json_safe(out)
    write_text_atomic(run / BEST_FILE, json.dumps(out, indent=2) + "\n")
    return out


def json_safe(obj: Any) -> Any:
    """``obj`` with every non-finite float as None (strict JSON: one packing has no interval)."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


# ------------------------------------------------------------------------------ distill
def distill(run: str | Path, *, checkpoint: str | None = None,
            packings: Sequence[int] = VALIDATION, n_bins: int = N_BINS, workers: int = 0,
            overrides: Mapping[str, Any] | None = None, spec: EntrySpec | None = None,
            verbose: bool = True) -> dict[str, Any]:  # fmt: skip
    """``RUN/distillation.json``: the mean deterministic action per phase bin (module docstring)
    over ``packings`` x the forces. ``spec`` (tests) plays another entry's first player."""
    run = Path(run)
    packings = check_packings(packings, command="distill")
    spec = spec or EntrySpec(f"{run.name}_distilled", "learned", str(run), checkpoint)
    player = players(spec, overrides)[0]
    base = residual_base(player.controller, run)
    episodes: list[tuple[float, np.ndarray, float]] = []

    def record(res: dict[str, Any]) -> None:
        episodes.append((float(res["row"]["F0"]), res["actions"], res["control_interval"]))
        if verbose:
            r = res["row"]
            print(f"distill {run.name}: packing {r['packing']} F0 {r['F0']:g} return "
                  f"{r['return']:.4f}", flush=True)  # fmt: skip

    jobs = [(spec, 0, p, f, overrides, True) for f in FORCES for p in packings]
    run_jobs(jobs, record, workers)
    out = {
        **distillation_table(episodes, base.omega, n_bins),
        "env_id": ENV_ID, "run": run.name, "steps": player.checkpoint,
        "model": Path(player.source).relative_to(run).as_posix()
        if Path(player.source).is_relative_to(run) else player.source,
        "base_schedule": base.as_dict(), "packings": packings, "forces": list(FORCES),
        "phase": "psi_k = omega_base * ((k + 0.5) * dt) mod 2 pi (the base schedule at control "
                 "interval k's midpoint, where schedule_residual mode samples the schedule); "
                 "bin = floor(n_bins * psi_k / (2 pi))",
        "average": "the mean of the played actions (clipped to [-1, 1]) over every step of every "
                   "episode whose phase falls in the bin",
    }  # fmt: skip
    out = json_safe(out)
    write_text_atomic(run / DISTILLATION_FILE, json.dumps(out, indent=2) + "\n")
    return out


def distillation_table(episodes: Sequence[tuple[float, np.ndarray, float]], omega: float,
                       n_bins: int = N_BINS) -> dict[str, Any]:  # fmt: skip
    """``mean_action`` (n_bins x action size), ``count`` and ``std`` per phase bin of the
    episodes ``(F0, actions per step, control interval)``, and the same per force."""
    if not episodes:
        raise ValueError("distillation: no episodes")
    width = episodes[0][1].shape[1]
    pooled = [[] for _ in range(n_bins)]
    forces: dict[str, list[list[np.ndarray]]] = {}
    for force, actions, dt in episodes:
        mine = forces.setdefault(f"{force:g}", [[] for _ in range(n_bins)])
        for k, a in enumerate(actions):
            b = phase_bin(omega, k, dt, n_bins)
            pooled[b].append(a)
            mine[b].append(a)

    def summary(bins: list[list[np.ndarray]]) -> dict[str, Any]:
        if any(not b for b in bins):
            empty = [i for i, b in enumerate(bins) if not b]
            raise ValueError(f"distillation: phase bins {empty} hold no step (too few steps for "
                             f"{n_bins} bins)")  # fmt: skip
        return {"mean_action": [np.mean(b, axis=0).tolist() for b in bins],
                "std": [np.std(b, axis=0).tolist() for b in bins],
                "count": [len(b) for b in bins]}  # fmt: skip

    out = {"n_bins": int(n_bins), "action_size": int(width), **summary(pooled)}
    out["by_force"] = {f: summary(b)["mean_action"] for f, b in forces.items()
                       if all(b)}  # fmt: skip
    return out


# ------------------------------------------------------------------------------ CLI
def build_parser() -> argparse.ArgumentParser:
    from ..common.cli_args import OneLineParser, integer

    p = OneLineParser(prog="python -m agents.rl.force_leaderboard",
                      description=__doc__.splitlines()[0])  # fmt: skip
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("curve", help="a run's validation curve and its best checkpoint")
    c.add_argument("--run", required=True, help="an `undulate train` folder")
    c.add_argument("--every", type=integer(1), default=50_000,
                   help="env steps between the checkpoints played (and the last one)")
    c.add_argument("--packings", type=integer(0), nargs="+", default=list(VALIDATION),
                   help="validation packings (default 8-23)")
    c.add_argument("--workers", type=integer(0), default=0,
                   help="spawned processes (0: this one)")
    d = sub.add_parser("distill", help="a run's mean action per phase bin")
    d.add_argument("--run", required=True, help="an `undulate train` folder")
    d.add_argument("--checkpoint", default=None,
                   help="env steps N or 'final' (default: validation_best.json's)")
    d.add_argument("--packings", type=integer(0), nargs="+", default=list(VALIDATION),
                   help="validation packings (default 8-23)")
    d.add_argument("--workers", type=integer(0), default=0,
                   help="spawned processes (0: this one)")
    e = sub.add_parser("evaluate", help="entries on packings x forces, one row per episode")
    e.add_argument("--entry", required=True, nargs="+", metavar="NAME=KIND:SOURCE",
                   help="an entry, e.g. tqc=learned:runs/tqc_s0,runs/tqc_s1 or "
                        "tuned_force_mixture=schedule:docs/force_search/mixture/best.json")
    e.add_argument("--packings", type=integer(0), nargs="+", default=list(VALIDATION),
                   help="packings (default the validation packings 8-23)")
    e.add_argument("--test", action="store_true",
                   help="allow the held-out test packings 100-163 (once, at the end)")
    e.add_argument("--csv", default=str(EPISODES_CSV), help="the rows' CSV")
    e.add_argument("--checkpoint", default=None,
                   help="learned kinds: env steps N or 'final' (default validation_best.json's)")
    e.add_argument("--stochastic-seed", type=integer(0), default=0,
                   help="the stochastic control's seed")
    e.add_argument("--workers", type=integer(0), default=0,
                   help="spawned processes (0: this one)")
    r = sub.add_parser("report", help="the board's Markdown report from the rows' CSV")
    r.add_argument("--csv", default=str(EPISODES_CSV), help="the rows' CSV")
    r.add_argument("--out", default=str(REPORT_MD), help="the report (Markdown)")
    r.add_argument("--bar", default=None,
                   help="the bar (default: the non-learned entry of best validation mean)")
    r.add_argument("--learned", default=None,
                   help="the learned entry (default: the one of best validation seed mean)")
    r.add_argument("--robust", default="tuned_force_mixture",
                   help="the robust open loop, the clairvoyant gain's baseline")
    r.add_argument("--reference", default="clairvoyant", help="the clairvoyant reference")
    r.add_argument("--runs", nargs="*", default=[], help="run folders: their learning curves")
    r.add_argument("--figures", default=str(ROOT / "docs" / "figures"),
                   help="where the learning-curve figures go")
    r.add_argument("--n-boot", type=integer(100), default=10_000, help="bootstrap resamples")
    r.add_argument("--boot-seed", type=integer(0), default=0, help="the bootstrap's seed")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    from ..common.cli_args import run_with_one_line_errors

    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    prog = f"python -m agents.rl.force_leaderboard {args.command}"
    return run_with_one_line_errors(prog, lambda: _run(args))


def _run(args: argparse.Namespace) -> int:
    if args.command == "curve":
        best = curve(args.run, every=args.every, packings=args.packings, workers=args.workers)
        half = best["validation_ci95"]
        print(f"best checkpoint {best['steps']} steps: validation mean "
              f"{best['validation_mean']:.4f}" + ("" if half is None else f" ± {half:.4f}"))
    elif args.command == "distill":
        out = distill(args.run, checkpoint=args.checkpoint, packings=args.packings,
                      workers=args.workers)  # fmt: skip
        print(f"wrote {Path(args.run) / DISTILLATION_FILE} ({out['n_bins']} bins, steps "
              f"{out['steps']})")  # fmt: skip
    elif args.command == "evaluate":
        entries = [parse_entry(t, args.checkpoint, args.stochastic_seed) for t in args.entry]
        n = evaluate(entries, args.packings, csv=args.csv, test=args.test, workers=args.workers)
        print(f"{n} episodes played into {args.csv}")
    else:
        from ..common.outputs import refuse_a_partial_report
        from .force_leaderboard_report import write_report

        refuse_a_partial_report(args.out, REPORT_MD, [(args.csv, EPISODES_CSV)])
        write_report(args.csv, args.out, bar=args.bar, learned=args.learned,
                     robust=args.robust, reference=args.reference, runs=args.runs,
                     figures=args.figures, n_boot=args.n_boot, seed=args.boot_seed)  # fmt: skip
        print(f"wrote {args.out}")
    return 0


__all__ = ["curve", "distill", "distillation_table", "evaluate", "main", "run_jobs",
           "wall_times", "write_best"]

if __name__ == "__main__":
    sys.exit(main())
