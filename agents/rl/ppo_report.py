"""Tables and figures of the PPO study from the rows of :mod:`agents.rl.ppo_study`.

    python -m agents.rl.ppo_report --csv runs/ppo_study/eval.csv --runs runs/ppo_study \
        --rec runs/ppo_study/rec --docs docs

Statistics: a policy's value is the mean over held-out packings with a t-based 95% confidence
interval (n = packings); a PPO configuration's value is the mean of its training seeds' means with
a t interval over seeds (n = seeds). "Beyond the frontier" is tested against the *time-sharing
frontier* of the baselines: switching between two schedules (fractions lambda, 1 - lambda) gives
the velocity lambda v1 + (1 - lambda) v2 at the dissipated power lambda P1 + (1 - lambda) P2, so
the lower convex hull of the baselines' (v, P) points is the least power reachable at each
velocity by mixing them, and progress per energy there is F0 v / P. A policy is beyond the
frontier when its progress per energy exceeds the frontier's at its own velocity; the excess gets
a 95% interval from a paired bootstrap over packings (every policy resampled on the same packings).
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import math
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dem_core.measurement.minimum_model import natural_frequency
from undulate_env.task import TaskSpec

from ..common.figures import subplots
from ..common.stats import mean_ci
from .ppo_study import read_rows

#: omega_0 of the study's system (rad/s, the paper's resonance estimate; the small preset's
#: intruder and grains are the paper's).
OMEGA_0 = natural_frequency("small").omega_0


@functools.cache
def control_interval() -> float:
    """The study's control interval (s): the default task's frame_skip x time step."""
    return float(TaskSpec().control_interval)
BASELINES = ("constant", "sinusoid")


# ------------------------------------------------------------------------------ rows
def load_rows(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    out = []
    for r in rows:
        d: dict[str, Any] = dict(r)
        for k in ("F0", "omega", "mean_velocity", "progress_per_energy", "net_progress",
                  "total_dissipated_energy", "transit_time", "episode_return",
                  "spectral_peak_omega", "mean_abs_sin_theta", "mean_drive_omega"):  # fmt: skip
            d[k] = float(r[k]) if r.get(k) not in (None, "") else float("nan")
        for k in ("packing", "train_seed", "checkpoint", "elapsed_steps"):
            d[k] = int(float(r[k])) if r.get(k) not in (None, "") else None
        d["deterministic"] = str(r.get("deterministic")) == "True"
        d["basal_rule"] = r.get("basal_rule") or "coulomb"
        out.append(d)
    return out


def select(rows: Sequence[Mapping[str, Any]], **eq: Any) -> list[Mapping[str, Any]]:
    return [r for r in rows if all(r.get(k) == v for k, v in eq.items())]


def by_packing(rows: Sequence[Mapping[str, Any]], key: str) -> dict[int, float]:
    return {int(r["packing"]): float(r[key]) for r in rows}


def power(r: Mapping[str, Any]) -> float:
    """Mean dissipated power of an episode, W."""
    t = float(r["elapsed_steps"] or 0) * control_interval()
    return float(r["total_dissipated_energy"]) / t if t > 0 else float("nan")


def baseline_groups(rows, rule: str) -> list[dict[str, Any]]:
    """One entry per baseline (constant push, each sinusoid omega) under ``rule``."""
    out = []
    keys = sorted({(r["policy"], r["omega"]) for r in rows
                   if r["policy"] in BASELINES and r["basal_rule"] == rule},
                  key=lambda k: (k[0] != "constant", k[1]))  # fmt: skip
    for policy, omega in keys:
        rs = [r for r in rows if r["policy"] == policy and r["omega"] == omega
              and r["basal_rule"] == rule]  # fmt: skip
        name = "constant push" if policy == "constant" else f"ω = {omega:g}"
        out.append({"policy": policy, "omega": omega, "rows": rs, "label": name})
    return out


def summary(rs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    s: dict[str, Any] = {}
    for k in ("mean_velocity", "progress_per_energy", "episode_return", "spectral_peak_omega",
              "mean_abs_sin_theta", "total_dissipated_energy"):  # fmt: skip
        s[k] = mean_ci([float(r[k]) for r in rs])
    s["power"] = mean_ci([power(r) for r in rs])
    s["efficiency"] = ratio_of_means(rs)
    s["outcomes"] = {o: sum(r["outcome"] == o for r in rs)
                     for o in ("reached_target", "jammed", "time_cap")}  # fmt: skip
    return s


def ratio_of_means(rs: Sequence[Mapping[str, Any]], n_boot: int = 2000,
                   seed: int = 0) -> tuple[float, float, float]:  # fmt: skip
    """F0 <v> / <P> = F0 <dx> / <E_diss> over the episodes (the efficiency of the pooled
    episodes, the quantity the time-sharing frontier is made of), with a 95% percentile
    bootstrap interval over episodes: (value, low, high)."""
    if not rs:
        return float("nan"), float("nan"), float("nan")
    F0 = float(rs[0]["F0"])
    v = np.array([float(r["mean_velocity"]) for r in rs])
    p = np.array([power(r) for r in rs])
    point = F0 * v.mean() / p.mean()
    if len(rs) < 2:
        return float(point), float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(rs), size=(n_boot, len(rs)))
    boot = F0 * v[idx].mean(axis=1) / p[idx].mean(axis=1)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return float(point), float(lo), float(hi)


# ------------------------------------------------------------------------------ frontier
def lower_hull(points: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """Lower convex hull of (v, P) points, from the least-power point towards higher v."""
    pts = sorted(set((float(v), float(p)) for v, p in points if math.isfinite(v) and
                     math.isfinite(p)))  # fmt: skip
    if not pts:
        return []
    i0 = min(range(len(pts)), key=lambda i: (pts[i][1], -pts[i][0]))
    pts = [p for p in pts if p[0] >= pts[i0][0]]
    hull: list[tuple[float, float]] = []
    for p in pts:
        while len(hull) >= 2:
            (x1, y1), (x2, y2) = hull[-2], hull[-1]
            if (x2 - x1) * (p[1] - y1) - (y2 - y1) * (p[0] - x1) <= 0:
                hull.pop()
            else:
                break
        hull.append(p)
    # keep the part where more velocity costs more power (the efficient branch)
    out = [hull[0]]
    for p in hull[1:]:
        if p[1] >= out[-1][1]:
            out.append(p)
    return out


def frontier_ppe(hull: Sequence[tuple[float, float]], v: float, F0: float) -> float:
    """Progress per energy F0 v / P of the time-sharing frontier at velocity v.

    Below the slowest hull point: that point's own value (a slower policy must beat the most
    efficient baseline); above the fastest: the fastest point's (it must be faster at no lower
    efficiency)."""
    if not hull:
        return float("nan")
    if v <= hull[0][0]:
        return F0 * hull[0][0] / hull[0][1]
    if v >= hull[-1][0]:
        return F0 * hull[-1][0] / hull[-1][1]
    for (v1, p1), (v2, p2) in zip(hull[:-1], hull[1:], strict=True):
        if v1 <= v <= v2:
            p = p1 + (p2 - p1) * (v - v1) / (v2 - v1)
            return F0 * v / p
    return float("nan")


def excess_over_frontier(
    baselines: Sequence[Mapping[str, Any]],
    policy_rows: Sequence[Mapping[str, Any]],
    F0: float,
    n_boot: int = 2000,
    seed: int = 0,
) -> dict[str, float]:
    """Progress per energy of a policy minus the frontier's at its velocity: point value and a
    95% paired bootstrap interval over the packings that every policy has."""
    packs = sorted(set.intersection(*[{int(r["packing"]) for r in b["rows"]} for b in baselines],
                                    {int(r["packing"]) for r in policy_rows}))  # fmt: skip
    if not packs:
        return {"excess": float("nan"), "lo": float("nan"), "hi": float("nan"), "n": 0}
    bv = [by_packing(b["rows"], "mean_velocity") for b in baselines]
    bp = [{int(r["packing"]): power(r) for r in b["rows"]} for b in baselines]
    pv = by_packing(policy_rows, "mean_velocity")
    pp = {int(r["packing"]): power(r) for r in policy_rows}

    def stat(idx: Sequence[int]) -> float:
        hull = lower_hull([(np.mean([v[i] for i in idx]), np.mean([p[i] for i in idx]))
                           for v, p in zip(bv, bp, strict=True)])  # fmt: skip
        v = float(np.mean([pv[i] for i in idx]))
        eff = F0 * v / float(np.mean([pp[i] for i in idx]))
        return eff - frontier_ppe(hull, v, F0)

    point = stat(packs)
    rng = np.random.default_rng(seed)
    boot = [stat(list(rng.choice(packs, size=len(packs)))) for _ in range(n_boot)]
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return {"excess": point, "lo": float(lo), "hi": float(hi), "n": len(packs)}


def dominated_by(baselines, s: Mapping[str, Any]) -> list[str]:
    """Baselines faster *and* more efficient (F0 <Δx> / <E>) than ``s``."""
    out = []
    for b in baselines:
        bs = summary(b["rows"])
        if (bs["mean_velocity"][0] > s["mean_velocity"][0]
                and bs["efficiency"][0] > s["efficiency"][0]):  # fmt: skip
            out.append(b["label"])
    return out


# ------------------------------------------------------------------------------ PPO
def ppo_labels(rows) -> list[str]:
    return sorted({r["policy"] for r in rows if r["policy"] not in BASELINES})


def ppo_runs(rows, label: str) -> dict[int, dict[str, Any]]:
    """train_seed -> {checkpoints: sorted, final: t, rule, F0}."""
    out: dict[int, dict[str, Any]] = {}
    for r in rows:
        if r["policy"] != label:
            continue
        d = out.setdefault(r["train_seed"], {"checkpoints": set(), "rule": r["basal_rule"],
                                            "F0": r["F0"]})  # fmt: skip
        d["checkpoints"].add(r["checkpoint"])
    for d in out.values():
        d["checkpoints"] = sorted(d["checkpoints"])
        d["final"] = d["checkpoints"][-1]
        d["initial"] = d["checkpoints"][0]
    return out


def paired_diff(a: Sequence[Mapping[str, Any]], b: Sequence[Mapping[str, Any]], key: str):
    """Mean of a - b over the packings both have, with a t 95% interval (n packings)."""
    da, db = by_packing(a, key), by_packing(b, key)
    common = sorted(set(da) & set(db))
    return mean_ci([da[p] - db[p] for p in common])


# ------------------------------------------------------------------------------ figures
def _err(ax, s, color, marker, label, ms=6, alpha=1.0, zorder=3, **kw):
    v, dv, _ = s["mean_velocity"]
    e, lo, hi = s["efficiency"]
    yerr = None if math.isnan(lo) else [[e - lo], [hi - e]]
    ax.errorbar(1e3 * v, e, xerr=None if math.isnan(dv) else 1e3 * dv, yerr=yerr, fmt=marker,
                color=color, ms=ms, capsize=2, label=label, alpha=alpha, zorder=zorder,
                lw=0.8, **kw)  # fmt: skip


PPO_STYLE = {"ppo_angle": ("C3", "s"), "ppo_frequency": ("C2", "D"), "ppo_stop": ("C4", "^"),
             "ppo_frequency_long": ("C1", "D")}
#: Labels that continue another's seed (same seed and config, more steps): not a configuration
#: of their own in the learning tables; drawn as a continuation of that seed's curve.
CONTINUES = {"ppo_frequency_long": "ppo_frequency"}


def pareto_figure(rows, rule: str, path: Path, labels: Sequence[str]) -> dict[str, Any]:
    """Mean velocity vs progress per energy: baselines, frontier, PPO seeds (final; the initial
    policies faint). Returns the frontier hull."""
    bases = baseline_groups(rows, rule)
    if not bases:
        return {}
    F0 = float(bases[0]["rows"][0]["F0"])
    fig, ax = subplots(figsize=(8.5, 6))
    sums = [summary(b["rows"]) for b in bases]
    hull = lower_hull([(s["mean_velocity"][0], s["power"][0]) for s in sums])
    if len(hull) >= 1:
        vs = np.linspace(hull[0][0], hull[-1][0], 200)
        ax.plot(1e3 * vs, [frontier_ppe(hull, v, F0) for v in vs], "-", color="0.6", lw=1,
                label="time-sharing frontier of the baselines", zorder=1)  # fmt: skip
    sins = [(b, s) for b, s in zip(bases, sums, strict=True) if b["policy"] == "sinusoid"]
    ax.plot([1e3 * s["mean_velocity"][0] for _, s in sins],
            [s["efficiency"][0] for _, s in sins], ":", color="C0", lw=0.8)  # fmt: skip
    for b, s in zip(bases, sums, strict=True):
        if b["policy"] == "constant":
            _err(ax, s, "k", "*", "constant push F = F0 i", ms=11)
        else:
            _err(ax, s, "C0", "o", None, ms=5)
            ax.annotate(f"{b['omega']:g}", (1e3 * s["mean_velocity"][0],
                        s["efficiency"][0]), textcoords="offset points", xytext=(4, 4),
                        fontsize=7, color="C0")  # fmt: skip
    ax.plot([], [], "o", color="C0", label="sinusoid (label: ω, rad/s)")
    for label in labels:
        color, marker = PPO_STYLE.get(label, ("C5", "P"))
        runs = ppo_runs(rows, label)
        for k, (seed, d) in enumerate(sorted(runs.items())):
            if d["rule"] != rule:
                continue
            for det, mk, fill in ((True, marker, True), (False, marker, False)):
                fin = select(rows, policy=label, train_seed=seed, checkpoint=d["final"],
                             deterministic=det)  # fmt: skip
                if len(fin) < 2:
                    continue
                s = summary(fin)
                name = f"{label} final, {'deterministic' if det else 'stochastic'}"
                _err(ax, s, color, mk, name if k == 0 else None, ms=7, zorder=4,
                     mfc=color if fill else "white")
            for det in (True, False):
                ini = select(rows, policy=label, train_seed=seed, checkpoint=d["initial"],
                             deterministic=det)  # fmt: skip
                if len(ini) < 2 or label in CONTINUES:
                    continue
                s = summary(ini)
                kind = "deterministic" if det else "stochastic"
                ax.plot(1e3 * s["mean_velocity"][0], s["efficiency"][0], marker,
                        color=color, alpha=0.35, ms=6, mfc=color if det else "white",
                        label=f"{label} untrained ({kind})" if k == 0 else None)  # fmt: skip
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("mean velocity (mm/s)")
    ax.set_ylabel("progress per dissipated energy F0 <Δx> / <E_diss>")
    n = len(bases[0]["rows"])
    ax.set_title(f"Small preset (reduced 120 × 80 mm domain), basal rule {rule}, F0 = {F0:g} N: "
                 f"{n} held-out packings, 0.5 s episodes; 95% CIs", fontsize=9)  # fmt: skip
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, which="both", alpha=0.2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    return {"hull": hull, "F0": F0}


def learning_figure(rows, run_dirs: Mapping[tuple[str, int], Path], path: Path,
                    labels: Sequence[str]) -> None:  # fmt: skip
    """Row 1: held-out return at the checkpoints (deterministic, mean and 95% CI over packings;
    hollow: stochastic). Row 2: training episodes (stochastic, running mean of 16) and the
    policy's std (SB3's train/std)."""
    fig, axes = subplots(2, len(labels), figsize=(4.6 * len(labels), 7), squeeze=False)
    for j, label in enumerate(labels):
        ax, ax2 = axes[0, j], axes[1, j]
        runs = ppo_runs(rows, label)
        rule = next(iter(runs.values()))["rule"] if runs else "coulomb"
        groups = baseline_groups(rows, rule)
        sins = [b for b in groups if b["policy"] == "sinusoid"]
        best = max(sins, key=lambda b: summary(b["rows"])["episode_return"][0]) if sins else None
        for b in groups:
            if b["policy"] == "constant" or b is best or b["omega"] == OMEGA_0:
                s = summary(b["rows"])
                ax.axhline(s["episode_return"][0], ls="--", lw=0.8,
                           color="k" if b["policy"] == "constant" else "0.5")  # fmt: skip
                name = b["label"] + (" (best sinusoid return)" if b is best else "")
                ax.annotate(name, (0, s["episode_return"][0]), fontsize=7,
                            xytext=(2, 2), textcoords="offset points")  # fmt: skip
        for k, (seed, d) in enumerate(sorted(runs.items())):
            c = f"C{k}"
            ts, ms, cs = [], [], []
            for t in d["checkpoints"]:
                rs = select(rows, policy=label, train_seed=seed, checkpoint=t, deterministic=True)
                if rs:
                    m, h, _ = mean_ci([r["episode_return"] for r in rs])
                    ts.append(t)
                    ms.append(m)
                    cs.append(0 if math.isnan(h) else h)
            ax.errorbar(ts, ms, yerr=cs, fmt="o-", color=c, capsize=3, ms=4,
                        label=f"seed {seed}, deterministic")  # fmt: skip
            for cont in [c2 for c2, parent in CONTINUES.items() if parent == label]:
                dc = ppo_runs(rows, cont).get(seed)
                if dc is None:
                    continue
                pts = [(ts[-1], ms[-1], 0.0)] if ts else []
                for t in dc["checkpoints"]:
                    rs = select(rows, policy=cont, train_seed=seed, checkpoint=t,
                                deterministic=True)  # fmt: skip
                    if rs:
                        m, h, _ = mean_ci([r["episode_return"] for r in rs])
                        pts.append((t, m, 0 if math.isnan(h) else h))
                if len(pts) > 1:
                    tt, mm, hh = zip(*pts, strict=True)
                    ax.errorbar(tt, mm, yerr=hh, fmt="o--", color=c, capsize=3, ms=4, mfc="white",
                                label=f"seed {seed}, same run continued ({cont})")  # fmt: skip
                    for t in dc["checkpoints"]:
                        rs = select(rows, policy=cont, train_seed=seed, checkpoint=t,
                                    deterministic=False)  # fmt: skip
                        if rs:
                            m, h, _ = mean_ci([r["episode_return"] for r in rs])
                            ax.errorbar([t], [m], yerr=[0 if math.isnan(h) else h], fmt="o",
                                        mfc="white", color=c, capsize=3, ms=6)  # fmt: skip
                longrun = run_dirs.get((cont, seed))
                eps = read_rows(longrun / "episodes.csv") if longrun is not None else []
                if eps:
                    t = np.array([float(e["timesteps"]) for e in eps])
                    r = np.array([float(e["episode_return"]) for e in eps])
                    w = min(16, len(r))
                    sm = np.convolve(r, np.ones(w) / w, mode="valid")
                    ax2.plot(t[w - 1:], sm, "--", color=c, lw=0.8,
                             label=f"seed {seed}, {cont} (49k steps)")  # fmt: skip
            for t in d["checkpoints"]:
                rs = select(rows, policy=label, train_seed=seed, checkpoint=t, deterministic=False)
                if rs:
                    m, h, _ = mean_ci([r["episode_return"] for r in rs])
                    ax.errorbar([t], [m], yerr=[0 if math.isnan(h) else h], fmt="o", mfc="white",
                                color=c, capsize=3, ms=6,
                                label=f"seed {seed}, stochastic" if t == d["initial"] else None)
            run = run_dirs.get((label, seed))
            if run is not None:
                eps = read_rows(run / "episodes.csv")
                if eps:
                    t = np.array([float(e["timesteps"]) for e in eps])
                    r = np.array([float(e["episode_return"]) for e in eps])
                    w = min(16, len(r))
                    sm = np.convolve(r, np.ones(w) / w, mode="valid")
                    ax2.plot(t, r, ".", ms=2, alpha=0.25, color=c)
                    ax2.plot(t[w - 1:], sm, color=c, label=f"seed {seed}")
                prog = read_rows(run / "tb" / "progress.csv")
                pts = [(float(p["time/total_timesteps"]), float(p["train/std"])) for p in prog
                       if p.get("train/std")]  # fmt: skip
                if pts:
                    ax3 = ax2.twinx() if k == 0 else ax3  # noqa: F821
                    ax3.plot(*zip(*pts, strict=True), ":", color=c)
                    ax3.set_ylabel("policy std (dotted)", fontsize=8)
        ax.set_title(f"{label}: held-out return ({rule})", fontsize=9)
        ax.set_xlabel("env steps")
        ax.set_ylabel("episode return (lagrangian reward)")
        ax.legend(fontsize=5, ncol=2, loc="lower right", framealpha=0.6)
        ax2.set_title("training episodes (stochastic policy, 8 training packings)", fontsize=9)
        ax2.set_xlabel("env steps")
        ax2.set_ylabel("episode return")
        ax2.legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def _npz(path: Path) -> dict[str, np.ndarray] | None:
    if not path.exists():
        return None
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def power_spectrum(sig: np.ndarray, dt: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mean power spectrum over rows sampled every ``dt`` (default: the control interval), NaN
    tails dropped to the shortest row."""
    dt = control_interval() if dt is None else dt
    n = min(int(np.sum(~np.isnan(r))) for r in sig)
    s = np.array([r[:n] - np.nanmean(r[:n]) for r in sig])
    p = (np.abs(np.fft.rfft(s, axis=1)) ** 2).mean(axis=0)
    w = 2 * math.pi * np.fft.rfftfreq(n, dt)
    total = p[1:].sum()
    return w[1:], p[1:] / total if total > 0 else p[1:]


