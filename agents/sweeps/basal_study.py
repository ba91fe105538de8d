"""``undulate basal-study``: the basal-rule study of the reproduction report ("The basal rule").

    undulate basal-study [--runs runs/basal] [--docs docs] [--only grid_stop ...] [--plots-only]

Runs (or resumes) the sweeps of ``configs/sweeps/basal/`` in the paper's box, measures the
unbalanced force left in prepared packings under each rule, and writes
``DOCS/basal_study_summary.csv`` (one row per run), ``DOCS/basal_packings.csv`` and the figures
under ``DOCS/figures/basal/``. Raw HDF5 stays under RUNS (not committed): the committed runs
tables keep the rows of runs whose files RUNS lacks (:func:`with_record`). Every sweep and figure
is the paper's box, time-capped (the caps are in the sweep files and in every row).
"""

from __future__ import annotations

import csv
import io
import math
import re
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

import dem_core as dc
from dem_core.configuration.config import BASAL_RULES, load_config
from dem_core.configuration.presets import bundled_root
from dem_core.measurement import observables as obs
from dem_core.preparation.cache import cached_packing

from ..common.cli_args import OneLineParser, integer
from ..common.figures import subplots
from ..common.outputs import ReplaceError, data_rows, read_rows, refuse_fewer_rows
from . import basal_before_drive as BD
from .reproduce import PAPER_HIGH_LOW_OMEGA, PAPER_LOW_PHI, PAPER_PEAK_OMEGA, read_summary
from .run_file import SUMMARY_COLUMNS, load_run, validate_run_file
from .sweep import load_sweep, run_sweep, write_text_atomic

BASAL_DIR = bundled_root() / "sweeps" / "basal"
#: Sweeps in the order they run (the cheap, most telling ones first; the 10 s creep last).
SWEEPS = (
    "dt_full", "grid_stop", "threshold", "launched", "prep_coulomb", "dt_half", "grid_coulomb",
    "long", "seeds", *BD.SWEEPS, "pair_contrast",
)  # fmt: skip
#: The sweeps with one rule per body kind: grains under `stop`, the intruder under the rules of
#: :data:`PAIR_INTRUDER_RULES` (``DOCS/basal_pair_runs.csv``, ``basal_pair_points.*``).
PAIR_SWEEPS = ("pair_contrast",)
PAIR_GRAIN_RULE = "stop"
PAIR_INTRUDER_RULES = ("coulomb_before_drive", "coulomb")
STYLE = {
    "coulomb": ("C0", "o-"), "stop": ("C3", "s--"), "stop_end_of_step": ("C2", "^:"),
    "coulomb_before_drive": ("C1", "D-"),
}  # fmt: skip


def _save(fig, path: Path) -> Path:
    for ax in fig.axes:  # a panel without runs yet stays linear (log of nothing fails) and says so
        lim = ax.dataLim
        if not (np.isfinite([lim.x0, lim.x1, lim.y0, lim.y1]).all() and lim.y1 > 0 and lim.x1 > 0):
            ax.set_xscale("linear")
            ax.set_yscale("linear")
            ax.text(0.5, 0.5, "no runs", ha="center", va="center", transform=ax.transAxes)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def intruder_creep(F0: float, dt: float | None = None, preset: str = "paper") -> dict[str, float]:
    """The lone intruder under ``stop`` (docs/model.md §4.2), from the preset's own constants.

    ``creep_x``: the x-average of its creep under the paper's drive of magnitude F0,
    (2/pi) (F0 - mu_s m g) dt / m; ``F_leave``: the force above which it leaves the creep from
    rest, m v'/dt.
    """
    cfg = load_config(preset)
    dt = cfg.time_step if dt is None else dt
    sim = dc.disk_on_plate(cfg, kind=dc.INTRUDER)
    b, g, v_prime = sim.system.bodies, sim.system.gravity, sim.system.speed_threshold
    m, mu_s = float(b.mass[0]), float(b.basal_static[0])
    return {
        "mass": m,
        "creep": (F0 - mu_s * m * g) * dt / m,
        "creep_x": (2.0 / math.pi) * (F0 - mu_s * m * g) * dt / m,
        "F_leave": m * v_prime / dt,
    }


