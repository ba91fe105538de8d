"""The ``undulate`` command line.

    undulate sweep SWEEP --out DIR [--scheduler ADDRESS] [--workers N] [--no-progress]
    undulate plot DIR [--figures FIGDIR]
    undulate run --preset small --phi 0.807 --omega 125 --F0 0.8 --time-cap 0.3 --out run.h5
    undulate omega0 [--preset paper] [--overlap 0]
    undulate presets                              (the bundled presets, sweeps and PPO configs)
    undulate schema {config,sweep,train,packing-protocol,env} [--out FILE [--overwrite]]
    undulate --version
    undulate train ... / undulate evaluate ...     (PPO; provided by agents.rl.train /
    agents.rl.evaluate) undulate reproduce [--only NAME ...]          (the reproduction report;
    agents.sweeps.reproduce) undulate basal-study [--only NAME ...]        (the basal-rule study;
    agents.sweeps.basal_study)

``sweep`` is resumable: rerun the same command after a crash and only the missing runs are
computed. ``--scheduler`` sends the runs to a Dask distributed scheduler instead of local processes.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dem_core.configuration.config import BASAL_RULES
from dem_core.configuration.run_defaults import (
    CONTACT_EVERY,
    JAM_MIN_PROGRESS,
    JAM_WINDOW,
    SAMPLE_EVERY,
    TIME_CAP,
)
from dem_core.support.schema import MAX_SEED

from .common.cli_args import OneLineParser, integer, number


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    from .sweeps.run import code_version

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
    from .sweeps.sweep import SweepError, load_sweep, run_sweep

    try:
        sweep = load_sweep(args.config)
        if args.time_cap is not None:
            from dataclasses import replace

            sweep = replace(sweep, time_cap=args.time_cap)
            sweep.specs()  # validates the new cap like the file's
        result = run_sweep(
            sweep, args.out, scheduler=args.scheduler, workers=args.workers,
            cache_dir=args.cache_dir, progress=not args.no_progress, overwrite=args.overwrite,
            connect_timeout=args.connect_timeout, extend=args.extend,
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
    from .sweeps.plots import PlotError, plot_sweep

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
    """tqdm bars on stderr for :func:`agents.sweeps.run.execute`'s progress (packing, then run)."""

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


#: What the run summary's columns mean (those of agents.sweeps.metrics carry their unit there).
_MEANINGS: dict[str, tuple[str, str]] = {
    "run_id": ("", "run identifier (the file name without .h5)"),
    "preset": ("", "preset or config file"), "packing_fraction": ("-", "packing fraction phi"),
    "omega": ("rad/s", "drive angular frequency"), "F0": ("N", "drive amplitude"),
    "seed": ("", "packing seed"), "policy": ("", "forcing policy"),
    "basal_rule": ("", "basal friction rule"),
    "intruder_basal_rule": ("", "the intruder's basal friction rule"),
    "packing_basal_rule": ("", "rule of the packing"),
    "initial_speed": ("m/s", "intruder's initial velocity along +x"),
    "outcome": ("", "reached x_f, jammed, time_cap or error"),
    "reduced_domain": ("", "not the paper's box (a reduced domain)"),
    "time_cap": ("s", "physical time cap"), "time_capped": ("", "ended by the time cap"),
    "delta_s": ("", "net displacement of the intruder"),
    "delta_s_path": ("", "path length of the intruder"), "delta_x": ("", "displacement along x"),
    "delta_t": ("", "duration of the run"), "mean_velocity": ("", "<V> = delta_s / delta_t"),
    "mean_velocity_path": ("", "path length / delta_t"),
    "first_breakout_time": ("", "time of the intruder's first step above v' (NaN: never)"),
    "unheld_fraction": ("", "fraction of steps the intruder was not held"),
    "max_speed_per_step": ("", "the intruder's largest speed at any step"),
    "fast_sample_fraction": ("", "fraction of samples above v'"),
    "n_bursts": ("", "runs of consecutive samples above v'"),
    "mean_burst_duration": ("", "mean duration of a burst"),
    "W_applied": ("", "mean power of the drive on the intruder"),
    "W_res": ("", "mean power of the resultant force on the intruder"),
    "W_diss": ("", "W_res - W_applied (negative: dissipated)"),
    "drag_x": ("", "time-averaged contact force along x"),
    "mean_grain_contacts": ("", "grain-grain contacts within 2.5 d_int, mean"),
    "mean_local_packing_fraction": ("", "packing fraction within 2.5 d_int, mean"),
    "mean_Z": ("", "coordination number within 2 d_int, mean"),
    "energy_balance_error": ("", "energy ledger error / drive work"),
    "n_bodies": ("", "bodies (grains + intruder)"), "steps": ("", "DEM steps"),
    "wall_time_s": ("s", "wall-clock time of the run (packing excluded)"),
    "particle_steps_per_s": ("1/s", "throughput: bodies x steps / wall time"),
    "code_version": ("", "code version"), "error": ("", "why the run failed"),
    "file": ("", "HDF5 file"),
}  # fmt: skip