def learned_figure(rec: Path, path: Path, finals: Mapping[str, tuple[int, int]],
                   rule: str = "coulomb", packing_row: int = 0) -> dict[str, Any]:  # fmt: skip
    """The agents' force direction over an episode beside the sinusoids (one packing), the power
    spectra of sin(theta) (all packings) and the intruder's lateral position (the walls)."""
    fig, axes = subplots(2, 2, figsize=(12, 8))
    t = None
    stats: dict[str, Any] = {}
    ax_t, ax_a, ax_s, ax_y = axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]
    curves = []
    for w in (100.0, 144.0, 300.0):
        d = _npz(rec / f"sinusoid_{w:g}_{rule}.npz")
        if d is not None:
            curves.append((f"sinusoid ω = {w:g}", d, "0.5", "-"))
    d = _npz(rec / f"constant_0_{rule}.npz")
    if d is not None:
        curves.append(("constant push", d, "k", "-"))
    for label, (seed, t_fin) in finals.items():
        color, _ = PPO_STYLE.get(label, ("C5", "P"))
        for kind, ls in (("det", "-"), ("stoch", ":")):
            d = _npz(rec / f"{label}_seed{seed}_{t_fin}_{kind}.npz")
            if d is not None:
                curves.append((f"{label} seed {seed} ({kind})", d, color, ls))
    for name, d, color, ls in curves:
        sin_t = d["fy"] / np.sqrt(d["fx"] ** 2 + d["fy"] ** 2)
        n = sin_t.shape[1]
        t = 2.0 * np.arange(1, n + 1)  # ms
        show = slice(0, min(n, 100))
        if "sinusoid" in name or "constant" in name:
            ax_t.plot(t[show], sin_t[packing_row, show], ls, color=color, lw=0.8, alpha=0.6,
                      label=name)  # fmt: skip
        else:
            ax_t.plot(t[show], sin_t[packing_row, show], ls, color=color, lw=1.2, label=name)
            ax_a.plot(t[show], d["action"][packing_row, show], ls, color=color, lw=1.0, label=name)
        w, p = power_spectrum(sin_t)
        if "constant" not in name:
            ax_s.loglog(w, p + 1e-9, ls, color=color, lw=1.0 if "ppo" in name else 0.7,
                        alpha=1.0 if "ppo" in name else 0.6, label=name)  # fmt: skip
        y = d["y"] if "y" in d else None
        if y is not None:
            ax_y.plot(t, 1e3 * np.nanmax(np.abs(y), axis=0), ls, color=color, lw=1, label=name)
        centroid = float(np.sum(w * p) / np.sum(p)) if np.sum(p) > 0 else float("nan")
        stats[name] = {
            "spectral_peak_omega": float(w[int(np.argmax(p))]),
            "spectral_centroid_omega": centroid,
            "mean_abs_sin_theta": float(np.nanmean(np.abs(sin_t))),
            "max_abs_y_mm": None if y is None else float(1e3 * np.nanmax(np.abs(y))),
            "final_x_mm": float(1e3 * np.nanmean([r[~np.isnan(r)][-1] for r in d["x"]])),
        }
    ax_t.set_title(f"force direction sin θ = F_y / F0, first 0.2 s (held-out packing row "
                   f"{packing_row})", fontsize=9)  # fmt: skip
    ax_t.set_xlabel("t (ms)")
    ax_t.legend(fontsize=6, ncol=2)
    ax_a.set_title("PPO action a (angle: θ = a π/2; frequency: log ω)", fontsize=9)
    ax_a.set_xlabel("t (ms)")
    ax_a.legend(fontsize=6)
    ax_s.axvline(OMEGA_0, color="r", lw=0.8, ls="--")
    ax_s.annotate(f"ω0 ≈ {OMEGA_0:.0f} rad/s", (OMEGA_0, 1e-4), fontsize=7, color="r")
    ax_s.set_title("power spectrum of sin θ (mean over held-out packings)", fontsize=9)
    ax_s.set_xlabel("ω (rad/s)")
    ax_s.legend(fontsize=6)
    # the walls: y = ±40 mm, the intruder (radius 8 mm) touches them at |y| = 32 mm
    ax_y.axhline(32.0, color="r", ls="--", lw=0.8)
    ax_y.annotate("intruder touches a side wall", (5, 32.5), fontsize=7, color="r")
    ax_y.set_title("largest |y| of the intruder over the held-out packings", fontsize=9)
    ax_y.set_xlabel("t (ms)")
    ax_y.set_ylabel("max |y| (mm)")
    ax_y.legend(fontsize=6)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return stats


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
    from ..common.outputs import ReplaceError

    try:
        res = report(csvs[0] if len(csvs) == 1 else csvs, Path(a.runs) if a.runs else None,
                     Path(a.rec) if a.rec else None, Path(a.docs),
                     Path(a.paused_log) if a.paused_log else None)  # fmt: skip
    except ReplaceError as exc:
        print(f"ppo_report: {exc}", file=sys.stderr)
        return 2
    for k, v in res["tables"].items():
        print(f"## {k}\n{v}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