def _legend(ax, **kw) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


def _rows(runs: Path) -> list[dict[str, Any]]:
    """Each sweep's summary rows, and the finished run files of a sweep still running (whose
    summary.csv is written at its end)."""
    rows: list[dict[str, Any]] = []
    for name in SWEEPS:
        path = runs / name / "summary.csv"
        listed = read_summary(path) if path.is_file() else []
        rows += [{"sweep": name, **r} for r in listed]
        seen = {str(r.get("file")) for r in listed}
        for f in sorted((runs / name).glob("*.h5")):
            if f.name not in seen and (row := validate_run_file(f)) is not None:
                rows.append({"sweep": name, **row})
    return rows


def _v(r: Mapping[str, Any], key: str = "mean_velocity") -> float:
    v = r.get(key)
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else float("nan")


# ------------------------------------------------------------------------------ the record
# The run files are not committed, so a checkout may lack some (a fresh clone, another machine).
# A part's committed runs table is its record: the rows of runs whose files are gone are kept as
# written, and the runs present update or extend them. Cells are read back as the values they
# were written from (str() of a number or bool, None empty), so statistics over a kept row equal
# those over its run file.
_INT = re.compile(r"[-+]?\d+")
_FLOAT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|[-+]?(nan|inf)")


def table_value(text: str | None) -> Any:
    """A cell of a table this study wrote, read back: empty None, ``True``/``False`` bools,
    integers ints, other numbers floats (``nan`` and ``inf`` included), anything else the text."""
    if text is None or text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    if _INT.fullmatch(text):
        return int(text)
    if _FLOAT.fullmatch(text):
        return float(text)
    return text


def read_runs_table(path: Path) -> list[dict[str, Any]]:
    """The rows of a committed runs table, cells typed by :func:`table_value` ([] if none)."""
    return [{k: table_value(v) for k, v in r.items() if k is not None} for r in read_rows(path)]


def _has_file(runs: Path, r: Mapping[str, Any]) -> bool:
    return bool(r.get("file")) and (runs / str(r.get("sweep")) / str(r["file"])).is_file()


def _run_key(r: Mapping[str, Any]) -> tuple[str, str]:
    return str(r.get("sweep")), str(r.get("run_id"))


def with_record(found: list[dict[str, Any]], table: Path, runs: Path) -> list[dict[str, Any]]:
    """A part's runs: the rows of its committed ``table`` in their order, each replaced by its
    run's row where the run file is under ``runs``, then the ``found`` runs the table lacks.

    A run on record whose file is gone keeps its committed row, even where a summary.csv still
    lists it: only the file could give its energy shares and dt again. No runs found: none
    (the part is not tabulated, its committed tables stay as they are)."""
    committed = read_runs_table(table) if found else []
    if not committed:
        return found
    present = {_run_key(r): r for r in found if _has_file(runs, r)}
    on_record = {_run_key(c) for c in committed}
    rows = [present.get(_run_key(c), c) for c in committed]
    rows += [r for r in found if _run_key(r) not in on_record]
    kept = sum(_run_key(c) not in present for c in committed)
    print(f"basal-study: {table}: {kept} of its {len(committed)} rows kept as committed (their "
          f"run files are not under {runs}), {len(rows) - kept} from run files")  # fmt: skip
    return rows


