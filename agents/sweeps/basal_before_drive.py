"""The ``coulomb_before_drive`` part of the basal-rule study: statistics over packings, figures.

Every point of the grid (phi, omega, F0, dt) is run on several packings (seeds); this module
reduces the runs of ``configs/sweeps/basal/bd_*.yaml`` to one row per point with 95% confidence
intervals over packings (Student's t for means, Wilson's interval for the fraction of packings
whose intruder broke out), and draws them as the paper draws its Figs. 2(e, f) and 3. All runs
are the paper's box, time-capped (the cap is in every row).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..common.figures import subplots
from ..common.stats import mean_interval, wilson
from .reproduce import PAPER_HIGH_LOW_OMEGA, PAPER_LOW_PHI, PAPER_PEAK_OMEGA
from .run_file import load_run

RULE = "coulomb_before_drive"
#: The sweeps of this rule (configs/sweeps/basal/), cheapest and most telling first.
SWEEPS = (
    "bd_contrast", "bd_omega", "bd_dt_half", "bd_force", "bd_contrast_more", "bd_omega_more",
    "bd_omega_low", "bd_omega_one",
)  # fmt: skip
#: Per-run quantities averaged over the packings of a point.
MEANS = (
    "mean_velocity", "mean_velocity_path", "unheld_fraction", "fast_sample_fraction",
    "max_speed_per_step", "n_bursts", "mean_burst_duration", "drag_x", "mean_grain_contacts",
    "mean_Z", "W_applied", "W_diss", "delta_s", "delta_t", "energy_balance_error",
    "basal_share", "drive_work",
)  # fmt: skip
POINT = ("packing_fraction", "omega", "F0", "dt")


def _num(r: Mapping[str, Any], key: str) -> float:
    v = r.get(key)
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else float("nan")


def add_energy_shares(rows: Sequence[dict[str, Any]], runs: Path) -> None:
    """Add each run's ``drive_work`` (J) and ``basal_share`` (basal / all dissipation, from the
    run file's ledger; the share the paper's Sec. IV A and conclusions discuss, of which it
    draws no figure) to its row, in place."""
    for r in rows:
        path = runs / str(r.get("sweep")) / str(r.get("file"))
        if not (r.get("file") and path.is_file()):
            continue
        e = load_run(path)["energy"]  # either run-file layout
        total = float(e.get("dissipated", float("nan")))
        r["drive_work"] = float(e.get("drive_work", float("nan")))
        basal = float(e.get("dissipated_basal", float("nan")))
        r["basal_share"] = basal / total if total > 0 else float("nan")


def point_table(rows: Sequence[Mapping[str, Any]], grain_rule: str = RULE,
                intruder_rule: str | None = None) -> list[dict[str, Any]]:  # fmt: skip
    """One row per (phi, omega, F0, dt) of the runs with the grains under ``grain_rule`` (this
    rule by default) and, when given, the intruder under ``intruder_rule``: n packings, breakout
    fraction, first breakout time, and mean [95% CI] of each of :data:`MEANS`."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        if intruder_rule is not None and r.get("intruder_basal_rule") != intruder_rule:
            continue
        if r.get("basal_rule") == grain_rule and r.get("outcome") != "error":
            groups.setdefault(tuple(_num(r, k) for k in POINT), []).append(r)
    table = []
    for key in sorted(groups):
        rs = groups[key]
        broke = [r for r in rs if math.isfinite(_num(r, "first_breakout_time"))]
        p, lo, hi = wilson(len(broke), len(rs))
        row: dict[str, Any] = dict(zip(POINT, key, strict=True))
        row.update(
            n_packings=len(rs), seeds=" ".join(str(int(_num(r, "seed"))) for r in rs),
            time_cap=max(_num(r, "time_cap") for r in rs),
            outcomes=" ".join(sorted(str(r.get("outcome")) for r in rs)),
            breakout_fraction=p, breakout_fraction_lo=lo, breakout_fraction_hi=hi,
            first_breakout_time_median=(
                float(np.median([_num(r, "first_breakout_time") for r in broke]))
                if broke else float("nan")
            ),
        )  # fmt: skip
        for name in MEANS:
            m, lo, hi = mean_interval([_num(r, name) for r in rs])
            row.update({name: m, f"{name}_lo": lo, f"{name}_hi": hi})
        table.append(row)
    return table


def _fmt(p: Mapping[str, Any], key: str, digits: int = 2) -> str:
    m, lo, hi = p[key], p.get(f"{key}_lo", float("nan")), p.get(f"{key}_hi", float("nan"))
    if not math.isfinite(m):
        return "-"
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return f"{m:.{digits}g}"
    if hi - lo <= 1e-12 * abs(m):  # packings that agree to round-off: one deterministic value
        return f"{m:.{digits}g} (identical)"
    return f"{m:.{digits}g} [{lo:.{digits}g}, {hi:.{digits}g}]"


