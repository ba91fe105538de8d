"""The leaderboard tables (docs/leaderboard.md) from the episode rows of
:mod:`agents.rl.leaderboard`.

Statistics, all over held-out packings (the unit of replication; every policy is run on the
same packings, so comparisons are paired):

* return: mean with a two-sided 95% Student t interval (``scipy.stats.t``);
* paired difference to the tuned best: the per-packing difference, mean and t interval;
* frontier excess: progress per energy F0 v / P (velocity and charged power averaged over
  packings) minus that of the sinusoids' *time-sharing frontier* at the same velocity (the lower
  convex hull of the sinusoids' (v, P) points: what switching between two sinusoids reaches),
  with a 95% percentile bootstrap over packings (999 resamples of the packings, shared by every
  policy and the sinusoids, so that the frontier moves with the policy);
* rankings at P0/2 and 2 P0: every episode's ratio recomputed as F0 dx / (W+ + P0' T) from its
  recorded work and duration (exact for open-loop schedules, whose actions do not depend on P0);
* learned policies with several training seeds: the interquartile mean over seeds x packings
  with a stratified bootstrap interval (packings resampled within each seed).
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from dem_core.support.files import atomic_path, write_text_atomic

from ..common.outputs import ReplaceError, read_rows
from ..common.stats import mean_ci
from .ppo_stats import frontier_ppe, lower_hull


# ------------------------------------------------------------------------------ statistics
def paired(a: Mapping[int, float], b: Mapping[int, float]) -> tuple[float, float, int]:
    """Mean and 95% t half-width of a[p] - b[p] over the packings both have."""
    common = sorted(set(a) & set(b))
    return mean_ci([a[p] - b[p] for p in common])


def iqm(values: Sequence[float]) -> float:
    """Interquartile mean: the mean of the middle 50% (``scipy.stats.trim_mean``, 25% cut)."""
    return float(stats.trim_mean(np.asarray(values, dtype=float), 0.25))


def stratified_iqm_ci(by_seed: Mapping[Any, Sequence[float]], n_boot: int = 2000,
                      seed: int = 0) -> tuple[float, float, float]:  # fmt: skip
    """IQM over all (seed, packing) scores and a 95% percentile interval from a stratified
    bootstrap: each training seed's packings resampled with replacement, seeds kept."""
    groups = [np.asarray(v, dtype=float) for v in by_seed.values() if len(v)]
    point = iqm(np.concatenate(groups))
    rng = np.random.default_rng(seed)
    boot = [iqm(np.concatenate([g[rng.integers(0, g.size, g.size)] for g in groups]))
            for _ in range(n_boot)]  # fmt: skip
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return point, float(lo), float(hi)


# ------------------------------------------------------------------------------ rows
def _f(r: Mapping[str, Any], k: str) -> float:
    try:
        return float(r[k])
    except (KeyError, TypeError, ValueError):
        return float("nan")


def ratio(r: Mapping[str, Any], p0_factor: float = 1.0) -> float:
    """The episode's F0 dx / (W+ + P0' T) with P0' = p0_factor x its recorded P0."""
    return _f(r, "F0") * _f(r, "net_progress") / (
        _f(r, "total_positive_work") + p0_factor * _f(r, "resting_power") * _f(r, "episode_time")
    )


def charged_power(r: Mapping[str, Any]) -> float:
    """(W+ + P0 T) / T, W."""
    return _f(r, "total_charged_energy") / _f(r, "episode_time")


def group(rows: Sequence[Mapping[str, Any]]) -> dict[str, list[Mapping[str, Any]]]:
    out: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        out.setdefault(r["policy"], []).append(r)
    return out


def per_packing(rs: Sequence[Mapping[str, Any]], fn: Callable[[Mapping[str, Any]], float]):
    return {int(r["packing"]): fn(r) for r in rs}