# ------------------------------------------------------------------------------ packings
def unbalanced_forces(
    preset: str, phi: float, rule: str, seed: int = 0, cache_dir=None, protocol=None
) -> dict:
    """The net contact force on each body of a prepared packing, in units of mu_s m g.

    Under ``coulomb`` a body is held while this is <= 1; under ``stop`` every body with a nonzero
    net force creeps at |F| dt/m whatever its size, so the stored force is what drives the creep.
    """
    cfg = load_config(preset, {"basal_friction": {"rule": rule}})
    kw = {} if protocol is None else {"protocol": protocol}
    sim = cached_packing(cfg, phi, seed, cache_dir=cache_dir, **kw)
    b = sim.system.bodies
    fx, fy = obs.body_forces(obs.contact_forces(sim), sim.system.n)
    ratio = np.hypot(fx, fy) / (b.basal_static * b.mass * sim.system.gravity)
    grains = np.flatnonzero(b.kind != b.kind[sim.system.intruder])
    g = ratio[grains]
    kick = np.hypot(fx, fy)[grains] * sim.system.dt / b.mass[grains]
    return {
        "packing_fraction": phi, "basal_rule": rule, "seed": seed, "n_bodies": sim.system.n,
        "median_ratio": float(np.median(g)), "p90_ratio": float(np.quantile(g, 0.9)),
        "max_ratio": float(g.max()), "fraction_above_hold": float(np.mean(g > 1.0)),
        "intruder_ratio": float(ratio[sim.system.intruder]),
        "intruder_force_N": float(np.hypot(fx, fy)[sim.system.intruder]),
        "median_creep_speed": float(np.median(kick)),
        "elastic_energy": float(sum(sim.elastic_energy())),
        "relaxed": bool(sim.system.metadata.get("relaxed", False)),
        "relax_steps_used": int(sim.system.metadata.get("relax_steps_used", -1)),
        "ratios": g,
    }


def packing_table(
    phis: Sequence[float], preset: str = "paper", cache_dir=None, protocol=None
) -> list[dict[str, Any]]:
    """:func:`unbalanced_forces` of the seed-0 packing at each phi under both rules."""
    return [
        unbalanced_forces(preset, phi, rule, cache_dir=cache_dir, protocol=protocol)
        for phi in phis
        for rule in ("coulomb", "stop")
    ]


def plot_packings(table: Sequence[Mapping[str, Any]], path: Path) -> Path:
    fig, axes = subplots(1, 2, figsize=(11, 4))
    for t in table:
        color, _ = STYLE[t["basal_rule"]]
        r = np.sort(np.maximum(t["ratios"], 1e-6))
        cdf = np.arange(1, r.size + 1) / r.size
        ls = "-" if t["packing_fraction"] >= 0.806 else ":"
        axes[0].plot(r, cdf, ls, color=color, lw=1,
                     label=f"phi {t['packing_fraction']:g}, prepared under {t['basal_rule']}")
    axes[0].axvline(1.0, color="k", lw=0.8)
    axes[0].set_xscale("log")
    axes[0].set_xlabel("|net contact force| / (mu_s m g), grains")
    axes[0].set_ylabel("cumulative fraction")
    _legend(axes[0], fontsize=6)
    for rule in ("coulomb", "stop"):
        ts = sorted((t for t in table if t["basal_rule"] == rule),
                    key=lambda t: t["packing_fraction"])  # fmt: skip
        color, style = STYLE[rule]
        axes[1].plot([t["packing_fraction"] for t in ts], [t["elastic_energy"] for t in ts],
                     style, color=color, label=f"prepared under {rule}")  # fmt: skip
    axes[1].set_yscale("log")
    axes[1].set_xlabel("phi")
    axes[1].set_ylabel("stored elastic energy (J)")
    _legend(axes[1], fontsize=7)
    fig.suptitle("unbalanced force left in the prepared packings (paper's box, seed 0)", fontsize=9)
    return _save(fig, path)


# ------------------------------------------------------------------------------ figures
def _paper_overlay(ax, high: bool) -> None:
    if high:
        ax.fill_between([1.0, 10.0], *PAPER_HIGH_LOW_OMEGA, color="r", alpha=0.15,
                        label="paper, omega <= 10")  # fmt: skip
        ax.axvline(PAPER_PEAK_OMEGA, color="r", ls=":", lw=1, label="paper's peak, up to 10^3 x")
    else:
        ax.plot(PAPER_LOW_PHI["omega"], PAPER_LOW_PHI["mean_velocity"], "k-", lw=4, alpha=0.3,
                label="paper, phi < 0.806")  # fmt: skip


