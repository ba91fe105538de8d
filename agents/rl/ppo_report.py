"""Tables and figures of the PPO study from the rows of :mod:`agents.rl.ppo_study`.

    python -m agents.rl.ppo_report --csv runs/ppo_study/eval.csv --runs runs/ppo_study \
        --rec runs/ppo_study/rec --docs docs

The rows and their statistics live in :mod:`agents.rl.ppo_stats`, the figures in
:mod:`agents.rl.ppo_figures`; this module writes the tables and the report. Statistics: a
policy's value is the mean over held-out packings with a t-based 95% confidence interval
(n = packings); a PPO configuration's value is the mean of its training seeds' means with a t
interval over seeds (n = seeds). "Beyond the frontier" is tested against the *time-sharing
frontier* of the baselines: switching between two schedules (fractions lambda, 1 - lambda) gives
the velocity lambda v1 + (1 - lambda) v2 at the dissipated power lambda P1 + (1 - lambda) P2, so
the lower convex hull of the baselines' (v, P) points is the least power reachable at each
velocity by mixing them, and progress per energy there is F0 v / P. A policy is beyond the
frontier when its progress per energy exceeds the frontier's at its own velocity; the excess gets
a 95% interval from a paired bootstrap over packings (every policy resampled on the same packings).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..common.outputs import read_rows
from ..common.stats import mean_ci
from .ppo_figures import CONTINUES, learned_figure, learning_figure, pareto_figure
from .ppo_stats import (
    baseline_groups,
    dominated_by,
    excess_over_frontier,
    load_rows,
    paired_diff,
    ppo_labels,
    ppo_runs,
    select,
    summary,
)


# ------------------------------------------------------------------------------ tables
def _fr(x: tuple[float, float, float]) -> str:
    e, lo, hi = x
    if math.isnan(lo):
        return f"{e:.3g}"
    return f"{e:.3g} [{lo:.3g}, {hi:.3g}]"


def _f(x: tuple[float, float, int], scale: float = 1.0, digits: int = 3) -> str:
    m, h, _ = x
    if math.isnan(m):
        return "-"
    if math.isnan(h):
        return f"{scale * m:.{digits}g}"
    return f"{scale * m:.{digits}g} ± {scale * h:.2g}"


def baseline_table(rows, rule: str) -> str:
    lines = ["| policy | n | mean velocity (mm/s) | progress per energy (mean of episodes) | "
             "F0 <Δx> / <E> [95% CI] | return | spectral peak ω (rad/s) | "
             "reached / jammed / time cap |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for b in baseline_groups(rows, rule):
        s = summary(b["rows"])
        o = s["outcomes"]
        lines.append(
            f"| {b['label']} | {s['mean_velocity'][2]} | {_f(s['mean_velocity'], 1e3)} | "
            f"{_f(s['progress_per_energy'])} | {_fr(s['efficiency'])} | "
            f"{_f(s['episode_return'])} | {s['spectral_peak_omega'][0]:.0f} | "
            f"{o['reached_target']} / {o['jammed']} / {o['time_cap']} |"
        )
    return "\n".join(lines)


def ppo_table(rows, label: str, bases, F0: float) -> tuple[str, list[dict[str, Any]]]:
    lines = ["| policy | train seed | checkpoint | mode | n | mean velocity (mm/s) | progress per "
             "energy (mean of episodes) | F0 <Δx> / <E> [95% CI] | return | excess over frontier "
             "[95% CI] | dominated by | spectral peak ω, mean drive ω (rad/s) | "
             "reached / jammed / time cap |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    recs = []
    for seed, d in sorted(ppo_runs(rows, label).items()):
        for t in (d["initial"], d["final"]):
            for det in (True, False):
                rs = select(rows, policy=label, train_seed=seed, checkpoint=t, deterministic=det)
                if not rs:
                    continue
                s = summary(rs)
                ex = excess_over_frontier(bases, rs, F0)
                dom = dominated_by(bases, s)
                recs.append({"label": label, "seed": seed, "checkpoint": t, "deterministic": det,
                             "summary": s, "excess": ex, "dominated_by": dom})  # fmt: skip
                lines.append(
                    f"| {label} | {seed} | {t} | {'det' if det else 'stoch'} | "
                    f"{s['mean_velocity'][2]} | {_f(s['mean_velocity'], 1e3)} | "
                    f"{_f(s['progress_per_energy'])} | {_fr(s['efficiency'])} | "
                    f"{_f(s['episode_return'])} | "
                    f"{ex['excess']:+.3f} [{ex['lo']:+.3f}, {ex['hi']:+.3f}] | "
                    f"{', '.join(dom) or 'none'} | {s['spectral_peak_omega'][0]:.0f}, "
                    f"{mean_ci([r['mean_drive_omega'] for r in rs])[0]:.0f} | "
                    f"{s['outcomes']['reached_target']} / {s['outcomes']['jammed']} / "
                    f"{s['outcomes']['time_cap']} |"
                )
    return "\n".join(lines), recs


def learning_table(rows, label: str, initial_label: str | None = None
                   ) -> tuple[str, dict[str, Any]]:  # fmt: skip
    """Final minus initial held-out return per seed (paired over packings) and over seeds
    (``initial_label``: take the initial policy from that label's same seed)."""
    lines = ["| policy | train seed | mode | n | initial return | final return | final - initial "
             "(paired) | Δ mean velocity (mm/s) | Δ progress per energy |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    out: dict[str, Any] = {}
    for det in (True, False):
        deltas = []
        for seed, d in sorted(ppo_runs(rows, label).items()):
            a = select(rows, policy=label, train_seed=seed, checkpoint=d["final"],
                       deterministic=det)  # fmt: skip
            if initial_label is not None:
                d0 = ppo_runs(rows, initial_label).get(seed)
                b = [] if d0 is None else select(rows, policy=initial_label, train_seed=seed,
                                                 checkpoint=d0["initial"], deterministic=det)
            else:
                b = select(rows, policy=label, train_seed=seed, checkpoint=d["initial"],
                           deterministic=det)  # fmt: skip
            if not a or not b:
                continue
            dr = paired_diff(a, b, "episode_return")
            dv = paired_diff(a, b, "mean_velocity")
            de = paired_diff(a, b, "progress_per_energy")
            deltas.append(dr[0])
            lines.append(
                f"| {label} | {seed} | {'det' if det else 'stoch'} | {dr[2]} | "
                f"{_f(mean_ci([r['episode_return'] for r in b]))} | "
                f"{_f(mean_ci([r['episode_return'] for r in a]))} | {_f(dr)} | {_f(dv, 1e3)} | "
                f"{_f(de)} |"
            )
        if deltas:
            m = mean_ci(deltas)
            out["det" if det else "stoch"] = m
            lines.append(f"| {label} | over seeds | {'det' if det else 'stoch'} | {m[2]} | | | "
                         f"{_f(m)} | | |")  # fmt: skip
    return "\n".join(lines), out


def merge_csvs(paths: Sequence[Path], out: Path) -> None:
    """The rows of several study CSVs (baselines, one per run) as one CSV (atomic)."""
    from .ppo_study import append_rows

    rows = [r for p in paths for r in read_rows(p)]
    if out.exists():
        out.unlink()
    append_rows(out, rows)


def pause_intervals(path: Path | None, day: str) -> list[tuple[float, float]]:
    """(start, end) POSIX times of the lead's pauses (``paused HH:MM:SS`` / ``resumed ...``
    lines of /work/flags/paused.log, on the UTC date ``day``, YYYY-MM-DD)."""
    import datetime as dt

    if path is None or not Path(path).exists():
        return []
    out, start = [], None
    for line in Path(path).read_text().splitlines():
        parts = line.split()
        if len(parts) != 2:
            continue
        t = dt.datetime.fromisoformat(f"{day}T{parts[1]}+00:00").timestamp()
        if parts[0] == "paused":
            start = t
        elif parts[0] == "resumed" and start is not None:
            out.append((start, t))
            start = None
    if start is not None:
        out.append((start, float("inf")))
    return out


def runs_table(run_dirs: Mapping[tuple[str, int], Path], paused_log: Path | None = None) -> str:
    """Env steps, wall-clock (minus the lead's pauses), rates and where the time went."""
    import datetime as dt

    lines = ["| run | seed | env steps | episodes | wall (s) | paused (s) | wall - paused (s) | "
             "env steps/s | env step_wait share | PPO update share | env-alone rate in run "
             "(steps/s) |", "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for (label, seed), run in sorted(run_dirs.items()):
        p = run / "train_info.json"
        if not p.exists():
            continue
        info = json.loads(p.read_text())
        end = p.stat().st_mtime
        start = end - float(info["wall_time_s"])
        day = dt.datetime.fromtimestamp(end, dt.timezone.utc).strftime("%Y-%m-%d")
        paused = sum(max(0.0, min(end, b) - max(start, a))
                     for a, b in pause_intervals(paused_log, day))  # fmt: skip
        wall = float(info["wall_time_s"])
        active = wall - paused
        env_s, upd = float(info.get("env_step_s", "nan")), float(info.get("update_s", "nan"))
        lines.append(
            f"| {label} | {seed} | {info['timesteps']} | {info['episodes']} | {wall:.0f} | "
            f"{paused:.0f} | {active:.0f} | {info['timesteps'] / active:.1f} | "
            f"{env_s / wall:.1%} | {upd / wall:.1%} | "
            f"{info.get('env_steps_timed', 0) / env_s:.1f} |"
        )
    return "\n".join(lines)


def report(csv_path: Path | Sequence[Path], runs_root: Path | None, rec: Path | None,
           docs: Path, paused_log: Path | None = None) -> dict[str, Any]:  # fmt: skip
    """Figures (docs/figures/ppo_study/), tables (docs/ppo_study_tables.md) and the numbers
    (docs/ppo_study_summary.json) from the rows of one CSV, or of several merged into
    docs/ppo_study_episodes.csv."""
    from ..common.outputs import data_rows, refuse_fewer_rows

    if not isinstance(csv_path, (str, os.PathLike)):
        merged = docs / "ppo_study_episodes.csv"
        new = merged.with_name(f".{merged.name}.new-{os.getpid()}")
        try:  # the committed table is replaced only by one with as many rows or more
            merge_csvs([Path(p) for p in csv_path], new)
            refuse_fewer_rows(merged, data_rows(new))
            os.replace(new, merged)
        finally:
            new.unlink(missing_ok=True)
        csv_path = merged
    elif data_rows(Path(csv_path)) == 0:
        refuse_fewer_rows(docs / "ppo_study_episodes.csv", 0)  # no rows: no report at all
    rows = load_rows(csv_path)
    labels = ppo_labels(rows)
    figs = docs / "figures" / "ppo_study"
    result: dict[str, Any] = {"tables": {}}
    run_dirs: dict[tuple[str, int], Path] = {}
    if runs_root is not None:
        for label in labels:
            for seed in ppo_runs(rows, label):
                p = runs_root / f"{label}_seed{seed}"
                if p.exists():
                    run_dirs[(label, seed)] = p
    for rule in sorted({r["basal_rule"] for r in rows}):
        bases = baseline_groups(rows, rule)
        if not bases:
            continue
        rule_labels = [lb for lb in labels
                       if any(d["rule"] == rule for d in ppo_runs(rows, lb).values())]
        pf = pareto_figure(rows, rule, figs / f"pareto_{rule}.png", rule_labels)
        result["tables"][f"baselines_{rule}"] = baseline_table(rows, rule)
        result[f"hull_{rule}"] = pf.get("hull")
        for lb in rule_labels:
            tab, recs = ppo_table(rows, lb, bases, pf["F0"])
            result["tables"][f"ppo_{lb}"] = tab
            result[f"records_{lb}"] = recs
    if run_dirs:
        result["tables"]["runs"] = runs_table(run_dirs, paused_log)
    if labels:
        main = [lb for lb in labels if lb not in CONTINUES]
        learning_figure(rows, run_dirs, figs / "learning_curves.png", main)
        for lb in labels:
            tab, out = learning_table(rows, lb, CONTINUES.get(lb))
            result["tables"][f"learning_{lb}"] = tab
            result[f"learning_{lb}"] = out
    if rec is not None and labels:
        finals = {}
        for lb in labels:
            runs = ppo_runs(rows, lb)
            if runs and lb != "ppo_stop" and lb not in CONTINUES:
                seed = min(runs)
                finals[lb] = (seed, runs[seed]["final"])
        result["learned"] = learned_figure(rec, figs / "learned.png", finals)
        if "ppo_stop" in labels:
            runs = ppo_runs(rows, "ppo_stop")
            seed = min(runs)
            result["learned_stop"] = learned_figure(
                rec, figs / "learned_stop.png", {"ppo_stop": (seed, runs[seed]["final"])},
                rule="stop")  # fmt: skip
    tables = docs / "ppo_study_tables.md"
    text = "\n\n".join(f"### {k}\n\n{v}" for k, v in result["tables"].items())
    tables.write_text("# PPO study: generated tables (agents/rl/ppo_report.py)\n\n" + text + "\n")

    def _clean(o):
        if isinstance(o, dict):
            return {str(k): _clean(v) for k, v in o.items() if k != "rows"}
        if isinstance(o, (list, tuple)):
            return [_clean(v) for v in o]
        if isinstance(o, float) and not math.isfinite(o):
            return None
        if isinstance(o, (np.floating, np.integer)):
            return o.item()
        return o

    (docs / "ppo_study_summary.json").write_text(
        json.dumps(_clean({k: v for k, v in result.items() if k != "tables"}), indent=1))
    return result


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.rl.ppo_report")
    p.add_argument("--csv", required=True, nargs="+",
                   help="study CSV(s); several are merged into DOCS/ppo_study_episodes.csv")
    p.add_argument("--runs", default=None)
    p.add_argument("--rec", default=None)
    p.add_argument("--docs", default="docs")
    p.add_argument("--paused-log", default=None,
                   help="a log of the machine's pauses ('paused HH:MM:SS' / 'resumed HH:MM:SS' "
                   "lines), subtracted from the wall-clock")
    a = p.parse_args(argv)
    csvs = [Path(c) for c in a.csv]
    from ..common.cli_args import run_with_one_line_errors
    from ..common.outputs import ReplaceError

    def run() -> int:
        res = report(csvs[0] if len(csvs) == 1 else csvs, Path(a.runs) if a.runs else None,
                     Path(a.rec) if a.rec else None, Path(a.docs),
                     Path(a.paused_log) if a.paused_log else None)  # fmt: skip
        for k, v in res["tables"].items():
            print(f"## {k}\n{v}\n")
        return 0

    return run_with_one_line_errors("ppo_report", run, (ReplaceError,))


if __name__ == "__main__":
    raise SystemExit(main())
