"""``undulate reproduce``: every sweep of the reproduction report, its figures and summary CSV.

    undulate reproduce [--runs runs/repro] [--docs docs] [--only paper_high small_grid ...]
                       [--workers N] [--plots-only]

Runs (or resumes: finished runs are kept) each sweep of ``configs/sweeps/repro/`` into
``RUNS/<name>/``, draws its figures into ``DOCS/figures/reproduction/<name>/`` (the figures of
``undulate plot``), writes ``DOCS/reproduction_summary.csv`` (every run of every sweep, one row
each, with its sweep and its honesty label) and a side-by-side figure of <V>(omega) against the
paper's statements, ``DOCS/figures/reproduction/mean_velocity_vs_paper.png``. Raw HDF5 stays under
RUNS (not committed). The wall time of each sweep is printed and stored in
``DOCS/reproduction_timing.csv``.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from dem_core.configuration.presets import bundled_root
from dem_core.measurement.minimum_model import natural_frequency

from ..common.outputs import ReplaceError, refuse_fewer_rows, require_runs
from .plots import PlotError, plot_sweep
from .run_file import SUMMARY_COLUMNS
from .sweep import load_sweep, run_sweep, write_text_atomic

REPRO_DIR = bundled_root() / "sweeps" / "repro"
#: Sweeps in the order they run (cheap anchors first).
SWEEPS = (
    "paper_high", "paper_jam", "paper_low", "paper_dense", "paper_transit", "small_grid",
)

# The paper's findings (its Sec. IV and conclusions) as numbers for the comparison figure.
PAPER_LOW_PHI = {"omega": (1.0, 10.0, 1000.0), "mean_velocity": (3.0e-4, 3.0e-4, 1.5e-4)}
PAPER_HIGH_LOW_OMEGA = (1.0e-3, 1.0e-2)  # <V> at omega <= 1-10 rad/s, phi > 0.806
PAPER_PEAK_OMEGA = 100.0  # "peak at omega ~ 10^2 rad/s", up to 3 orders above the low-omega <V>


def read_summary(path: Path) -> list[dict[str, Any]]:
    """Rows of a sweep's summary.csv (numbers parsed)."""
    rows = []
    with open(path, newline="", encoding="utf-8") as f:
        for r in csv.DictReader(f):
            out: dict[str, Any] = {}
            for k, v in r.items():
                try:
                    out[k] = float(v)
                except (TypeError, ValueError):
                    out[k] = v
            rows.append(out)
    return rows


def plot_against_paper(rows: Sequence[Mapping[str, Any]], path: Path, omega_0: float) -> Path:
    """<V>(omega) of every sinusoid run, paper and reduced domains, beside the paper's values."""
    from ..common.figures import colormap, subplots

    fig, axes = subplots(1, 2, figsize=(12, 4.8), sharey=True)
    panels = (("paper", "paper domain (0.4 m box, Table III counts)"),
              ("small", "REDUCED domain (small preset, 0.12 x 0.08 m)"))  # fmt: skip
    cmap = colormap("viridis")
    for ax, (preset, title) in zip(axes, panels, strict=True):
        mine = [r for r in rows if r["preset"] == preset and r["policy"] == "sinusoid"]
        keys = sorted({(r["packing_fraction"], r["F0"], r["sweep"]) for r in mine})
        phis = sorted({k[0] for k in keys})
        for phi, F0, sweep in keys:
            rs = sorted((r for r in mine if (r["packing_fraction"], r["F0"], r["sweep"])
                         == (phi, F0, sweep)), key=lambda r: r["omega"])  # fmt: skip
            c = cmap(0.5 if len(phis) == 1 else phis.index(phi) / (len(phis) - 1))
            capped = all(str(r["time_capped"]) == "True" for r in rs)
            label = f"phi {phi:g}, F0 {F0:g} N" + (" (capped)" if capped else "")
            ax.plot([r["omega"] for r in rs], [max(r["mean_velocity"], 1e-7) for r in rs],
                    "o-" if F0 <= 1.0 else "s--", color=c, ms=4, lw=1, label=label)  # fmt: skip
        ax.plot(PAPER_LOW_PHI["omega"], PAPER_LOW_PHI["mean_velocity"], "k-", lw=3, alpha=0.35,
                label="paper, phi < 0.806")  # fmt: skip
        ax.fill_between([1.0, 10.0], *PAPER_HIGH_LOW_OMEGA, color="r", alpha=0.2,
                        label="paper, phi > 0.806, omega <= 10")  # fmt: skip
        ax.axvline(PAPER_PEAK_OMEGA, color="r", ls=":", lw=1, label="paper's peak (~10^2)")
        ax.axvline(omega_0, color="k", ls="--", lw=0.8, label=f"omega_0 = {omega_0:.0f}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("omega (rad/s)")
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=6, ncol=2)
    axes[0].set_ylabel("<V> (m/s)")
    fig.suptitle(
        "mean velocity of the intruder vs omega: ours (markers) and the paper's statements "
        "(shaded); time-capped runs measure <V> over the cap", fontsize=9,
    )  # fmt: skip
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