def plot_v_vs_omega(rows, path: Path) -> Path:
    """<V>(omega), one panel per phi, both rules and both forces, with the paper's statements."""
    grid = [r for r in rows if r["sweep"] in ("grid_stop", "grid_coulomb")]
    phis = sorted({r["packing_fraction"] for r in grid})
    fig, axes = subplots(1, max(len(phis), 1), figsize=(3.3 * max(len(phis), 1), 3.6),
                             sharey=True, squeeze=False)  # fmt: skip
    for ax, phi in zip(axes[0], phis, strict=False):
        for rule in ("coulomb", "stop"):
            for F0, alpha in ((0.8, 1.0), (1.5, 0.5)):
                rs = sorted((r for r in grid if r["packing_fraction"] == phi and
                             r["basal_rule"] == rule and r["F0"] == F0), key=lambda r: r["omega"])
                if not rs:
                    continue
                color, style = STYLE[rule]
                ax.plot([r["omega"] for r in rs], [max(_v(r), 1e-7) for r in rs], style,
                        color=color, alpha=alpha, ms=4, label=f"{rule}, F0 {F0:g} N")
        _paper_overlay(ax, phi > 0.806)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"phi = {phi:g}", fontsize=9)
        ax.set_xlabel("omega (rad/s)")
    axes[0][0].set_ylabel("<V> = net Delta S / Delta t (m/s)")
    _legend(axes[0][0], fontsize=6)
    _legend(axes[0][-1], fontsize=6, loc="lower right")
    fig.suptitle("paper's box, time-capped at 1 s: <V> vs omega under the two basal rules",
                 fontsize=9)  # fmt: skip
    return _save(fig, path)


def plot_v_vs_phi(rows, path: Path) -> Path:
    """The paper's central contrast: <V> against phi, per rule, omega and F0."""
    grid = [r for r in rows if r["sweep"] in ("grid_stop", "grid_coulomb")]
    fig, axes = subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, F0 in zip(axes, (0.8, 1.5), strict=True):
        for rule in ("coulomb", "stop"):
            color, style = STYLE[rule]
            for omega, alpha in ((10.0, 0.45), (125.0, 1.0), (1000.0, 0.7)):
                rs = sorted((r for r in grid if r["F0"] == F0 and r["basal_rule"] == rule and
                             r["omega"] == omega), key=lambda r: r["packing_fraction"])
                if rs:
                    ax.plot([r["packing_fraction"] for r in rs], [max(_v(r), 1e-7) for r in rs],
                            style, color=color, alpha=alpha, ms=4,
                            label=f"{rule}, omega {omega:g}")  # fmt: skip
        ax.axvline(0.806, color="k", ls=":", lw=0.8)
        ax.set_yscale("log")
        ax.set_xlabel("phi")
        ax.set_title(f"F0 = {F0:g} N", fontsize=9)
    axes[0].plot([0.76, 0.80], [3.0e-4, 3.0e-4], "k-", lw=4, alpha=0.3, label="paper, phi < 0.806")
    axes[0].set_ylabel("<V> (m/s)")
    _legend(axes[0], fontsize=6)
    fig.suptitle("paper's box, 1 s cap: <V> vs phi (the paper: ~1e-4 m/s below 0.806, "
                 "up to 10^3-10^4 x above)", fontsize=9)  # fmt: skip
    return _save(fig, path)