def frontier_excess(sinusoids: Sequence[Sequence[Mapping[str, Any]]],
                    policies: Mapping[str, Sequence[Mapping[str, Any]]], F0: float,
                    n_boot: int = 999, seed: int = 0) -> dict[str, tuple[float, float, float]]:
    """Per policy (excess, lo, hi): its F0 v/P minus the sinusoid frontier's at its v (module
    docstring), with a 95% percentile bootstrap over the packings every policy and sinusoid has
    (one set of resamples shared by all, so the frontier and the policy move together)."""
    nan3 = (float("nan"),) * 3
    sets = [{int(r["packing"]) for r in s} for s in sinusoids]
    sets += [{int(r["packing"]) for r in rs} for rs in policies.values()]
    packs = sorted(set.intersection(*sets)) if sets else []
    if len(packs) < 2:
        return {name: nan3 for name in policies}

    def table(rs, fn):
        d = per_packing(rs, fn)
        return np.array([d[k] for k in packs])

    def vel(r):
        return _f(r, "mean_velocity")

    sv = np.array([table(s, vel) for s in sinusoids])  # (n_sin, n_packs)
    sp = np.array([table(s, charged_power) for s in sinusoids])
    pv = {n: table(rs, vel) for n, rs in policies.items()}
    pp = {n: table(rs, charged_power) for n, rs in policies.items()}

    def excess(idx: np.ndarray) -> dict[str, float]:
        hull = lower_hull(list(zip(sv[:, idx].mean(axis=1), sp[:, idx].mean(axis=1),
                                   strict=True)))  # fmt: skip
        out = {}
        for n in policies:
            v = float(pv[n][idx].mean())
            out[n] = F0 * v / float(pp[n][idx].mean()) - frontier_ppe(hull, v, F0)
        return out

    point = excess(np.arange(len(packs)))
    rng = np.random.default_rng(seed)
    boot = [excess(rng.integers(0, len(packs), len(packs))) for _ in range(n_boot)]
    res = {}
    for n in policies:
        lo, hi = np.percentile([b[n] for b in boot], [2.5, 97.5])
        res[n] = (point[n], float(lo), float(hi))
    return res


# ------------------------------------------------------------------------------ tables
def summary_table(rows: Sequence[Mapping[str, Any]], best: str = "tuned_best") -> list[dict]:
    """One dict per policy (ordered by mean return, best first)."""
    groups = group(rows)
    sins = [rs for rs in groups.values() if rs[0]["family"] == "sinusoid"]
    F0 = _f(rows[0], "F0") if rows else float("nan")
    ref = per_packing(groups[best], lambda r: _f(r, "return")) if best in groups else {}
    excess = frontier_excess(sins, groups, F0) if sins else {}
    out = []
    for name, rs in groups.items():
        ret = mean_ci([_f(r, "return") for r in rs])
        d = paired(per_packing(rs, lambda r: _f(r, "return")), ref) if ref else (math.nan,) * 3
        ex = excess.get(name, (math.nan,) * 3)
        outcomes: dict[str, int] = {}
        for r in rs:
            outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
        out.append({
            "policy": name, "family": rs[0]["family"], "n": ret[2],
            "return": ret[0], "return_ci": ret[1],
            "mean_velocity": mean_ci([_f(r, "mean_velocity") for r in rs])[0],
            "power": mean_ci([charged_power(r) for r in rs])[0],
            "progress_per_energy": mean_ci([_f(r, "progress_per_energy") for r in rs])[0],
            "excess": ex[0], "excess_lo": ex[1], "excess_hi": ex[2],
            "diff_best": d[0], "diff_best_ci": d[1],
            "ret_half": mean_ci([ratio(r, 0.5) for r in rs])[0],
            "ret_double": mean_ci([ratio(r, 2.0) for r in rs])[0],
            "outcomes": outcomes, "rows": rs,
        })  # fmt: skip
    out.sort(key=lambda s: -s["return"])
    for key in ("return", "ret_half", "ret_double"):
        for i, s in enumerate(sorted(out, key=lambda s, k=key: -s[k])):
            s[f"rank_{key}"] = i + 1
    return out


def _pm(m: float, h: float, scale: float = 1.0, fmt: str = ".3f") -> str:
    if not math.isfinite(m):
        return "-"
    if not math.isfinite(h):
        return f"{scale * m:{fmt}}"
    return f"{scale * m:{fmt}} ± {scale * h:{fmt.lstrip('+')}}"


def _interval(m: float, lo: float, hi: float) -> str:
    if not math.isfinite(m):
        return "-"
    return f"{m:+.3f} [{lo:+.3f}, {hi:+.3f}]"