def reproduce(
    runs: str | Path = "runs/repro",
    docs: str | Path = "docs",
    only: Sequence[str] | None = None,
    workers: int | None = None,
    plots_only: bool = False,
) -> list[dict[str, Any]]:
    """Run, plot and summarise the reproduction sweeps; returns the combined rows."""
    runs, docs = Path(runs), Path(docs)
    figures = docs / "figures" / "reproduction"
    names = list(only) if only else list(SWEEPS)
    timing = []
    if plots_only:
        require_runs(runs, names)
        rows = [r for n in SWEEPS if (runs / n / "summary.csv").is_file()
                for r in read_summary(runs / n / "summary.csv")]  # fmt: skip
        refuse_fewer_rows(docs / "reproduction_summary.csv", len(rows))
    for name in names:
        sweep = load_sweep(REPRO_DIR / f"{name}.yaml")
        if not plots_only:
            t0 = time.perf_counter()
            result = run_sweep(sweep, runs / name, workers=workers, progress=False)
            timing.append({"sweep": name, "runs": len(result.rows), "computed": result.computed,
                           "wall_s": round(time.perf_counter() - t0, 1)})  # fmt: skip
            print(f"reproduce: {name}: {result.computed} computed, {result.skipped} kept, "
                  f"{time.perf_counter() - t0:.0f} s")  # fmt: skip
        try:
            for p in plot_sweep(runs / name, figures / name):
                print(f"wrote {p}")
        except PlotError as exc:  # e.g. every run of this sweep failed: say so, go on
            print(f"reproduce: {name}: no figures: {exc}", file=sys.stderr)
    rows: list[dict[str, Any]] = []
    for name in SWEEPS:
        path = runs / name / "summary.csv"
        if path.is_file():
            rows += [{"sweep": name, **r} for r in read_summary(path)]
    refuse_fewer_rows(docs / "reproduction_summary.csv", len(rows))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=["sweep", *SUMMARY_COLUMNS, "label"], extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    write_text_atomic(docs / "reproduction_summary.csv", buf.getvalue())
    if timing:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=["sweep", "runs", "computed", "wall_s"])
        w.writeheader()
        w.writerows(timing)
        write_text_atomic(docs / "reproduction_timing.csv", buf.getvalue())
    if rows:
        omega_0 = natural_frequency("paper").omega_0
        print(f"wrote {plot_against_paper(rows, figures / 'mean_velocity_vs_paper.png', omega_0)}")
    print(f"wrote {docs / 'reproduction_summary.csv'} ({len(rows)} runs)")
    return rows


def build_parser() -> argparse.ArgumentParser:
    from ..common.cli_args import OneLineParser, integer

    p = OneLineParser(prog="undulate reproduce", description=__doc__.split("\n")[0])
    p.add_argument("--runs", default="runs/repro", help="run directory (HDF5, resumable)")
    p.add_argument("--docs", default="docs", help="where the figures and the CSV go")
    p.add_argument("--only", nargs="+", choices=SWEEPS, help="a subset of the sweeps")
    p.add_argument("--workers", type=integer(0), default=None, help="local worker processes")
    p.add_argument("--plots-only", action="store_true", help="redraw from existing runs")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        reproduce(args.runs, args.docs, args.only, args.workers, args.plots_only)
    except ReplaceError as exc:
        print(f"undulate reproduce: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