def _readable_unit(unit: str | None) -> str:
    """H5MD's "m s-1" as "m/s"; "1" (dimensionless) as "-"."""
    if unit is None:
        return ""
    if unit == "1":
        return "-"
    num = [u for u in unit.split() if not u.endswith("-1")]
    den = [u[:-2] for u in unit.split() if u.endswith("-1")]
    return " ".join(num) + ("/" + " ".join(den) if den else "")


def summary_table(row: dict[str, Any]) -> str:
    """The run summary as a table: name (the summary.csv column), value, unit, meaning; then one
    line naming the basal rule that ran and where to read how it compares with the paper."""
    from .sweeps.metrics import METRIC_UNITS

    head = f"run {row.get('run_id', '')} -> {row.get('file') or '(not written)'}"
    lines = [f"{head} (code {row.get('code_version', '?')})",
             f"{'name':<28} {'value':>16}  {'unit':<6} meaning"]  # fmt: skip
    for key, value in row.items():
        if key in ("run_id", "file", "code_version") or (key == "error" and not value):
            continue
        unit, meaning = _MEANINGS.get(key, ("", ""))
        if key in METRIC_UNITS:
            unit = _readable_unit(METRIC_UNITS[key])
        if isinstance(value, bool):
            text = "yes" if value else "no"
        elif isinstance(value, float):
            text = f"{value:.6g}"
        else:
            text = str(value) if value != "" else "-"
        lines.append(f"{key:<28} {text:>16}  {unit:<6} {meaning}".rstrip())
    if row.get("basal_rule"):
        from .sweeps.verdict import rule_line

        lines.append(rule_line(str(row["basal_rule"]), row.get("intruder_basal_rule") or None))
    return "\n".join(lines)


def checkpoint_dir_for(out: Path) -> Path:
    """The default checkpoint folder of a run file: ``run.h5`` -> ``run.checkpoints``."""
    return out.with_suffix(".checkpoints")


class _StopFlag:
    """SIGTERM / SIGINT ask the run to stop at its next checkpoint opportunity (a checkpoint is
    written first); a second SIGINT interrupts at once, as usual."""

    def __init__(self) -> None:
        self.requested = False
        self._old: dict[int, Any] = {}

    def __call__(self) -> bool:
        return self.requested

    def _handle(self, signum, frame) -> None:
        import signal

        if self.requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.requested = True
        print("undulate run: stopping at the next step boundary, after a checkpoint (again: "
              "Ctrl-C to stop at once)", file=sys.stderr)  # fmt: skip

    def __enter__(self) -> _StopFlag:
        import signal

        for sig in (signal.SIGTERM, signal.SIGINT):
            with contextlib.suppress(ValueError):  # not the main thread: no handler
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        import signal

        for sig, old in self._old.items():
            signal.signal(sig, old)