def describe_schedule(r: Mapping[str, Any]) -> str:
    if r["family"] == "constant":
        return "θ = 0"
    if r["family"] == "learned":  # a closed-loop policy: no schedule parameters to show
        return f"closed-loop policy, training seed {r.get('train_seed', '?')}"
    w = r.get("waveform", "")
    return (f"{w}, ω = {_f(r, 'omega'):.4g} rad/s, A = {_f(r, 'amplitude_deg'):.3g}°, "
            f"bias = {_f(r, 'bias_deg'):.3g}°")  # fmt: skip


def markdown(summary: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]) -> str:
    lines = [
        "| rank | policy | family | schedule | return ± 95% CI | mean velocity (mm/s) | "
        "charged power (mW) | frontier excess [95% CI] | vs tuned best (paired) ± 95% CI | "
        "outcomes |",
        "|" + "---|" * 10,
    ]
    for s in summary:
        r0 = s["rows"][0]
        oc = ", ".join(f"{k} {v}" for k, v in sorted(s["outcomes"].items()))
        vs = "-" if s["policy"] == meta.get("best") else _pm(s["diff_best"], s["diff_best_ci"],
                                                              fmt="+.3f")  # fmt: skip
        lines.append(
            f"| {s['rank_return']} | `{s['policy']}` | {s['family']} | {describe_schedule(r0)} | "
            f"{_pm(s['return'], s['return_ci'])} | {1e3 * s['mean_velocity']:.2f} | "
            f"{1e3 * s['power']:.1f} | {_interval(s['excess'], s['excess_lo'], s['excess_hi'])} | "
            f"{vs} | {oc} |"
        )
    return "\n".join(lines) + "\n"


def ranking_table(summary: Sequence[Mapping[str, Any]]) -> str:
    lines = ["| policy | return at P0/2 (rank) | at P0 (rank) | at 2 P0 (rank) |",
             "|---|---|---|---|"]
    for s in sorted(summary, key=lambda s: s["rank_return"]):
        lines.append(
            f"| `{s['policy']}` | {s['ret_half']:.3f} ({s['rank_ret_half']}) | "
            f"{s['return']:.3f} ({s['rank_return']}) | {s['ret_double']:.3f} "
            f"({s['rank_ret_double']}) |"
        )
    return "\n".join(lines) + "\n"


def learned_aggregates(rows: Sequence[Mapping[str, Any]], best: str = "tuned_best",
                       min_seeds: int = 2) -> list[dict[str, Any]]:  # fmt: skip
    """One dict per learned method with at least ``min_seeds`` training seeds (its policies are
    named ``<method>_s<seed>``): the IQM over seeds x packings with its stratified bootstrap
    interval, the mean, and the paired difference of the per-packing seed mean to ``best``."""
    groups = group(rows)
    methods: dict[str, dict[int, dict[int, float]]] = {}
    for name, rs in groups.items():
        m = re.fullmatch(r"(.+)_s(\d+)", name)
        if rs[0]["family"] == "learned" and m:
            methods.setdefault(m.group(1), {})[int(m.group(2))] = per_packing(
                rs, lambda r: _f(r, "return"))  # fmt: skip
    ref = per_packing(groups[best], lambda r: _f(r, "return")) if best in groups else {}
    out = []
    for method, by_seed in sorted(methods.items()):
        if len(by_seed) < min_seeds:
            continue
        point, lo, hi = stratified_iqm_ci({k: list(v.values()) for k, v in by_seed.items()})
        packs = sorted(set.intersection(*(set(v) for v in by_seed.values())))
        seed_mean = {p: float(np.mean([v[p] for v in by_seed.values()])) for p in packs}
        d = paired(seed_mean, ref) if ref else (math.nan,) * 3
        out.append({"method": method, "seeds": sorted(by_seed), "n_packings": len(packs),
                    "iqm": point, "iqm_lo": lo, "iqm_hi": hi,
                    "mean": float(np.mean([x for v in by_seed.values() for x in v.values()])),
                    "diff_best": d[0], "diff_best_ci": d[1]})  # fmt: skip
    return out