def plot_v_vs_dt(rows, path: Path) -> Path:
    rs = [r for r in rows if r["sweep"] in ("dt_full", "dt_half")]
    fig, ax = subplots(figsize=(5.5, 4))
    for rule in BASAL_RULES:
        pts = sorted((r["dt"], _v(r)) for r in rs if r["basal_rule"] == rule)
        if pts:
            color, style = STYLE[rule]
            ax.plot([p[0] for p in pts], [max(p[1], 1e-7) for p in pts], style, color=color,
                    label=rule)
    dts = np.array([1.6e-6, 3.2e-6])
    pred = [intruder_creep(0.8, dt)["creep_x"] for dt in dts]
    ax.plot(dts, pred, "k:", lw=1, label="lone intruder: (2/pi) (F0 - mu_s m g) dt / m")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("dt (s)")
    ax.set_ylabel("<V> (m/s)")
    _legend(ax, fontsize=7)
    ax.set_title("paper's box, phi 0.76, F0 0.8 N, omega 125, 0.5 s cap", fontsize=9)
    return _save(fig, path)


def plot_v_vs_F0(rows, path: Path) -> Path:
    rs = [r for r in rows if r["packing_fraction"] == 0.76 and r["omega"] == 125.0
          and r["basal_rule"] == "stop" and r["sweep"] in ("threshold", "grid_stop")]  # fmt: skip
    rs = sorted(rs, key=lambda r: r["F0"])
    fig, ax = subplots(figsize=(5.5, 4))
    ax.plot([r["F0"] for r in rs], [max(_v(r), 1e-7) for r in rs], "s-", color="C3",
            label="stop, phi 0.76, omega 125")  # fmt: skip
    F_star = intruder_creep(0.8)["F_leave"]
    ax.axvline(F_star, color="k", ls="--", lw=0.8, label=f"free space m v'/dt = {F_star:.3f} N")
    ax.set_yscale("log")
    ax.set_xlabel("F0 (N)")
    ax.set_ylabel("<V> (m/s)")
    _legend(ax, fontsize=7)
    ax.set_title("paper's box under the paper's rule: leaving the creep", fontsize=9)
    return _save(fig, path)


def run_dt(path: Path) -> float:
    """A run file's time step, from its attributes alone (the series are not read)."""
    if not path.is_file():
        return float("nan")
    with h5py.File(path, "r") as f:
        return float(f.attrs["dt"])


def _series(rows, runs: Path, keep) -> list[tuple[dict, dict]]:
    """The rows kept by ``keep`` whose run file is present, each with its run (series read)."""
    out = []
    for r in rows:
        if keep(r) and r.get("file"):
            path = runs / r["sweep"] / str(r["file"])
            if path.is_file():
                out.append((r, load_run(path)))
    return out


def _trajectory_rows(rows) -> list[dict[str, Any]]:
    """The runs :func:`plot_trajectories` draws (it draws those whose run file is present)."""
    return [r for r in rows if r["sweep"] in ("grid_stop", "grid_coulomb", "launched",
            "prep_coulomb") and r["packing_fraction"] in (0.76, 0.807) and r["F0"] == 0.8]


def plot_trajectories(rows, runs: Path, path: Path) -> Path:
    """x(t) of the intruder under both rules, phi 0.76 and 0.807, F0 0.8 N."""
    fig, axes = subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, phi in zip(axes, (0.76, 0.807), strict=True):
        picks = _series(_trajectory_rows(rows), runs,
                        lambda r, phi=phi: r["packing_fraction"] == phi)  # fmt: skip
        for r, run in picks:
            s = run["intruder"]
            color, _ = STYLE[r["basal_rule"]]
            extra = {"launched": ", launched 0.01 m/s", "prep_coulomb": ", coulomb packing"}
            lab = f"{r['basal_rule']}, omega {r['omega']:g}{extra.get(r['sweep'], '')}"
            ls = {"grid_stop": "-", "grid_coulomb": "-", "launched": "--", "prep_coulomb": ":"}
            ax.plot(s["time"], np.maximum(s["x"] - s["x"][0], 1e-7), ls[r["sweep"]], color=color,
                    alpha=0.4 + 0.6 * (r["omega"] == 125.0), lw=1, label=lab)
        ax.set_yscale("log")
        ax.set_xlabel("t (s)")
        ax.set_title(f"phi = {phi:g}, F0 = 0.8 N", fontsize=9)
        _legend(ax, fontsize=5)
    axes[0].set_ylabel("x - x0 (m)")
    fig.suptitle("paper's box: intruder progress under the two rules (log scale)", fontsize=9)
    return _save(fig, path)