def markdown_table(points: Sequence[Mapping[str, Any]]) -> str:
    """The per-point table of docs/reproduction.md: mean [95% CI] over packings; packings whose
    values agree to round-off give one value, "(identical)", not an interval."""
    head = ("| phi | omega (rad/s) | F0 (N) | dt (s) | packings | outcomes "
            "| broke out (Wilson 95%) | first breakout (s, median) | <V> (m/s) | path <V> (m/s) "
            "| steps not held | samples above v' | max speed per step (m/s) | drag x (N) "
            "| contacts | Z |")  # fmt: skip
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for p in points:
        broke = (f"{p['breakout_fraction']:.2g} [{p['breakout_fraction_lo']:.2g}, "
                 f"{p['breakout_fraction_hi']:.2g}]")  # fmt: skip
        t_b = p["first_breakout_time_median"]
        lines.append(
            f"| {p['packing_fraction']:g} | {p['omega']:g} | {p['F0']:g} | {p['dt']:.2g} "
            f"| {p['n_packings']} | {p['outcomes']} | {broke} "
            f"| {'-' if not math.isfinite(t_b) else f'{t_b:.3g}'} "
            f"| {_fmt(p, 'mean_velocity')} | {_fmt(p, 'mean_velocity_path')} "
            f"| {_fmt(p, 'unheld_fraction')} | {_fmt(p, 'fast_sample_fraction')} "
            f"| {_fmt(p, 'max_speed_per_step')} | {_fmt(p, 'drag_x')} "
            f"| {_fmt(p, 'mean_grain_contacts', 3)} | {_fmt(p, 'mean_Z')} |"
        )
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------ figures
def _errorbar(ax, xs, pts, key, **kw) -> None:
    y = np.array([p[key] for p in pts])
    lo = np.array([p[f"{key}_lo"] for p in pts])
    hi = np.array([p[f"{key}_hi"] for p in pts])
    floor = 1e-7  # a log axis: intervals reaching below zero are drawn down to the floor
    yerr = np.vstack([np.where(np.isfinite(lo), y - np.maximum(lo, floor), 0.0),
                      np.where(np.isfinite(hi), hi - y, 0.0)])  # fmt: skip
    ax.errorbar(xs, np.maximum(y, floor), yerr=np.maximum(yerr, 0.0), capsize=3, **kw)


def plot_contrast(points: Sequence[Mapping[str, Any]], path: Path, save,
                  series: Sequence[tuple[str, str, Sequence[Mapping[str, Any]]]] | None = None,
                  title: str = "coulomb_before_drive") -> Path:  # fmt: skip
    """<V>, the unheld fraction and the breakout fraction against phi at omega = 20, one curve per
    ``(label, colour, points)`` of ``series`` (default: F0 = 0.8 and 1.5 N); ``title`` names the
    rule or pairing."""
    if series is None:
        series = [(f"F0 = {F0:g} N", color, [p for p in points if p["F0"] == F0])
                  for F0, color in ((0.8, "C1"), (1.5, "C4"))]  # fmt: skip
    fig, axes = subplots(1, 3, figsize=(13, 3.8))
    for name, color, chosen in series:
        pts = sorted((p for p in chosen if p["omega"] == 20.0
                      and abs(p["dt"] - 3.2e-6) < 1e-12), key=lambda p: p["packing_fraction"])
        if not pts:
            continue
        phis = [p["packing_fraction"] for p in pts]
        lab = f"{name} (mean, 95% CI over {min(p['n_packings'] for p in pts)}+ packings)"
        _errorbar(axes[0], phis, pts, "mean_velocity", fmt="D-", color=color, label=lab)
        _errorbar(axes[1], phis, pts, "unheld_fraction", fmt="D-", color=color, label=lab)
        y = np.array([p["breakout_fraction"] for p in pts])
        err = np.vstack([y - [p["breakout_fraction_lo"] for p in pts],
                         np.array([p["breakout_fraction_hi"] for p in pts]) - y])  # fmt: skip
        axes[2].errorbar(phis, y, yerr=err, fmt="D-", color=color, capsize=3, label=lab)
    axes[0].plot([0.76, 0.80], [3.0e-4, 3.0e-4], "k-", lw=4, alpha=0.3, label="paper, phi < 0.806")
    axes[0].set_yscale("log")
    axes[0].set_ylabel("<V> = net Delta S / Delta t (m/s)")
    axes[1].set_ylabel("fraction of steps not held (per-step log)")
    axes[1].set_yscale("symlog", linthresh=1e-4)
    axes[2].set_ylabel("fraction of packings that broke out (Wilson 95%)")
    axes[2].set_ylim(-0.05, 1.05)
    for ax in axes:
        ax.axvline(0.806, color="k", ls=":", lw=0.8)
        ax.set_xlabel("phi")
    axes[0].legend(fontsize=6)
    fig.suptitle(f"{title}, paper's box, omega = 20 rad/s, from rest, 1 s cap", fontsize=9)
    return save(fig, path)


