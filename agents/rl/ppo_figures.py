"""The PPO study's figures: the Pareto plane (velocity vs progress per energy), the learning
curves and the learned drive's signals and spectrum."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..common.figures import subplots
from ..common.outputs import read_rows
from ..common.stats import mean_ci
from .ppo_stats import (
    OMEGA_0,
    baseline_groups,
    control_interval,
    frontier_ppe,
    lower_hull,
    ppo_runs,
    select,
    summary,
)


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