def plot_long(rows, runs: Path, path: Path) -> Path:
    picks = _series(rows, runs, lambda r: r["sweep"] == "long")
    fig, axes = subplots(1, 2, figsize=(11, 4))
    for r, run in picks:
        s = run["intruder"]
        axes[0].plot(s["time"], s["x"] - s["x"][0], "-", color="C3", lw=1,
                     label=f"stop, phi {r['packing_fraction']:g}, F0 {r['F0']:g}")  # fmt: skip
        t = s["time"]
        w = max(1, int(0.05 / max(t[1] - t[0], 1e-9))) if t.size > 1 else 1
        vx = np.convolve(s["vx"], np.ones(w) / w, mode="same")
        axes[1].semilogy(t, np.maximum(np.abs(vx), 1e-8), "-", color="C3", lw=0.8)
    axes[0].set_xlabel("t (s)")
    axes[0].set_ylabel("x - x0 (m)")
    _legend(axes[0], fontsize=7)
    axes[1].axhline(5e-4, color="k", ls="--", lw=0.8, label="v'")
    axes[1].set_xlabel("t (s)")
    axes[1].set_ylabel("|V_x|, 50 ms running mean (m/s)")
    _legend(axes[1], fontsize=7)
    fig.suptitle("paper's box, the paper's rule: a 10 s creep into the phi = 0.807 packing",
                 fontsize=9)  # fmt: skip
    return _save(fig, path)


# ------------------------------------------------------------------------------ the study
def basal_study(
    runs: str | Path = "runs/basal",
    docs: str | Path = "docs",
    only: Sequence[str] | None = None,
    workers: int | None = None,
    plots_only: bool = False,
    packing_preset: str = "paper",
    packing_protocol=None,
    cache_dir=None,
) -> list[dict[str, Any]]:
    """Run (unless ``plots_only``), tabulate and draw the study; returns the rows tabulated.

    A part is tabulated when the runs folder has any of its runs; the rows of its committed runs
    table whose run files are not there are kept (:func:`with_record`).

    ``packing_preset``, ``packing_protocol`` and ``cache_dir`` choose the packings whose
    unbalanced force is measured (the paper's box by default; tests use a small stand-in).
    """
    runs, docs = Path(runs), Path(docs)
    figures = docs / "figures" / "basal"
    for name in list(only) if only else list(SWEEPS):
        if plots_only:
            break
        t0 = time.perf_counter()
        result = run_sweep(load_sweep(BASAL_DIR / f"{name}.yaml"), runs / name, workers=workers,
                           progress=False)  # fmt: skip
        print(f"basal-study: {name}: {result.computed} computed, {result.skipped} kept, "
              f"{len(result.failed)} failed, {time.perf_counter() - t0:.0f} s")  # fmt: skip
    rows = _rows(runs)
    if not rows:
        raise SystemExit(f"basal-study: no finished runs under {runs}: nothing written")
    # each part's tables and figures are written only from its own runs (those found here and
    # those kept from its committed runs table), never emptied, and no committed table is
    # replaced by fewer rows: every table is checked before anything is drawn
    for r in rows:
        r["dt"] = run_dt(runs / r["sweep"] / str(r["file"]))
    legacy = with_record([r for r in rows if r["sweep"] not in (*BD.SWEEPS, *PAIR_SWEEPS)],
                         docs / "basal_study_summary.csv", runs)  # fmt: skip
    before_drive = with_record([r for r in rows if r["sweep"] in BD.SWEEPS],
                               docs / "basal_bd_runs.csv", runs)  # fmt: skip
    pairs = with_record([r for r in rows if r["sweep"] in PAIR_SWEEPS],
                        docs / "basal_pair_runs.csv", runs)  # fmt: skip
    if legacy:
        refuse_fewer_rows(docs / "basal_study_summary.csv", len(legacy))
    points = _per_point_part(before_drive, runs, docs, "bd", BD.point_table)
    pair_points = _per_point_part(pairs, runs, docs, "pair", pair_point_table)
    table: list[dict[str, Any]] = []
    if legacy:
        phis = sorted({r["packing_fraction"] for r in legacy})
        table = packing_table(phis, packing_preset, cache_dir, packing_protocol)
        refuse_fewer_rows(docs / "basal_packings.csv", len(table))
    docs.mkdir(parents=True, exist_ok=True)
    written = []
    if legacy:
        written += _legacy_outputs(legacy, table, runs, docs, figures)
    if before_drive:
        written += _before_drive_outputs(before_drive, points, runs, docs, figures)
    if pairs:
        written += _pair_outputs(pairs, pair_points, docs, figures)
    for p in written:
        print(f"wrote {p}")
    return [*legacy, *before_drive, *pairs]