def plot_v_vs_omega(points: Sequence[Mapping[str, Any]], path: Path, save) -> Path:
    """The paper's Fig. 2(e, f): <V>(omega) below and above phi = 0.806, with CIs."""
    fig, axes = subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, high in zip(axes, (False, True), strict=True):
        sel = [p for p in points if (p["packing_fraction"] > 0.806) == high and p["F0"] == 0.8
               and abs(p["dt"] - 3.2e-6) < 1e-12]  # fmt: skip
        for k, phi in enumerate(sorted({p["packing_fraction"] for p in sel})):
            pts = sorted((p for p in sel if p["packing_fraction"] == phi), key=lambda p: p["omega"])
            if len(pts) > 1:
                _errorbar(ax, [p["omega"] for p in pts], pts, "mean_velocity", fmt="D-",
                          color=f"C{k}", label=f"phi = {phi:g}")  # fmt: skip
        if high:
            ax.fill_between([1.0, 10.0], *PAPER_HIGH_LOW_OMEGA, color="r", alpha=0.15,
                            label="paper, omega <= 10")  # fmt: skip
            ax.axvline(PAPER_PEAK_OMEGA, color="r", ls=":", lw=1, label="paper's peak")
        else:
            ax.plot(PAPER_LOW_PHI["omega"], PAPER_LOW_PHI["mean_velocity"], "k-", lw=4,
                    alpha=0.3, label="paper, phi < 0.806")  # fmt: skip
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("omega (rad/s)")
        ax.set_title("phi < 0.806" if not high else "phi > 0.806", fontsize=9)
        ax.legend(fontsize=6)
    axes[0].set_ylabel("<V> (m/s), mean and 95% CI over packings")
    fig.suptitle("coulomb_before_drive, paper's box, F0 = 0.8 N, 1 s cap", fontsize=9)
    return save(fig, path)


def burst_rows(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The runs :func:`plot_bursts` draws (those of ``bd_contrast`` at phi = 0.76 and 0.807, F0
    0.8 N, omega 20), by seed; it draws the ones whose run file is present."""
    return sorted((r for r in rows if r.get("basal_rule") == RULE
                   and r["packing_fraction"] in (0.76, 0.807) and r["F0"] == 0.8
                   and r["omega"] == 20.0 and r.get("sweep") == "bd_contrast" and r.get("file")),
                  key=lambda r: r["seed"])  # fmt: skip


def plot_bursts(rows, runs: Path, path: Path, save) -> Path:
    """The paper's Fig. 3: |V|(t) and its histogram at phi = 0.76 and 0.807, F0 0.8 N, omega 20."""
    fig, axes = subplots(2, 2, figsize=(11, 6))
    for col, phi in enumerate((0.76, 0.807)):
        picks = [r for r in burst_rows(rows) if r["packing_fraction"] == phi]
        for k, r in enumerate(picks):
            f = runs / r["sweep"] / str(r["file"])
            if not f.is_file():
                continue
            s = load_run(f)["intruder"]
            v = np.hypot(s["vx"], s["vy"])
            axes[0, col].semilogy(s["time"], np.maximum(v, 1e-7), lw=0.6, color=f"C{k}",
                                  label=f"packing {int(r['seed'])}")  # fmt: skip
            bins = np.geomspace(1e-6, 10.0, 50)
            axes[1, col].hist(np.maximum(v[1:], 1e-6), bins=bins, histtype="step",
                              color=f"C{k}", density=False)  # fmt: skip
        axes[0, col].axhline(5e-4, color="k", ls="--", lw=0.8, label="v'")
        axes[0, col].set_title(f"phi = {phi:g}", fontsize=9)
        axes[0, col].set_xlabel("t (s)")
        axes[0, col].set_ylabel("|V| (m/s), 2 ms samples")
        axes[0, col].legend(fontsize=6)
        axes[1, col].set_xscale("log")
        axes[1, col].set_xlabel("|V| (m/s)")
        axes[1, col].set_ylabel("samples")
    fig.suptitle("coulomb_before_drive, paper's box, F0 = 0.8 N, omega = 20 rad/s, 1 s cap "
                 "(the paper's Fig. 3)", fontsize=9)  # fmt: skip
    return save(fig, path)


__all__ = [
    "MEANS", "RULE", "SWEEPS", "add_energy_shares", "burst_rows", "markdown_table", "plot_bursts",
    "plot_contrast", "plot_v_vs_omega", "point_table",
]  # fmt: skip
