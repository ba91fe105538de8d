"""The paper's figures from a sweep directory of run files (matplotlib, Agg backend).

:func:`plot_sweep` draws exactly one sweep: the runs that the directory's ``sweep.yaml`` names
(other ``*.h5`` files in the folder, e.g. of an earlier sweep with other settings, are ignored),
so that the figures and ``summary.csv`` describe the same set of runs. Runs that are missing or
that blew up (outcome ``error``) are left out and counted in every title. Against omega, the
seeds of one (phi, F0, policy, omega) are averaged: the line joins the seed means, the error bars
are the standard deviation over the seeds, and each seed is drawn as its own outcome marker.
The per-run figures (velocity, trajectories, contacts) draw single runs, each labelled with its
seed. Into ``figures/`` it writes:

* ``displacement.png``: Delta S, Delta t and <V> vs omega, low (phi < 0.806) and high
  (phi >= 0.806) packing-fraction panels (paper Fig. 2), omega_0 of the minimum model marked;
* ``powers.png``: <W_applied>, <W_res> and -<W_diss> vs omega (paper Fig. 9);
* ``drag.png``: -<F_drag,x> vs omega (paper Fig. 6);
* ``velocity.png``: |V| series and histograms at the lowest and highest phi (paper Fig. 3);
* ``trajectories.png``: intruder paths, one panel per phi (paper Fig. 4);
* ``contacts.png``: contact-force sectors, grain-grain contacts, local packing fraction and Z
  near the intruder (paper Fig. 7).

Markers give the outcome (filled circle: reached x_f; open triangle: stopped by the time cap;
cross: jammed), and every figure's title says whether the runs are on a reduced domain and
time-capped.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dem_core.measurement.minimum_model import natural_frequency

from ..common import figures
from .run_file import is_failed, load_run, validate_run_file

#: The paper's split between "low" and "high" packing fractions.
PHI_SPLIT = 0.806

_MARKERS = {"reached_target": ("o", True), "time_cap": ("^", False), "jammed": ("x", True)}


class PlotError(ValueError):
    """Nothing (valid) to plot in a directory: the message says why."""


@dataclass
class SweepRuns:
    """The runs of one sweep directory: usable ``runs``, and the ``missing`` and ``failed``
    (run id, reason) of the runs its ``sweep.yaml`` names."""

    runs: list[dict[str, Any]]
    expected: int
    missing: list[str]
    failed: list[tuple[str, str]]

    def note(self) -> str:
        parts = [f"{len(self.runs)} of {self.expected} runs of sweep.yaml"]
        if self.failed:
            parts.append(f"{len(self.failed)} failed (left out)")
        if self.missing:
            parts.append(f"{len(self.missing)} missing")
        return ", ".join(parts)


def load_sweep_runs(directory: str | os.PathLike[str]) -> SweepRuns:
    """The runs named by ``directory/sweep.yaml`` (valid files with the matching run key)."""
    from .sweep import SWEEP_FILE, SweepError, sweep_from_dict

    directory = Path(directory)
    path = directory / SWEEP_FILE
    if not path.exists():
        raise PlotError(
            f"{directory}: no {SWEEP_FILE}; `undulate plot` draws the runs of one sweep "
            "(a folder written by `undulate sweep`)"
        )
    try:
        sweep = sweep_from_dict(yaml.safe_load(path.read_text(encoding="utf-8")))
    except (OSError, yaml.YAMLError, SweepError) as exc:
        raise PlotError(f"{path}: {exc}") from None
    runs, missing, failed = [], [], []
    specs = sweep.specs()
    for spec in specs:
        row = validate_run_file(directory / spec.filename, spec)
        if row is None:
            missing.append(spec.run_id)
        elif is_failed(row):
            failed.append((spec.run_id, str(row.get("error", ""))))
        else:
            runs.append(load_run(directory / spec.filename))
    return SweepRuns(runs, len(specs), missing, failed)


def _a(run, key):
    return run["attrs"][key]


def _m(run, key) -> float:
    return float(run["metrics"].get(key, float("nan")))


def _rule(run) -> str:
    """The run's basal rule (files made before the field existed are all ``coulomb``)."""
    return str(run["attrs"].get("basal_rule", "coulomb"))


