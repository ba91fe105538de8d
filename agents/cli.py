"""The ``undulate`` command line.

    undulate sweep CONFIG.yaml --out DIR [--scheduler ADDRESS] [--workers N] [--no-progress]
    undulate plot DIR [--figures FIGDIR]
    undulate run --preset small --phi 0.807 --omega 125 --F0 0.8 --time-cap 0.3 --out run.h5
    undulate omega0 [--preset paper] [--overlap 0]
    undulate --version
    undulate train ... / undulate evaluate ...     (PPO; provided by agents.train / agents.evaluate)
    undulate reproduce [--only NAME ...]          (the reproduction report; agents.reproduce)
    undulate basal-study [--only NAME ...]        (the basal-rule study; agents.basal_study)

``sweep`` is resumable: rerun the same command after a crash and only the missing runs are
computed. ``--scheduler`` sends the runs to a Dask distributed scheduler instead of local processes.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dem_core.config import BASAL_RULES

from .cli_args import OneLineParser, integer, number


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    from .run import code_version

    try:
        dist = version("undulate")
    except PackageNotFoundError:  # run from a checkout that was never installed
        dist = "not installed"
    return f"undulate {dist} (code {code_version()})"


class _VersionAction(argparse.Action):
    """``--version``, computed only when asked for (the code version runs git)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, help=None) -> None:
        super().__init__(option_strings, dest=dest, default=argparse.SUPPRESS, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        print(_version())
        parser.exit()


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import SweepError, load_sweep, run_sweep

    try:
        sweep = load_sweep(args.config)
        if args.time_cap is not None:
            from dataclasses import replace

            sweep = replace(sweep, time_cap=args.time_cap)
            sweep.specs()  # validates the new cap like the file's
        result = run_sweep(
            sweep, args.out, scheduler=args.scheduler, workers=args.workers,
            cache_dir=args.cache_dir, progress=not args.no_progress, overwrite=args.overwrite,
            connect_timeout=args.connect_timeout,
        )  # fmt: skip
    except (SweepError, ValueError) as exc:
        print(f"undulate sweep: {exc}", file=sys.stderr)
        return 2
    print(
        f"{result.computed} run(s) computed, {result.skipped} skipped (already finished), "
        f"{len(result.failed)} failed, in {result.wall_time_s:.1f} s"
    )
    for run_id, reason in result.failed:
        print(f"failed: {run_id}: {reason}", file=sys.stderr)
    return 1 if result.failed else 0


def _plot(args: argparse.Namespace) -> int:
    from .plots import PlotError, plot_sweep

    try:
        written = plot_sweep(args.dir, args.figures)
    except PlotError as exc:
        print(f"undulate plot: {exc}", file=sys.stderr)
        return 1
    for p in written:
        print(f"wrote {p}")
    return 0 if written else 1


def check_output_file(path: Path, overwrite: bool) -> None:
    """Refuse (ValueError) an output file that exists (unless ``overwrite``), is a directory, or
    whose folder cannot be created or written: checked before the run, not after it."""
    if path.is_dir():
        raise ValueError(f"--out {path}: is a directory; give a file name")
    if path.exists() and not overwrite:
        raise ValueError(f"--out {path}: exists; pass --overwrite to replace it")
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"--out {path}: cannot create its folder: {exc}") from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"--out {path}: its folder {parent} is not writable")


class _Bars:
    """tqdm bars on stderr for :func:`agents.run.execute`'s progress (packing, then run)."""

    def __init__(self) -> None:
        self.bars: dict[str, Any] = {}

    def __call__(self, stage: str, done: float, total: float) -> None:
        from tqdm import tqdm

        bar = self.bars.get(stage)
        if bar is None:
            desc, unit, scale = (
                ("preparing packing", " steps", 1.0) if stage == "packing"
                else ("run", " ms", 1e3)
            )  # fmt: skip
            bar = self.bars[stage] = tqdm(
                total=round(total * scale, 3), desc=desc, unit=unit, file=sys.stderr,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f}{unit} "
                "[{elapsed}<{remaining}]",
            )  # fmt: skip
            bar.scale = scale
        bar.update(round(done * bar.scale, 3) - bar.n)

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()