def _run(args: argparse.Namespace) -> int:
    import json

    from .sweeps.checkpoint import CheckpointError, Checkpointing
    from .sweeps.run import RunInterrupted, RunSpec, execute
    from .sweeps.run_file import validate_run_file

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
            intruder_basal_rule=args.intruder_basal_rule,
            initial_speed=args.initial_speed, sample_every=args.sample_every,
            contact_every=args.contact_every,
        )  # fmt: skip
        # the preset, its overrides, the rules and the packing fraction, resolved and checked
        # once (execute uses the same scenario)
        cache_root = spec.scenario.cache_path.parent
        from dem_core.preparation.cache import check_cache_dir

        out = Path(args.out or f"{spec.run_id}.h5")
        if args.resume and args.no_checkpoint:
            raise ValueError("--resume: needs checkpoints; drop --no-checkpoint")
        if args.resume and not args.overwrite and out.exists():
            row = validate_run_file(out, spec)
            if row is not None:  # resuming a run that has finished: nothing left to do
                print(summary_table(row))
                print(f"undulate run: {out} is already finished (--resume had nothing to do)",
                      file=sys.stderr)  # fmt: skip
                return 1 if row.get("outcome") == "error" else 0
        check_output_file(out, args.overwrite)
        check_cache_dir(cache_root)
        checkpoint = None
        if not args.no_checkpoint:
            explicit = args.checkpoint_every is not None or args.checkpoint_minutes is not None
            checkpoint = Checkpointing(
                directory=str(Path(args.checkpoint_dir) if args.checkpoint_dir
                              else checkpoint_dir_for(out)),
                every=args.checkpoint_every,
                minutes=(args.checkpoint_minutes if args.checkpoint_minutes is not None
                         else None if args.checkpoint_every is not None else 10.0),
                # asked for: keep the final state, so a longer cap can continue from it
                final=True if explicit else None,
            )  # fmt: skip
    except (ValueError, TypeError) as exc:
        print(f"undulate run: {exc}", file=sys.stderr)
        return 2
    bars = None if args.no_progress else _Bars()
    try:
        with _StopFlag() as stop:
            row = execute(spec, out, progress=bars, checkpoint=checkpoint, resume=args.resume,
                          should_stop=stop)  # fmt: skip
    except CheckpointError as exc:
        print(f"undulate run: {exc}", file=sys.stderr)
        return 2
    except RunInterrupted as exc:
        print(f"undulate run: {exc}; continue with the same command and --resume",
              file=sys.stderr)  # fmt: skip
        return 3
    finally:
        if bars is not None:
            bars.close()
    print(summary_table(row))
    if row.get("outcome") == "error":
        # The run blew up: say why here (not only in the file) and fail, so that no script
        # takes it for a result.
        print(f"undulate run: the run failed: {row.get('error')} (partial run kept in {out})",
              file=sys.stderr)  # fmt: skip
        return 1
    return 0


def _presets(args: argparse.Namespace) -> int:
    from dem_core.configuration.presets import KINDS, bundled_root, names

    print(f"bundled configurations in {bundled_root()}")
    for kind, use in zip(KINDS, ("load_config / --preset", "undulate sweep", "undulate train"),
                         strict=True):  # fmt: skip
        print(f"  {kind:<7} ({use}): {', '.join(names(kind))}")
    return 0


def _omega0(args: argparse.Namespace) -> int:
    from dem_core.measurement.minimum_model import natural_frequency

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


def schemas() -> dict[str, Any]:
    """The JSON Schema of each input file kind, by name (``undulate schema KIND``)."""
    from dem_core.configuration.config import SimulationConfig
    from dem_core.preparation.packing import PackingProtocol
    from dem_core.support.schema import arguments_model, json_schema
    from undulate_env.task import ARGUMENT_RULES, TaskSpec

    from .rl.train import json_schema as train_schema
    from .sweeps.sweep import sweep_file_model

    return {
        "config": lambda: json_schema(SimulationConfig, "undulate simulation config"),
        "sweep": lambda: json_schema(sweep_file_model(), "undulate sweep file"),
        "train": train_schema,
        "packing-protocol": lambda: json_schema(
            arguments_model(PackingProtocol, {}), "undulate packing protocol"
        ),
        "env": lambda: json_schema(arguments_model(TaskSpec, ARGUMENT_RULES), "env keywords"),
    }