def honesty_label(runs: Sequence[dict[str, Any]]) -> str:
    """'<preset>: reduced domain / paper domain; time cap T s (k of n runs capped); basal rule'."""
    presets = sorted({str(_a(r, "preset")) for r in runs})
    rules = "/".join(sorted({_rule(r) for r in runs}))
    reduced = any(bool(_a(r, "reduced_domain")) for r in runs)
    caps = sorted({float(_a(r, "time_cap")) for r in runs})
    capped = sum(bool(_a(r, "time_capped")) for r in runs)
    dom = "REDUCED DOMAIN, not the paper's box" if reduced else "paper domain"
    cap = "/".join(f"{c:g}" for c in caps)
    seeds = sorted({int(_a(r, "seed")) for r in runs})
    label = f"{', '.join(presets)}: {dom}; time cap {cap} s ({capped} of {len(runs)} runs capped)"
    label += f"; basal rule {rules}"
    label += f"; seeds {', '.join(map(str, seeds))}" if len(seeds) > 1 else ""
    note = getattr(runs, "note", "")
    return label + (f"; {note}" if note else "")


class _Runs(list):
    """The runs of a plot, with a ``note`` of what was left out (missing / failed runs)."""

    def __init__(self, runs: Sequence[dict[str, Any]], note: str = "") -> None:
        super().__init__(runs)
        self.note = note


def _groups(runs, keep=lambda r: True):
    """{(phi, F0, policy, basal rule): runs sorted by omega} (all seeds of an omega together)."""
    out: dict[tuple, list] = {}
    for r in runs:
        if keep(r):
            key = (
                float(_a(r, "packing_fraction")), float(_a(r, "F0")), str(_a(r, "policy")),
                _rule(r),
            )  # fmt: skip
            out.setdefault(key, []).append(r)
    return {k: sorted(v, key=lambda r: float(_a(r, "omega"))) for k, v in sorted(out.items())}


def seed_stats(rs, value, *, log_y: bool = True) -> list[tuple[float, float, float, int]]:
    """(omega, mean, std, n_seeds) of ``value(run)`` over the seeds at each omega, in order.

    Values that cannot be drawn (non-finite; non-positive on a log axis) are left out of the mean;
    an omega with none left is skipped. ``std`` is the population standard deviation (0 for one).
    """
    by_omega: dict[float, list[float]] = {}
    for r in rs:
        y = float(value(r))
        w = float(_a(r, "omega"))
        if math.isfinite(y) and w > 0 and (y > 0 or not log_y):
            by_omega.setdefault(w, []).append(y)
    return [
        (w, float(np.mean(ys)), float(np.std(ys)), len(ys)) for w, ys in sorted(by_omega.items())
    ]


def _vs_omega(ax, groups, value, *, log_y=True, colors=None) -> bool:
    """One line per group of the seed mean of ``value(run)`` vs omega, the seeds' standard
    deviation as error bars, each seed's outcome as a marker. False if nothing could be drawn."""
    drawn = False
    for n, (key, rs) in enumerate(groups.items()):
        color = colors[n % len(colors)] if colors else None
        stats = seed_stats(rs, value, log_y=log_y)
        if not stats:
            continue
        drawn = True
        w, mean, std, counts = (np.array(c) for c in zip(*stats, strict=True))
        phi, F0, policy, rule = key
        lab = f"phi={phi:g}, F0={F0:g} N" + ("" if policy == "sinusoid" else f", {policy}")
        lab += "" if rule == "coulomb" else f", {rule}"
        lo, hi = int(counts.min()), int(counts.max())
        if hi > 1:
            lab += f" (mean of {lo}-{hi} seeds)" if lo != hi else f" (mean of {hi} seeds)"
        (line,) = ax.plot(w, mean, "-", color=color, lw=1, label=lab)
        if counts.max() > 1:
            # on a log axis the lower bar is clipped at a tenth of the mean (never <= 0)
            lower = np.minimum(std, 0.9 * mean) if log_y else std
            ax.errorbar(w, mean, yerr=[lower, std], fmt="none", ecolor=line.get_color(),
                        elinewidth=0.8, capsize=2)  # fmt: skip
        for r in rs:
            yi, wi = float(value(r)), float(_a(r, "omega"))
            if not (math.isfinite(yi) and wi > 0 and (yi > 0 or not log_y)):
                continue
            marker, filled = _MARKERS.get(str(_a(r, "outcome")), ("s", False))
            ax.plot(
                wi, yi, marker, color=line.get_color(), ms=4, alpha=0.7,
                mfc=line.get_color() if filled else "none",
            )  # fmt: skip
    ax.set_xscale("log")
    if log_y and drawn:
        ax.set_yscale("log")
    ax.set_xlabel(r"$\omega$ (rad/s)")
    return drawn


