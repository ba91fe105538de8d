"""The PPO study's rows and statistics: rows read from :mod:`agents.rl.ppo_study`'s CSV, the
baselines' groups and summaries, the time-sharing frontier of the baselines (see
:mod:`agents.rl.ppo_report` for the method) and the PPO runs' checkpoints."""

from __future__ import annotations

import csv
import functools
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from dem_core.measurement.minimum_model import natural_frequency
from undulate_env.task import TaskSpec

from ..common.stats import mean_ci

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