def _run(args: argparse.Namespace) -> int:
    import json

    from .run import RunSpec, execute

    try:
        try:
            protocol = json.loads(args.packing_protocol)
        except json.JSONDecodeError as exc:
            raise ValueError(f"--packing-protocol: not valid JSON: {exc}") from None
        if not isinstance(protocol, dict):
            raise ValueError(f"--packing-protocol: got {protocol!r}; must be a JSON object")
        spec = RunSpec(
            packing_fraction=args.phi, omega=args.omega, F0=args.F0, seed=args.seed,
            preset=args.preset, policy=args.policy, time_cap=args.time_cap,
            jam_window=args.jam_window, jam_min_progress=args.jam_min_progress,
            packing_protocol=protocol, cache_dir=args.cache_dir,
            basal_rule=args.basal_rule, packing_basal_rule=args.packing_basal_rule,
            initial_speed=args.initial_speed,
        )  # fmt: skip
        spec.config()
        try:
            spec.protocol()
        except TypeError as exc:
            raise ValueError(f"--packing-protocol: {exc}") from None
        from dem_core.cache import resolve_packing_fraction

        resolve_packing_fraction(spec.config(), spec.packing_fraction)
        out = Path(args.out or f"{spec.run_id}.h5")
        check_output_file(out, args.overwrite)
    except (ValueError, TypeError) as exc:
        print(f"undulate run: {exc}", file=sys.stderr)
        return 2
    bars = None if args.no_progress else _Bars()
    try:
        row = execute(spec, out, progress=bars)
    finally:
        if bars is not None:
            bars.close()
    for k, v in row.items():
        print(f"{k:>28}: {v}")
    if row.get("outcome") == "error":
        # The run blew up: say why here (not only in the file) and fail, so that no script
        # takes it for a result.
        print(f"undulate run: the run failed: {row.get('error')} (partial run kept in {out})",
              file=sys.stderr)  # fmt: skip
        return 1
    return 0


def _omega0(args: argparse.Namespace) -> int:
    from dem_core.minimum_model import natural_frequency

    try:
        m = natural_frequency(args.preset, args.overlap)
    except ValueError as exc:  # ConfigError included: an unknown preset
        print(f"undulate omega0: {exc}", file=sys.stderr)
        return 2
    print(
        f"omega_0 = sqrt(k_eff / m_int) = {m.omega_0:.2f} rad/s ({m.frequency_hz:.2f} Hz); "
        f"k_contact = {m.k_contact:.1f} N/m at overlap {m.overlap:g} m, "
        f"k_eff = {m.k_eff:.2f} N/m, m_int = {m.m_int * 1e3:.3f} g"
    )
    return 0


def _delegate(module: str, argv: Sequence[str]) -> int:
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name != module:
            raise
        print(f"undulate: {module} is not available yet (PPO training/evaluation)", file=sys.stderr)
        return 2
    return int(mod.main(list(argv)) or 0)