#: The columns of a per-point part's runs table (``DOCS/basal_<part>_runs.csv``).
PART_RUN_FIELDS = ("sweep", *SUMMARY_COLUMNS, "dt", "drive_work", "basal_share")


def once_per_run(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """``rows`` with each run once (its first row): sweeps whose grids overlap run the same
    point on the same packing under one key, and a run counted twice would narrow its point's
    interval."""
    seen: set[str] = set()
    out = []
    for r in rows:
        if str(r["run_id"]) not in seen:
            seen.add(str(r["run_id"]))
            out.append(r)
    return out


def _per_point_part(rows: list[dict[str, Any]], runs: Path, docs: Path, part: str,
                    point_table) -> list[dict[str, Any]]:  # fmt: skip
    """A part of the study tabulated per point (``part``: ``bd``, ``pair``): its runs gain their
    energy shares and its ``point_table``; neither committed table (``basal_<part>_runs.csv``,
    ``basal_<part>_points.csv``) may be replaced by fewer rows. No runs: no points."""
    if not rows:
        return []
    refuse_fewer_rows(docs / f"basal_{part}_runs.csv", len(rows))
    BD.add_energy_shares(rows, runs)
    points = point_table(once_per_run(rows))
    if data_rows(docs / f"basal_{part}_points.csv") or points:
        refuse_fewer_rows(docs / f"basal_{part}_points.csv", len(points))
    return points


def _write_csv(path: Path, rows: Sequence[Mapping[str, Any]], fields: Sequence[str]) -> Path:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(fields), extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    write_text_atomic(path, buf.getvalue())
    return path


def _write_text(path: Path, text: str) -> Path:
    write_text_atomic(path, text)
    return path


def _series_figure(draw: Callable[[Path], Path], path: Path, needed, runs: Path) -> list[Path]:
    """``[draw(path)]``, a figure of run series, when a run file of the ``needed`` runs is under
    ``runs`` (it draws those present); else []: rows kept from a committed table have no series,
    and the committed figure is left as it is rather than redrawn empty."""
    if any(_has_file(runs, r) for r in needed):
        return [draw(path)]
    if needed:
        print(f"basal-study: {path}: none of its {len(needed)} runs has its file under {runs}; "
              "left as it is")  # fmt: skip
    return []


def _legacy_outputs(rows, table, runs, docs, figures):
    """The first three rules' tables and figures (the study's sweeps before bd_*), with the
    packings' ``table`` (:func:`packing_table`)."""
    columns = ["sweep", *SUMMARY_COLUMNS, "dt"]
    written = [_write_csv(docs / "basal_study_summary.csv", rows, columns)]
    written.append(_write_csv(docs / "basal_packings.csv", table,
                              [k for k in table[0] if k != "ratios"]))  # fmt: skip
    written += [
        plot_v_vs_omega(rows, figures / "v_vs_omega.png"),
        plot_v_vs_phi(rows, figures / "v_vs_phi.png"),
        plot_v_vs_dt(rows, figures / "v_vs_dt.png"),
        plot_v_vs_F0(rows, figures / "v_vs_F0.png"),
        plot_packings(table, figures / "packings.png"),
        *_series_figure(lambda p: plot_trajectories(rows, runs, p), figures / "trajectories.png",
                        _trajectory_rows(rows), runs),
        *_series_figure(lambda p: plot_long(rows, runs, p), figures / "long_creep.png",
                        [r for r in rows if r["sweep"] == "long"], runs),
    ]  # fmt: skip
    return written


def _before_drive_outputs(rows, points, runs, docs, figures):
    """``coulomb_before_drive``: every run (with its energy shares), the per-point statistics
    over packings (:func:`~agents.sweeps.basal_before_drive.point_table`), figures."""
    return [
        _write_csv(docs / "basal_bd_runs.csv", rows,
                   PART_RUN_FIELDS),
        _write_csv(docs / "basal_bd_points.csv", points, list(points[0]) if points else ["none"]),
        _write_text(docs / "basal_bd_points.md", BD.markdown_table(points)),
        BD.plot_contrast(points, figures / "bd_contrast.png", _save),
        BD.plot_v_vs_omega(points, figures / "bd_v_vs_omega.png", _save),
        *_series_figure(lambda p: BD.plot_bursts(rows, runs, p, _save), figures / "bd_bursts.png",
                        BD.burst_rows(rows), runs),
    ]  # fmt: skip


def pair_point_table(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The per-point statistics of the one-rule-per-kind runs, one block per intruder rule (each
    row names it in ``intruder_basal_rule``)."""
    out = []
    for rule in PAIR_INTRUDER_RULES:
        out += [{"intruder_basal_rule": rule, **p}
                for p in BD.point_table(rows, PAIR_GRAIN_RULE, rule)]  # fmt: skip
    return out


def _pair_outputs(rows, points, docs, figures):
    """Grains under `stop`, the intruder under its own rule: every run (with its energy
    shares), the per-point statistics over packings for each intruder rule, the contrast."""
    md = []
    for rule in PAIR_INTRUDER_RULES:
        block = [p for p in points if p["intruder_basal_rule"] == rule]
        if block:
            md += [f"Grains under `{PAIR_GRAIN_RULE}`, the intruder under `{rule}`:", "",
                   BD.markdown_table(block)]  # fmt: skip
    return [
        _write_csv(docs / "basal_pair_runs.csv", rows,
                   PART_RUN_FIELDS),
        _write_csv(docs / "basal_pair_points.csv", points, list(points[0]) if points else ["none"]),
        _write_text(docs / "basal_pair_points.md", "\n".join(md)),
        BD.plot_contrast(
            points, figures / "pair_contrast.png", _save,
            series=[(f"intruder under {rule}", color, [p for p in points if p["F0"] == 0.8
                     and p["intruder_basal_rule"] == rule])
                    for rule, color in zip(PAIR_INTRUDER_RULES, ("C1", "C0"), strict=True)],
            title=f"grains under {PAIR_GRAIN_RULE}, F0 = 0.8 N",
        ),  # fmt: skip
    ]


def main(argv: Sequence[str] | None = None) -> int:
    p = OneLineParser(prog="undulate basal-study", description=__doc__.split("\n")[0])
    p.add_argument("--runs", default="runs/basal", help="run directory (HDF5, resumable)")
    p.add_argument("--docs", default="docs", help="where the figures and the CSVs go")
    p.add_argument("--only", nargs="+", choices=SWEEPS, help="a subset of the sweeps")
    p.add_argument("--workers", type=integer(0), default=None, help="local worker processes")
    p.add_argument("--plots-only", action="store_true", help="redraw from existing runs")
    args = p.parse_args(argv)
    try:
        basal_study(args.runs, args.docs, args.only, args.workers, args.plots_only)
    except ReplaceError as exc:
        print(f"undulate basal-study: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
