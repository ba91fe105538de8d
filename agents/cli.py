"""The ``undulate`` command line.

    undulate sweep CONFIG.yaml --out DIR [--scheduler ADDRESS] [--workers N] [--no-progress]
    undulate plot DIR [--figures FIGDIR]
    undulate run --preset small --phi 0.807 --omega 125 --F0 0.8 --time-cap 0.3 --out run.h5
    undulate omega0 [--preset paper] [--overlap 0]
    undulate train ... / undulate evaluate ...     (PPO; provided by agents.train / agents.evaluate)
    undulate reproduce [--only NAME ...]          (the reproduction report; agents.reproduce)
    undulate basal-study [--only NAME ...]        (the basal-rule study; agents.basal_study)

``sweep`` is resumable: rerun the same command after a crash and only the missing runs are
computed. ``--scheduler`` sends the runs to a Dask distributed scheduler instead of local processes.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from dem_core.config import BASAL_RULES


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import SweepError, load_sweep, run_sweep

    try:
        sweep = load_sweep(args.config)
    except SweepError as exc:
        print(f"undulate sweep: {exc}", file=sys.stderr)
        return 2
    if args.time_cap is not None:
        from dataclasses import replace

        sweep = replace(sweep, time_cap=args.time_cap)
    result = run_sweep(
        sweep, args.out, scheduler=args.scheduler, workers=args.workers,
        cache_dir=args.cache_dir, progress=not args.no_progress,
    )  # fmt: skip
    print(
        f"{result.computed} run(s) computed, {result.skipped} skipped (already finished), "
        f"{len(result.failed)} failed, in {result.wall_time_s:.1f} s"
    )
    return 1 if result.failed else 0


def _plot(args: argparse.Namespace) -> int:
    from .plots import plot_sweep

    written = plot_sweep(args.dir, args.figures)
    for p in written:
        print(f"wrote {p}")
    return 0 if written else 1


def _run(args: argparse.Namespace) -> int:
    import json

    from .run import RunSpec, execute

    try:
        spec = RunSpec(
            packing_fraction=args.phi, omega=args.omega, F0=args.F0, seed=args.seed,
            preset=args.preset, policy=args.policy, time_cap=args.time_cap,
            jam_window=args.jam_window, jam_min_progress=args.jam_min_progress,
            packing_protocol=json.loads(args.packing_protocol), cache_dir=args.cache_dir,
            basal_rule=args.basal_rule, packing_basal_rule=args.packing_basal_rule,
            initial_speed=args.initial_speed,
        )  # fmt: skip
        spec.config()
        spec.protocol()
        from dem_core.cache import resolve_packing_fraction

        resolve_packing_fraction(spec.config(), spec.packing_fraction)
    except (ValueError, TypeError) as exc:
        print(f"undulate run: {exc}", file=sys.stderr)
        return 2
    out = args.out or f"{spec.run_id}.h5"
    row = execute(spec, out)
    for k, v in row.items():
        print(f"{k:>28}: {v}")
    return 0


def _omega0(args: argparse.Namespace) -> int:
    from dem_core.minimum_model import natural_frequency

    m = natural_frequency(args.preset, args.overlap)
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
    p = argparse.ArgumentParser(
        prog="undulate", description="Sweeps, plots and runs of the undulatory-intruder DEM."
    )
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("sweep", help="run or resume a YAML sweep; one HDF5 file per run")
    s.add_argument("config", help="sweep YAML, e.g. configs/sweeps/quick.yaml")
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--scheduler", default=None, help="Dask scheduler address (default: local)")
    s.add_argument("--workers", type=int, default=None, help="local worker processes (0: inline)")
    s.add_argument("--time-cap", type=float, default=None, help="override the time cap (s)")
    s.add_argument("--cache-dir", default=None, help="packing cache directory")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=_sweep)

    s = sub.add_parser("plot", help="draw the paper's figures from a sweep directory")
    s.add_argument("dir", help="sweep output directory")
    s.add_argument("--figures", default=None, help="figure directory (default: DIR/figures)")
    s.set_defaults(func=_plot)

    s = sub.add_parser("run", help="one run, written to one HDF5 file")
    s.add_argument("--preset", default="small")
    s.add_argument("--phi", type=float, required=True, help="packing fraction (a table key)")
    s.add_argument("--omega", type=float, default=125.0, help="rad/s")
    s.add_argument("--F0", type=float, default=0.8, help="N")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--policy", default="sinusoid", choices=("sinusoid", "constant", "after_jam"))
    s.add_argument("--time-cap", type=float, default=0.3, help="physical time cap (s)")
    s.add_argument("--jam-window", type=float, default=1.0, help="s")
    s.add_argument("--jam-min-progress", type=float, default=1.0e-4, help="m")
    s.add_argument("--cache-dir", default=None)
    s.add_argument(
        "--packing-protocol",
        default="{}",
        help="JSON of PackingProtocol fields, e.g. '{\"relax_steps\": 2000}'",
    )
    s.add_argument(
        "--basal-rule", default="coulomb", choices=BASAL_RULES,
        help="basal friction rule (docs/model.md): coulomb (default, dt-independent), stop (the "
        "paper's sentence as written), stop_end_of_step",
    )  # fmt: skip
    s.add_argument(
        "--packing-basal-rule", default=None, choices=BASAL_RULES,
        help="rule the packing is prepared under (default: the run's)",
    )  # fmt: skip
    s.add_argument(
        "--initial-speed", type=float, default=0.0,
        help="the intruder's initial velocity along +x, m/s (default 0: released from rest)",
    )  # fmt: skip
    s.add_argument("--out", default=None, help="HDF5 file (default: <run_id>.h5)")
    s.set_defaults(func=_run)

    s = sub.add_parser("omega0", help="the minimum model's natural frequency (docs/model.md §12)")
    s.add_argument("--preset", default="paper")
    s.add_argument("--overlap", type=float, default=0.0, help="grain-grain overlap (m)")
    s.set_defaults(func=_omega0)

    for name, module in _DELEGATED.items():
        s = sub.add_parser(name, help=f"see {module}", add_help=False)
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