#: Subcommands with their own parser, in their own module.
_DELEGATED = {
    "train": "agents.train", "evaluate": "agents.evaluate", "reproduce": "agents.reproduce",
    "basal-study": "agents.basal_study",
}  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="undulate", description="Sweeps, plots and runs of the undulatory-intruder DEM."
    )
    p.add_argument("--version", action=_VersionAction,
                   help="print the package and code version, then exit")  # fmt: skip
    sub = p.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    s = sub.add_parser("sweep", help="run or resume a YAML sweep; one HDF5 file per run")
    s.add_argument("config", help="sweep YAML, e.g. configs/sweeps/quick.yaml")
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--scheduler", default=None,
                   help="Dask scheduler address, e.g. tcp://host:8786 (default: local processes)")
    s.add_argument("--connect-timeout", type=number(0, lo_open=True, unit="s"), default=30.0,
                   help="seconds to wait for --scheduler before giving up (default 30)")
    s.add_argument("--workers", type=integer(0), default=None,
                   help="local worker processes (0: inline; default: the sweep file's)")
    s.add_argument("--time-cap", type=number(0, lo_open=True, unit="s"), default=None,
                   help="override the physical time cap of every run (s)")
    s.add_argument("--cache-dir", default=None,
                   help="packing cache directory (default: $UNDULATE_CACHE_DIR or ~/.cache)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--overwrite", action="store_true",
                   help="allow OUT to hold a sweep with other settings: its sweep.yaml is "
                        "replaced (runs it no longer names are kept but not used)")
    s.set_defaults(func=_sweep)

    s = sub.add_parser("plot", help="draw the paper's figures of one sweep directory")
    s.add_argument("dir", help="sweep output directory (the runs its sweep.yaml names)")
    s.add_argument("--figures", default=None, help="figure directory (default: DIR/figures)")
    s.set_defaults(func=_plot)

    s = sub.add_parser("run", help="one run, written to one HDF5 file")
    s.add_argument("--preset", default="small", help="preset name or config YAML (default small)")
    s.add_argument("--phi", type=number(0, lo_open=True, hi=1), required=True,
                   help="packing fraction (a key of the preset's packings table)")
    s.add_argument("--omega", type=number(0, unit="rad/s"), default=125.0,
                   help="drive angular frequency, rad/s (default 125)")
    s.add_argument("--F0", type=number(0, unit="N"), default=0.8,
                   help="drive amplitude, N (default 0.8)")
    s.add_argument("--seed", type=integer(0), default=0, help="packing seed (default 0)")
    s.add_argument("--policy", default="sinusoid", choices=("sinusoid", "constant", "after_jam"),
                   help="forcing policy (default sinusoid: the paper's Eq. 3)")
    s.add_argument("--time-cap", type=number(0, lo_open=True, unit="s"), default=0.3,
                   help="physical time cap, s (default 0.3)")
    s.add_argument("--jam-window", type=number(0, lo_open=True, unit="s"), default=1.0,
                   help="jammed: no progress of --jam-min-progress in this time, s (default 1)")
    s.add_argument("--jam-min-progress", type=number(0, unit="m"), default=1.0e-4,
                   help="progress that resets the jam window, m (default 1e-4)")
    s.add_argument("--cache-dir", default=None,
                   help="packing cache directory (default: $UNDULATE_CACHE_DIR or ~/.cache)")
    s.add_argument(
        "--packing-protocol",
        default="{}",
        help="JSON of PackingProtocol fields, e.g. '{\"relax_steps\": 2000}'",
    )
    s.add_argument(
        "--basal-rule", default="coulomb", choices=BASAL_RULES,
        help="basal friction rule (docs/model.md): coulomb (default, dt-independent), stop (the "
        "paper's sentence as written), stop_end_of_step, coulomb_before_drive (the hold tested "
        "before the drive is added)",
    )  # fmt: skip
    s.add_argument(
        "--packing-basal-rule", default=None, choices=BASAL_RULES,
        help="rule the packing is prepared under (default: the run's)",
    )  # fmt: skip
    s.add_argument(
        "--initial-speed", type=number(unit="m/s"), default=0.0,
        help="the intruder's initial velocity along +x, m/s (default 0: released from rest)",
    )  # fmt: skip
    s.add_argument("--out", default=None, help="HDF5 file (default: <run_id>.h5)")
    s.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    s.add_argument("--no-progress", action="store_true", help="no progress bars on stderr")
    s.set_defaults(func=_run)

    s = sub.add_parser("omega0", help="the minimum model's natural frequency (docs/model.md §12)")
    s.add_argument("--preset", default="paper", help="preset name or config YAML (default paper)")
    s.add_argument("--overlap", type=number(0, unit="m"), default=0.0,
                   help="grain-grain overlap at which k_contact is evaluated, m (default 0)")
    s.set_defaults(func=_omega0)

    for name, module in _DELEGATED.items():
        s = sub.add_parser(name, help=f"see undulate {name} --help", add_help=False)
        s.set_defaults(func=None, module=module)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in _DELEGATED:
        return _delegate(_DELEGATED[argv[0]], argv[1:])
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