def _split(runs):
    low = _groups(runs, lambda r: float(_a(r, "packing_fraction")) < PHI_SPLIT)
    high = _groups(runs, lambda r: float(_a(r, "packing_fraction")) >= PHI_SPLIT)
    return low, high


def _empty(ax, what: str) -> None:
    ax.text(0.5, 0.5, f"no runs with {what}", ha="center", va="center", transform=ax.transAxes)


def _outcome_note(fig) -> None:
    fig.text(
        0.01, 0.005, "markers: filled o reached x_f, open ^ time cap, x jammed",
        fontsize=7, color="0.3",
    )  # fmt: skip


def _panels(runs, rows, path: Path, title: str, omega_0: float | None) -> Path:
    low, high = _split(runs)
    fig, axes = figures.subplots(len(rows), 2, figsize=(10, 3.0 * len(rows)), squeeze=False)
    for c, (groups, what) in enumerate(
        ((low, f"phi < {PHI_SPLIT:g}"), (high, f"phi >= {PHI_SPLIT:g}"))
    ):
        for r_i, (ylabel, value, log_y) in enumerate(rows):
            ax = axes[r_i][c]
            if not groups:
                _empty(ax, what)
                continue
            if not _vs_omega(ax, groups, value, log_y=log_y):
                _empty(ax, f"{what} and a drawable value")
            ax.set_ylabel(ylabel)
            if r_i == 0:
                ax.set_title(what)
                if ax.get_legend_handles_labels()[0]:
                    ax.legend(fontsize=7)
            if omega_0 is not None and "V" in ylabel:
                ax.axvline(omega_0, color="0.5", ls="--", lw=1)
                ax.text(omega_0, 0.95, r" $\omega_0$", transform=ax.get_xaxis_transform(),
                        va="top", fontsize=8, color="0.4")  # fmt: skip
    fig.suptitle(f"{title}\n{honesty_label(runs)}", fontsize=9)
    _outcome_note(fig)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def _nearest(runs, **target):
    """The run whose attributes are nearest (in log) to ``target`` (e.g. omega=20, F0=0.8)."""

    def dist(r):
        d = 0.0
        for k, v in target.items():
            a = float(_a(r, k))
            d += abs(math.log(max(a, 1e-9)) - math.log(max(v, 1e-9)))
        return d

    return min(runs, key=dist) if runs else None


def _run_label(r) -> str:
    return (
        f"phi={float(_a(r, 'packing_fraction')):g}, w={float(_a(r, 'omega')):g} rad/s, "
        f"F0={float(_a(r, 'F0')):g} N, {_rule(r)}, seed {int(_a(r, 'seed'))} ({_a(r, 'outcome')})"
    )