def learned_table(aggregates: Sequence[Mapping[str, Any]]) -> str:
    lines = ["| method | training seeds | IQM [95% stratified bootstrap] | mean | "
             "seed mean vs tuned best (paired) ± 95% CI |", "|---|---|---|---|---|"]  # fmt: skip
    for a in aggregates:
        lines.append(
            f"| `{a['method']}` | {', '.join(str(k) for k in a['seeds'])} | {a['iqm']:.3f} "
            f"[{a['iqm_lo']:.3f}, {a['iqm_hi']:.3f}] | {a['mean']:.3f} | "
            f"{_pm(a['diff_best'], a['diff_best_ci'], fmt='+.3f')} |"
        )
    return "\n".join(lines) + "\n"


def write_figure(summary: Sequence[Mapping[str, Any]], path: str | os.PathLike[str]) -> Path:
    """Mean return (= progress per energy) against mean velocity, with 95% intervals: the
    sinusoids as a line over omega, the push and the schedules as points."""
    from ..common.figures import figure

    fig = figure(figsize=(6.4, 4.2), dpi=120)
    ax = fig.subplots()
    sins = sorted((s for s in summary if s["family"] == "sinusoid"),
                  key=lambda s: _f(s["rows"][0], "omega"))  # fmt: skip
    if sins:
        ax.errorbar([1e3 * s["mean_velocity"] for s in sins], [s["return"] for s in sins],
                    yerr=[s["return_ci"] for s in sins], fmt="o-", color="tab:blue", ms=4,
                    capsize=2, label="paper's sinusoid (ω = 40 ... 500 rad/s)")  # fmt: skip
        for s in sins:
            ax.annotate(f"{_f(s['rows'][0], 'omega'):g}", (1e3 * s["mean_velocity"], s["return"]),
                        fontsize=6, xytext=(3, -8), textcoords="offset points")  # fmt: skip
    colours = {"constant": "tab:gray", "schedule": "tab:green", "learned": "tab:red"}
    for s in summary:
        if s["family"] == "sinusoid":
            continue
        mark = "*" if s["policy"] == "tuned_best" else "s"
        ax.errorbar([1e3 * s["mean_velocity"]], [s["return"]], yerr=[s["return_ci"]], fmt=mark,
                    color=colours.get(s["family"], "k"), ms=9 if mark == "*" else 5, capsize=2,
                    label=s["policy"])  # fmt: skip
    ax.set_xlabel("mean velocity (mm/s)")
    ax.set_ylabel("return = F0 Δx / (W+ + P0 T)")
    ax.set_title("GranularIntruder-v1, 16 held-out packings (small preset)", fontsize=9)
    ax.legend(fontsize=6, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(p) as tmp:
        fig.savefig(tmp, format=p.suffix.lstrip(".") or "png")
    return p


#: The columns the report reads from each episode row.
REPORT_FIELDS = ("policy", "family", "train_seed", "packing", "return", "mean_velocity",
                 "progress_per_energy", "outcome", "net_progress", "episode_time",
                 "total_positive_work", "resting_power", "F0")  # fmt: skip
_EPISODES = re.compile(r"; (\d+) episodes\.")
_POLICY_ROW = re.compile(r"^\| \d+ \| `", re.MULTILINE)


def refuse_smaller_report(out: Path, n_episodes: int, n_policies: int) -> None:
    """Refuse (:class:`~agents.common.outputs.ReplaceError`) to replace the tables of ``out`` by
    tables of fewer episodes or fewer policies (checked before the figure is drawn)."""
    if not out.is_file():
        return
    text = out.read_text()
    start, end = text.find("<!-- tables"), text.find("<!-- /tables -->")
    block = text[start:end] if 0 <= start < end else ""
    m = _EPISODES.search(block)
    old_episodes = int(m.group(1)) if m else 0
    old_policies = len(_POLICY_ROW.findall(block))  # the summary's rows: | rank | `policy` |
    if n_episodes < old_episodes or n_policies < old_policies:
        raise ReplaceError(
            f"{out}: its tables hold {old_episodes} episodes of {old_policies} policies; the "
            f"report would hold {n_episodes} of {n_policies}; refusing (its figure would lose "
            "points too): give another --out for a partial report"
        )


def write_report(csv_path: str | os.PathLike[str], out: str | os.PathLike[str],
                 tune_dir: str | os.PathLike[str] | None = None) -> str:  # fmt: skip
    """The tables of docs/leaderboard.md between its ``<!-- tables -->`` markers (the rest of
    the file, the prose, is kept); returns the generated block."""
    if not Path(csv_path).is_file():
        raise FileNotFoundError(f"--csv {csv_path}: no such file")
    rows = read_rows(csv_path)
    if not rows:
        raise ValueError(f"--csv {csv_path}: no episode rows")
    missing = [k for k in REPORT_FIELDS if k not in rows[0]]
    if missing:
        raise ValueError(f"--csv {csv_path}: not a leaderboard episodes file (no column "
                         f"{', '.join(missing)})")  # fmt: skip
    try:
        summary = summary_table(rows)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"--csv {csv_path}: a value that is not a number ({exc})") from None
    refuse_smaller_report(Path(out), len(rows), len(summary))
    best = next((s for s in summary if s["policy"] == "tuned_best"), None)
    sins = [s for s in summary if s["family"] == "sinusoid"]
    top_sin = max(sins, key=lambda s: s["return"]) if sins else None
    block = ["<!-- tables: generated by `python -m agents.rl.leaderboard report` -->", ""]
    packs = sorted({int(r["packing"]) for r in rows})
    block.append(f"Held-out packings {packs[0]}-{packs[-1]} ({len(packs)}); "
                 f"P0 = {1e3 * _f(rows[0], 'resting_power'):.2f} mW; "
                 f"{len(rows)} episodes.")  # fmt: skip
    block.append("")
    block.append(markdown(summary, {"best": "tuned_best"}))
    fig = write_figure(summary, Path(out).parent / "figures" / "leaderboard.png")
    block.append(f"![return against mean velocity](figures/{fig.name})")
    block.append("")
    if best is not None and top_sin is not None:
        d = paired(per_packing(best["rows"], lambda r: _f(r, "return")),
                   per_packing(top_sin["rows"], lambda r: _f(r, "return")))  # fmt: skip
        block.append(
            f"**Tuned best vs the best sinusoid** (`{top_sin['policy']}`, by return): "
            f"{d[0]:+.3f} ± {d[1]:.3f} (paired 95% t interval over {d[2]} packings), i.e. "
            f"{best['return']:.3f} against {top_sin['return']:.3f}."
        )
        block.append("")
    aggregates = learned_aggregates(rows)
    if aggregates:
        block.append("Learned methods over their training seeds (IQM over seeds x packings; the "
                     "paired difference is of each packing's mean over the seeds):")  # fmt: skip
        block.append("")
        block.append(learned_table(aggregates))
    block.append("Ranking by mean return when the resting cost is halved or doubled "
                 "(each episode's ratio recomputed from its W+ and T):")  # fmt: skip
    block.append("")
    block.append(ranking_table(summary))
    if tune_dir is not None and (Path(tune_dir) / "trials.csv").exists():
        trials = read_rows(Path(tune_dir) / "trials.csv")
        n = len({r["trial"] for r in trials})
        bj = Path(tune_dir) / "best.json"
        extra = ""
        if bj.exists():
            b = json.loads(bj.read_text())
            extra = f"; best trial {b['number']}, mean training return {b['value']:.3f}"
        block.append(f"Search: {n} trials on training packings "
                     f"{sorted({int(r['packing']) for r in trials})}{extra}.")  # fmt: skip
        block.append("")
    block.append("<!-- /tables -->")
    text = "\n".join(block) + "\n"
    p = Path(out)
    old = p.read_text() if p.exists() else "<!-- tables -->\n<!-- /tables -->\n"
    start = old.find("<!-- tables")
    end = old.find("<!-- /tables -->")
    if start < 0 or end < 0:
        new = old.rstrip("\n") + "\n\n" + text
    else:
        new = old[:start] + text + old[end + len("<!-- /tables -->\n"):]
    write_text_atomic(p, new)
    return text


__all__ = [
    "frontier_excess", "iqm", "learned_aggregates", "paired", "ratio", "refuse_smaller_report",
    "stratified_iqm_ci", "summary_table", "write_report",
]  # fmt: skip