def _schema(args: argparse.Namespace) -> int:
    import json

    if args.out is not None:
        try:
            check_output_file(Path(args.out), args.overwrite)
        except ValueError as exc:
            print(f"undulate schema: {exc}", file=sys.stderr)
            return 2
    text = json.dumps(schemas()[args.kind](), indent=2) + "\n"
    if args.out is None:
        sys.stdout.write(text)
    else:
        from dem_core.support.files import write_text_atomic

        write_text_atomic(args.out, text)
        print(f"wrote {args.out}")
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
    "train": "agents.rl.train", "evaluate": "agents.rl.evaluate",
    "reproduce": "agents.sweeps.reproduce", "basal-study": "agents.sweeps.basal_study",
}  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="undulate", description="Sweeps, plots and runs of the undulatory-intruder DEM."
    )
    p.add_argument("--version", action=_VersionAction,
                   help="print the package and code version, then exit")  # fmt: skip
    sub = p.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    s = sub.add_parser("sweep", help="run or resume a YAML sweep; one HDF5 file per run")
    s.add_argument("config", help="sweep YAML file, or a bundled sweep's name (quick, paper, "
                   "repro/..., basal/...; the list: undulate presets)")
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
    s.add_argument("--extend", action="store_true",
                   help="allow OUT to hold the same sweep with another time cap (--time-cap): "
                        "each run continues from the state its shorter run kept at its cap "
                        "(checkpoint: {final: true} in the sweep file) instead of the start")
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
    s.add_argument("--seed", type=integer(0, MAX_SEED), default=0,
                   help="packing seed (default 0)")
    s.add_argument("--policy", default="sinusoid", choices=("sinusoid", "constant", "after_jam"),
                   help="forcing policy (default sinusoid: the paper's Eq. 3)")
    s.add_argument("--time-cap", type=number(0, lo_open=True, unit="s"), default=TIME_CAP,
                   help=f"physical time cap, s (default {TIME_CAP:g})")
    s.add_argument("--jam-window", type=number(0, lo_open=True, unit="s"), default=JAM_WINDOW,
                   help="jammed: no progress of --jam-min-progress in this time, s "
                        f"(default {JAM_WINDOW:g})")  # fmt: skip
    s.add_argument("--jam-min-progress", type=number(0, unit="m"), default=JAM_MIN_PROGRESS,
                   help=f"progress that resets the jam window, m (default {JAM_MIN_PROGRESS:g})")
    s.add_argument("--cache-dir", default=None,
                   help="packing cache directory (default: $UNDULATE_CACHE_DIR or ~/.cache)")
    s.add_argument(
        "--packing-protocol",
        default="{}",
        help="JSON of PackingProtocol fields, e.g. '{\"relax_steps\": 2000}'",
    )
    s.add_argument(
        "--basal-rule", default="coulomb", choices=BASAL_RULES,
        help="basal friction rule: coulomb (default, dt-independent), stop (the paper's sentence "
        "as written), stop_end_of_step, coulomb_before_drive (the hold tested before the drive "
        "is added); described in `python -m pydoc dem_core.engine.integrator`",
    )  # fmt: skip
    s.add_argument(
        "--intruder-basal-rule", default=None, choices=BASAL_RULES,
        help="the intruder's own basal rule (default: --basal-rule for every body), e.g. "
        "--basal-rule stop --intruder-basal-rule coulomb",
    )  # fmt: skip
    s.add_argument(
        "--packing-basal-rule", default=None, choices=BASAL_RULES,
        help="rule the packing is prepared under (default: the run's)",
    )  # fmt: skip
    s.add_argument(
        "--initial-speed", type=number(unit="m/s"), default=0.0,
        help="the intruder's initial velocity along +x, m/s (default 0: released from rest)",
    )  # fmt: skip
    s.add_argument(
        "--sample-every", type=integer(1), default=SAMPLE_EVERY,
        help=f"steps between samples of the intruder (default {SAMPLE_EVERY} = 0.4 ms at "
        "dt = 3.2e-6 s)",
    )  # fmt: skip
    s.add_argument(
        "--contact-every", type=integer(1), default=CONTACT_EVERY,
        help=f"steps between samples of the near-intruder observables (default {CONTACT_EVERY} "
        "= 1.2 ms; "
        "each costs about a kernel step of the whole system)",
    )  # fmt: skip
    s.add_argument("--out", default=None, help="HDF5 file (default: <run_id>.h5)")
    s.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    s.add_argument("--no-progress", action="store_true", help="no progress bars on stderr")
    s.add_argument(
        "--checkpoint-every", type=number(0, lo_open=True, unit="s"), default=None,
        help="write a checkpoint every this much physical time, s (default: by wall time only)",
    )  # fmt: skip
    s.add_argument(
        "--checkpoint-minutes", type=number(0, lo_open=True, unit="min"), default=None,
        help="write a checkpoint every this many wall-clock minutes (default 10; with "
        "--checkpoint-every alone: by physical time only)",
    )  # fmt: skip
    s.add_argument(
        "--checkpoint-dir", default=None,
        help="checkpoint folder (default: --out with the suffix .checkpoints); runs that differ "
        "only in --time-cap can share one, so a longer cap continues a shorter run",
    )  # fmt: skip
    s.add_argument("--no-checkpoint", action="store_true", help="write no checkpoints")
    s.add_argument(
        "--resume", action="store_true",
        help="continue from the newest intact checkpoint in the checkpoint folder (from the "
        "start if it has none); refused if it was made with other settings",
    )  # fmt: skip
    s.set_defaults(func=_run)

    s = sub.add_parser("omega0", help="the minimum model's natural frequency (paper Sec. IV E; "
                       "`python -m pydoc dem_core.measurement.minimum_model`)")
    s.add_argument("--preset", default="paper", help="preset name or config YAML (default paper)")
    s.add_argument("--overlap", type=number(0, unit="m"), default=0.0,
                   help="grain-grain overlap at which k_contact is evaluated, m (default 0)")
    s.set_defaults(func=_omega0)

    s = sub.add_parser("presets", help="list the bundled presets, sweeps and training configs")
    s.set_defaults(func=_presets)
    s = sub.add_parser("schema", help="JSON Schema of an input file, for editors to check YAML")
    s.add_argument("kind", choices=("config", "sweep", "train", "packing-protocol", "env"),
                   help="which input: config, sweep, train, packing-protocol, env (keywords)")
    s.add_argument("--out", default=None, help="write it to this file (default: stdout)")
    s.add_argument("--overwrite", action="store_true", help="replace --out if it exists")
    s.set_defaults(func=_schema)

    for name, module in _DELEGATED.items():
        s = sub.add_parser(name, help=f"see undulate {name} --help", add_help=False)
        s.set_defaults(func=None, module=module)
    return p


def _dispatch(argv: list[str]) -> int:
    if argv and argv[0] in _DELEGATED:
        return _delegate(_DELEGATED[argv[0]], argv[1:])
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


def main(argv: Sequence[str] | None = None) -> int:
    from dem_core.support.files import is_write_error, write_error_line, write_errors_as_exceptions

    argv = list(sys.argv[1:] if argv is None else argv)
    write_errors_as_exceptions()  # a size limit: an error with the path, not a killed process
    try:
        return _dispatch(argv)
    except BrokenPipeError:
        # `undulate plot DIR | head`: the reader has gone; say nothing more on that pipe
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as exc:
        if not is_write_error(exc) and "write" not in str(exc).lower():
            raise
        print(f"undulate: a write failed: {write_error_line(exc)}", file=sys.stderr)
        return 1



if __name__ == "__main__":
    sys.exit(main())