def plot_velocity(runs, path: Path) -> Path:
    """|V| series and histograms at the lowest and highest phi (omega ~ 20, F0 ~ 0.8)."""
    phis = sorted({float(_a(r, "packing_fraction")) for r in runs})
    picks = []
    for phi in (phis[0], phis[-1]) if len(phis) > 1 else phis:
        same = [r for r in runs if float(_a(r, "packing_fraction")) == phi]
        picks.append(_nearest(same, omega=20.0, F0=0.8))
    fig, axes = figures.subplots(2, len(picks), figsize=(5 * len(picks), 6), squeeze=False)
    for c, r in enumerate(picks):
        s = r["intruder"]
        v = np.hypot(s["vx"], s["vy"])
        ax = axes[0][c]
        ax.plot(s["time"], v, lw=0.6)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("|V| (m/s)")
        ax.set_title(_run_label(r), fontsize=8)
        ax = axes[1][c]
        h = r["histogram"]
        edges, counts = h["edges"], h["counts"]
        ax.bar(edges[:-1], counts, width=np.diff(edges), align="edge")
        ax.set_xlabel("|V| (m/s)")
        ax.set_ylabel("samples")
    fig.suptitle(f"instantaneous speed\n{honesty_label(runs)}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def plot_trajectories(runs, path: Path) -> Path:
    """Intruder paths, one column per phi, coloured by omega: the whole box and a zoom."""
    phis = sorted({float(_a(r, "packing_fraction")) for r in runs})
    n = len(phis)
    cols = min(n, 4)
    rows = math.ceil(n / cols)
    fig, axes = figures.subplots(2 * rows, cols, figsize=(4.5 * cols, 6.0 * rows), squeeze=False)
    cmap = figures.colormap("viridis")
    omegas = sorted({float(_a(r, "omega")) for r in runs})
    lo, hi = math.log10(max(omegas[0], 0.1)), math.log10(max(omegas[-1], 0.1))

    def color(w):
        return cmap(0.5 if hi == lo else (math.log10(max(w, 0.1)) - lo) / (hi - lo))

    for k, phi in enumerate(phis):
        full = axes[2 * (k // cols)][k % cols]
        zoom = axes[2 * (k // cols) + 1][k % cols]
        same = sorted(
            (r for r in runs if float(_a(r, "packing_fraction")) == phi),
            key=lambda r: (float(_a(r, "F0")), float(_a(r, "omega")), int(_a(r, "seed"))),
        )
        for ax in (full, zoom):
            for r in same:
                s = r["intruder"]
                w, F0 = float(_a(r, "omega")), float(_a(r, "F0"))
                ax.plot(s["x"], s["y"], "-" if F0 <= 1.0 else "--", color=color(w), lw=0.8,
                        label=f"w={w:g}, F0={F0:g}, s{int(_a(r, 'seed'))}")  # fmt: skip
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
        bx, by = (float(v) for v in same[0]["attrs"]["box"])
        full.plot([-bx / 2, bx / 2, bx / 2, -bx / 2, -bx / 2],
                  [-by / 2, -by / 2, by / 2, by / 2, -by / 2], "k-", lw=0.6)  # fmt: skip
        full.axvline(float(_a(same[0], "target_x")), color="r", ls=":", lw=0.8)
        full.set_title(f"phi = {phi:g}", fontsize=9)
        zoom.set_title(f"phi = {phi:g} (zoom)", fontsize=9)
        full.legend(fontsize=6, ncol=2)
    for k in range(n, rows * cols):
        axes[2 * (k // cols)][k % cols].axis("off")
        axes[2 * (k // cols) + 1][k % cols].axis("off")
    fig.suptitle(f"intruder trajectories (red: x_f)\n{honesty_label(runs)}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def plot_contacts(runs, path: Path) -> Path:
    """Near-intruder contacts (paper Fig. 7): sectors, contact counts, local phi and Z."""
    phis = sorted({float(_a(r, "packing_fraction")) for r in runs})
    top = [r for r in runs if float(_a(r, "packing_fraction")) == phis[-1]]
    picks = []
    for w in (10.0, 125.0, 1000.0):
        r = _nearest(top, omega=w, F0=1.5)
        if r is not None and all(r is not p for p in picks):
            picks.append(r)
    fig = figures.figure(figsize=(13, 7.5))
    ax = fig.add_subplot(2, 3, 1, projection="polar")
    for r in picks:
        sec = r["contacts"]["sectors"]
        if sec.size == 0:
            continue
        mean = sec.mean(axis=0)
        n = mean.size
        theta = np.arange(n + 1) * 2 * np.pi / n
        ax.plot(theta, np.append(mean, mean[0]), label=f"w={float(_a(r, 'omega')):g}")
    ax.set_title(f"(a) time-averaged summed |F| per sector (N), phi={phis[-1]:g}", fontsize=8)
    ax.legend(fontsize=7, loc="lower left")
    ax = fig.add_subplot(2, 3, 2)
    labels = [f"w={float(_a(r, 'omega')):g}" for r in picks]
    ax.bar(labels, [_m(r, "mean_grain_contacts") for r in picks])
    ax.set_ylabel("grain-grain contacts within 2.5 d_int")
    ax.set_title("(b) mean number of contacts", fontsize=8)
    ax = fig.add_subplot(2, 3, 3)
    for r, lab in zip(picks, labels, strict=True):
        c = r["contacts"]
        ax.plot(c["time"], c["local_packing_fraction"], lw=0.8, label=lab)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(r"local $\phi$ within 2.5 d_int")
    ax.set_title("(c) local packing fraction", fontsize=8)
    ax.legend(fontsize=7)
    for k, phi in enumerate((phis[0], phis[-1]) if len(phis) > 1 else phis):
        same = [r for r in runs if float(_a(r, "packing_fraction")) == phi]
        r = _nearest(same, omega=20.0, F0=0.8)
        ax = fig.add_subplot(2, 3, 4 + k)
        c = r["contacts"]
        ax.plot(c["time"], c["Z"], lw=0.8)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("Z within 2 d_int")
        ax.set_title(f"({'de'[k]}) coordination number, {_run_label(r)}", fontsize=8)
    fig.suptitle(f"contacts near the intruder\n{honesty_label(runs)}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def plot_sweep(
    directory: str | os.PathLike[str], figures: str | os.PathLike[str] | None = None
) -> list[Path]:
    """Draw every figure of the sweep in ``directory``; return the files written.

    Raises :class:`PlotError` when the folder holds no sweep, or none of its runs can be drawn
    (all missing or failed: the reasons are in the message).
    """
    loaded = load_sweep_runs(directory)
    runs = loaded.runs
    if not runs:
        reasons = "; ".join(f"{rid}: {why}" for rid, why in loaded.failed[:3])
        more = f" (and {len(loaded.failed) - 3} more)" if len(loaded.failed) > 3 else ""
        raise PlotError(
            f"{directory}: nothing to plot: {loaded.note()}"
            + (f"; failures: {reasons}{more}" if reasons else "")
        )
    # the titles say what was left out (honesty_label reads the list's note)
    runs = _Runs(runs, loaded.note() if loaded.failed or loaded.missing else "")
    out = Path(figures) if figures is not None else Path(directory) / "figures"
    if out.exists() and not out.is_dir():
        raise PlotError(f"--figures {out}: exists and is not a directory (figures go in a folder)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PlotError(f"--figures {out}: cannot be created ({exc.strerror or exc})") from None
    try:
        omega_0 = natural_frequency(json_config(runs[0])).omega_0
    except Exception:  # a run without a loadable config: no omega_0 line
        omega_0 = None
    written = [
        _panels(
            runs,
            [
                (r"$\Delta S$ (m)", lambda r: _m(r, "delta_s"), True),
                (r"$\Delta t$ (s)", lambda r: _m(r, "delta_t"), True),
                (r"$\langle V \rangle$ (m/s)", lambda r: _m(r, "mean_velocity"), True),
            ],
            out / "displacement.png",
            "displacement, duration and mean velocity vs omega",
            omega_0,
        ),
        _panels(
            runs,
            [
                (r"$\langle \dot W_{applied} \rangle$ (W)", lambda r: _m(r, "W_applied"), True),
                (r"$\langle \dot W_{res} \rangle$ (W)", lambda r: _m(r, "W_res"), False),
                (r"$-\langle \dot W_{diss} \rangle$ (W)", lambda r: -_m(r, "W_diss"), True),
            ],
            out / "powers.png",
            "powers on the intruder vs omega (W_diss = W_res - W_applied)",
            None,
        ),
        _panels(
            runs,
            [(r"$-\langle F_{drag,x} \rangle$ (N)", lambda r: -_m(r, "drag_x"), False)],
            out / "drag.png",
            "longitudinal contact (drag) force on the intruder vs omega",
            None,
        ),
        plot_velocity(runs, out / "velocity.png"),
        plot_trajectories(runs, out / "trajectories.png"),
        plot_contacts(runs, out / "contacts.png"),
    ]
    return written


def json_config(run: dict[str, Any]) -> dict[str, Any]:
    """The simulation config a run used (a mapping ``dem_core.load_config`` accepts)."""
    import json

    return json.loads(run["attrs"]["config_json"])


__all__ = [
    "PHI_SPLIT",
    "PlotError",
    "SweepRuns",
    "honesty_label",
    "json_config",
    "load_sweep_runs",
    "plot_sweep",
    "seed_stats",
]
