"""The sweep runner (docs/model.md §13): phi x omega x F0 x seeds (x policies), from YAML.

    sweep = load_sweep("configs/sweeps/quick.yaml")
    result = run_sweep(sweep, "demo_output/quick")                 # local processes
    result = run_sweep(sweep, out, scheduler="tcp://host:8786")    # the same code on Dask

Each run is one HDF5 file ``<run_id>.h5`` in the output directory, written atomically by
:func:`agents.sweeps.run.execute`; run ids are deterministic
(:attr:`agents.sweeps.run.RunSpec.run_id`), so a rerun of the same sweep finds the finished files,
validates them (format, completion flag, the run's key, a content checksum) and skips them: a sweep
killed mid-way resumes where it stopped, recomputes nothing that was finished and never leaves a
half-written ``.h5``. Temporary files of dead writers are removed; a file that fails validation is
moved aside to ``<name>.h5.invalid`` and recomputed.

Runs fan out over any :class:`concurrent.futures.Executor`: a process pool by default (spawned
workers that exit if the sweep process dies), ``Client(address).get_executor()`` of Dask
distributed with ``scheduler``, or one passed in. Missing packings are prepared first, one task
per packing, so that two runs never build the same one. A tqdm bar shows progress; at the end a
summary table is printed and saved (``summary.csv``, ``summary.txt``), with the minimum model's
omega_0 beside the omega at which <V> peaks.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import csv
import functools
import io
import itertools
import math
import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, create_model

from dem_core import code_version
from dem_core.configuration import run_defaults as defaults
from dem_core.configuration.config import match_packing_fraction
from dem_core.configuration.presets import PresetError, resolve
from dem_core.configuration.scenario import is_reduced_domain, run_configs
from dem_core.measurement.minimum_model import natural_frequency
from dem_core.preparation.cache import cached_packing, check_cache_dir
from dem_core.support.files import clean_temp_files, write_errors_as_exceptions, write_text_atomic
from dem_core.support.schema import (
    STRICT,
    AnyMapping,
    Number,
    Strict,
    dataclass_fields,
    field_type,
    validate,
)

from .policies import POLICIES
from .run import RunSpec, execute
from .run_file import SUMMARY_COLUMNS, is_failed, validate_run_file

_AXES = (
    "packing_fractions", "omegas", "F0", "seeds", "policies", "basal_rules",
    "intruder_basal_rules",
)  # fmt: skip
_SCALARS = (
    "time_cap", "sample_every", "contact_every", "control_steps", "histogram_bins",
    "packing_basal_rule", "packing_time_step", "initial_speed",
)  # fmt: skip
_KEYS = (
    "name", "preset", *_AXES, *_SCALARS, "jam", "overrides", "packing_protocol", "workers",
    "checkpoint",
)  # fmt: skip


class SweepError(ValueError):
    """An invalid sweep file: the message names the key."""


@dataclass(frozen=True)
class Sweep:
    """A sweep: the grid axes, the preset and the per-run settings."""

    name: str
    preset: str
    packing_fractions: tuple[float, ...]
    omegas: tuple[float, ...]
    F0: tuple[float, ...]
    seeds: tuple[int, ...] = (0,)
    policies: tuple[str, ...] = ("sinusoid",)
    #: basal rules (docs/model.md): an axis, so one sweep can put the rules side by side
    basal_rules: tuple[str, ...] = ("coulomb",)
    #: the intruder's own rules, an axis too (not given: the run's basal rule for every body)
    intruder_basal_rules: tuple[str, ...] = ()
    time_cap: float = defaults.TIME_CAP
    sample_every: int = defaults.SAMPLE_EVERY
    contact_every: int = defaults.CONTACT_EVERY
    control_steps: int = defaults.CONTROL_STEPS
    histogram_bins: int = defaults.HISTOGRAM_BINS
    packing_basal_rule: str | None = None  # None: each packing prepared under its run's rule
    packing_time_step: float | None = None  # None: each packing prepared at its run's dt
    initial_speed: float = 0.0  # the intruder's initial velocity along +x, m/s
    jam_window: float = defaults.JAM_WINDOW
    jam_min_progress: float = defaults.JAM_MIN_PROGRESS
    overrides: Mapping[str, Any] = field(default_factory=dict)
    packing_protocol: Mapping[str, Any] = field(default_factory=dict)
    workers: int = 2
    #: checkpoints of each run (agents.sweeps.checkpoint.Checkpointing): physical time (s) and
    #: wall-clock minutes between them, and whether each run keeps its state at the time cap so
    #: that the sweep can be extended to a longer cap (None: only runs that checkpointed anyway)
    checkpoint_every: float | None = None
    checkpoint_minutes: float | None = 10.0
    checkpoint_final: bool | None = None

    def specs(self, cache_dir: str | None = None) -> list[RunSpec]:
        """The grid as run specs, in a deterministic order (rule, intruder rule, phi, F0, policy,
        omega, seed)."""
        out: dict[str, RunSpec] = {}
        for rule, irule, phi, F0, policy, omega, seed in itertools.product(
            self.basal_rules, self.intruder_basal_rules or (None,), self.packing_fractions, self.F0,
            self.policies, self.omegas, self.seeds,
        ):  # fmt: skip
            spec = RunSpec(
                packing_fraction=phi, omega=omega, F0=F0,
                seed=seed, preset=self.preset, policy=policy, time_cap=self.time_cap,
                sample_every=self.sample_every, contact_every=self.contact_every,
                control_steps=self.control_steps, jam_window=self.jam_window,
                jam_min_progress=self.jam_min_progress, histogram_bins=self.histogram_bins,
                overrides=dict(self.overrides), packing_protocol=dict(self.packing_protocol),
                cache_dir=cache_dir, basal_rule=rule, packing_basal_rule=self.packing_basal_rule,
                packing_time_step=self.packing_time_step, initial_speed=self.initial_speed,
                intruder_basal_rule=irule,
            )  # fmt: skip
            out.setdefault(spec.run_id, spec)  # constant-angle runs ignore omega: one each
        return list(out.values())

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "preset": self.preset,
            # an axis left empty is not given (the intruder's rules: one rule for every body)
            **{k: list(getattr(self, k)) for k in _AXES if getattr(self, k)},
            **{k: getattr(self, k) for k in _SCALARS},
            "jam": {"window": self.jam_window, "min_progress": self.jam_min_progress},
            "overrides": dict(self.overrides),
            "packing_protocol": dict(self.packing_protocol),
            "workers": self.workers,
            "checkpoint": {"every": self.checkpoint_every, "minutes": self.checkpoint_minutes,
                           "final": self.checkpoint_final},  # fmt: skip
        }

    def checkpointing(self, out: Path, spec: RunSpec) -> dict[str, Any]:
        """The :class:`~agents.sweeps.checkpoint.Checkpointing` of one run, as a mapping (it
        travels to the workers): its folder is keyed by the run's settings without the time cap,
        so that the same point with a longer cap continues from it."""
        return {
            "directory": str(out / CHECKPOINT_DIR / spec.lineage_id),
            "every": self.checkpoint_every, "minutes": self.checkpoint_minutes,
            "final": self.checkpoint_final,
        }  # fmt: skip


#: Ranges and choices of the sweep file's keys (each axis takes its run setting's, from
#: dem_core.configuration.run_defaults); their types are :class:`Sweep`'s annotations.
_RULES: dict[str, dict[str, Any]] = {
    "packing_fractions": defaults.RUN_RULES["packing_fraction"],
    "omegas": defaults.RUN_RULES["omega"],
    "F0": defaults.RUN_RULES["F0"],
    "seeds": defaults.RUN_RULES["seed"],
    "policies": {"choices": POLICIES},
    "basal_rules": defaults.RUN_RULES["basal_rule"],
    "intruder_basal_rules": defaults.RUN_RULES["intruder_basal_rule"],
    **{key: defaults.RUN_RULES[key] for key in ("time_cap", "sample_every", "contact_every",
                                       "control_steps", "histogram_bins", "packing_basal_rule",
                                       "packing_time_step")},
    "workers": {"lo": 0},
}
#: Keys a sweep file must give (the others have :class:`Sweep`'s defaults).
_REQUIRED = ("preset", "packing_fractions", "omegas", "F0", "time_cap")


_JAM_WINDOW = Number(**defaults.RUN_RULES["jam_window"])
_JAM_PROGRESS = Number(**defaults.RUN_RULES["jam_min_progress"])


class Jam(Strict):
    """The stop rule's window (s) and the progress that resets it (m)."""

    window: _JAM_WINDOW = defaults.JAM_WINDOW  # type: ignore[valid-type]
    min_progress: _JAM_PROGRESS = defaults.JAM_MIN_PROGRESS  # type: ignore[valid-type]


class Checkpoint(Strict):
    """Checkpoints of each run: every ``every`` s of physical time and/or ``minutes`` of wall
    time (null: not by that clock); ``final``: keep each run's state at its time cap."""

    every: Number(0.0, lo_open=True, optional=True) = None  # type: ignore[valid-type]
    minutes: Number(0.0, lo_open=True, optional=True) = 10.0  # type: ignore[valid-type]
    final: bool | None = None


@functools.cache
def sweep_file_model() -> type[BaseModel]:
    """The schema of a sweep file: :class:`Sweep`'s fields (``jam`` as one mapping)."""
    fields = dataclass_fields(Sweep, _RULES)
    fields = {
        k: v for k, v in fields.items() if not k.startswith(("jam_", "checkpoint_"))
    }
    fields["name"] = (field_type(str | None), None)
    for key in _REQUIRED:
        fields[key] = (fields[key][0], ...)
    fields["packing_protocol"] = (AnyMapping, {})
    fields["overrides"] = (AnyMapping, {})
    fields["jam"] = (Jam, Jam())
    fields["checkpoint"] = (Checkpoint, Checkpoint())
    return create_model("SweepFile", __config__=STRICT, **fields)


def sweep_from_dict(raw: Mapping[str, Any], name: str = "sweep") -> Sweep:
    """Validate a sweep mapping (see ``configs/sweeps/quick.yaml``) against its schema."""
    checked = validate(sweep_file_model(), raw, SweepError)
    kw = {k: getattr(checked, k) for k in checked.model_fields_set
          if k not in ("jam", "checkpoint")}  # fmt: skip
    kw["name"] = checked.name or name
    kw["jam_window"], kw["jam_min_progress"] = checked.jam.window, checked.jam.min_progress
    ck = checked.checkpoint
    kw["checkpoint_every"], kw["checkpoint_minutes"] = ck.every, ck.minutes
    kw["checkpoint_final"] = ck.final
    sweep = Sweep(**kw)
    try:
        sweep.specs()[0].protocol()  # the packing protocol's fields
        # the preset with its overrides, once per pair of rules (the packing's time step against
        # the contacts too); each packing fraction against its table
        for rule, irule in itertools.product(sweep.basal_rules,
                                             sweep.intruder_basal_rules or (None,)):
            cfg, _ = run_configs(sweep.preset, sweep.overrides,
                                 rules={"rule": rule, "intruder_rule": irule},
                                 packing_basal_rule=sweep.packing_basal_rule,
                                 packing_time_step=sweep.packing_time_step)  # fmt: skip
            for phi in sweep.packing_fractions:
                if match_packing_fraction(cfg.packings, phi, missing=None) is None:
                    raise SweepError(
                        f"packing_fractions: {phi} is not in the preset's packings table")
    except SweepError:
        raise
    except ValueError as exc:
        raise SweepError(str(exc)) from exc
    return sweep


def load_sweep(path: str | os.PathLike[str]) -> Sweep:
    """Read and validate a sweep: a YAML file, or a bundled sweep's name (``quick``, ``paper``)."""
    try:
        path = resolve(path, "sweep")
    except PresetError as exc:
        raise SweepError(str(exc)) from None
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise SweepError(f"{path}: cannot read sweep file: {exc}") from exc
    return sweep_from_dict(raw, name=path.stem)


# ------------------------------------------------------------------------------ files
# ------------------------------------------------------------------------------ executors
def _watch_parent(parent: int) -> None:
    while True:
        if os.getppid() != parent:
            os._exit(3)  # the sweep died: stop rather than finish orphaned work
        time.sleep(0.5)


def _worker_init(parent: int) -> None:
    write_errors_as_exceptions()
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


class InlineExecutor(cf.Executor):
    """Runs each task in the calling process at submit time (``workers = 0``; debugging)."""

    def submit(self, fn, /, *args, **kwargs):
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as exc:
            fut.set_exception(exc)
        return fut


def _prepare(spec: dict[str, Any]) -> str:
    s = RunSpec.from_dict(spec)
    cached_packing(s.scenario)
    return f"phi={s.packing_fraction:g} seed={s.seed}"


@contextlib.contextmanager
def _executor(workers: int, scheduler: str | None, connect_timeout: float = 30.0):
    if scheduler:
        from dask.distributed import Client

        try:
            client = Client(scheduler, timeout=connect_timeout)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            # OSError: nobody listens there (after connect_timeout); ValueError/TypeError: not an
            # address at all. One line, before any run starts.
            raise SweepError(
                f"--scheduler {scheduler}: cannot reach a Dask scheduler within "
                f"{connect_timeout:g} s ({type(exc).__name__}: {exc}); expected e.g. "
                "tcp://HOST:8786 of a running `dask scheduler`"
            ) from None
        try:
            yield client.get_executor(pure=False)
        finally:
            client.close()
    elif workers <= 0:
        yield InlineExecutor()
    else:
        ex = cf.ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_init, initargs=(os.getpid(),),
        )  # fmt: skip
        try:
            yield ex
        finally:
            ex.shutdown(wait=True, cancel_futures=True)


# ------------------------------------------------------------------------------ the sweep
@dataclass
class SweepResult:
    rows: list[dict[str, Any]]
    skipped: int
    computed: int
    failed: list[tuple[str, str]]
    wall_time_s: float
    peaks: list[dict[str, Any]]
    omega_0: float
    table: str


def make_executor(workers: int, scheduler: str | None = None, connect_timeout: float = 30.0):
    """The sweep engine's executor as a context manager: ``workers`` spawned local processes
    (0: inline), or the Dask scheduler at ``scheduler`` (a one-line SweepError if unreachable)."""
    return _executor(workers, scheduler, connect_timeout)


def run_sweep(
    sweep: Sweep,
    out_dir: str | os.PathLike[str],
    *,
    executor: cf.Executor | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    cache_dir: str | None = None,
    progress: bool = True,
    echo: Callable[[str], None] = print,
    overwrite: bool = False,
    connect_timeout: float = 30.0,
    extend: bool = False,
) -> SweepResult:
    """Run (or resume) ``sweep`` into ``out_dir``; return the rows and the printed summary.

    ``out_dir`` holds one sweep: if its ``sweep.yaml`` describes other settings, this raises
    :class:`SweepError` before anything runs, unless ``overwrite`` (then ``sweep.yaml`` is
    replaced; files of runs it no longer names stay but are not read by the summary or
    ``undulate plot``). A run that blew up (outcome ``error``) is counted in ``failed`` with its
    reason, and recomputed by the next pass; its file is kept beside as ``<name>.h5.failed``.

    Each run checkpoints into ``out_dir/checkpoints/<lineage id>/`` (``sweep.checkpoint_*``) and
    a rerun continues an unfinished run from its newest checkpoint, with the same bits. With
    ``extend`` the sweep may differ from the folder's in its time cap alone (``sweep.yaml`` is
    replaced): each run continues from the state its shorter-capped run kept at its cap
    (``checkpoint.final``), or from its newest checkpoint, instead of from the start.
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    specs = sweep.specs(cache_dir)
    check_sweep_dir(sweep, out, overwrite, extend)
    check_cache_dir(cache_dir)  # a file there: one line now, not a failure per packing later
    n_workers = sweep.workers if workers is None else workers
    failed: list[tuple[str, str]] = []
    with contextlib.ExitStack() as stack:
        # the executor first: an unreachable scheduler fails before any file is touched
        ex = executor or stack.enter_context(_executor(n_workers, scheduler, connect_timeout))
        out.mkdir(parents=True, exist_ok=True)
        for p in clean_temp_files(out):
            echo(f"removed stale temporary file {p.name}")
        ck_root = out / CHECKPOINT_DIR
        for d in sorted(ck_root.iterdir()) if ck_root.is_dir() else ():
            for p in clean_temp_files(d) if d.is_dir() else ():
                echo(f"removed stale temporary file {d.name}/{p.name}")
        write_text_atomic(out / SWEEP_FILE, _sweep_yaml(sweep))
        done, todo = _scan(specs, out, echo)
        skipped = len(done)
        _note_versions(done, echo)
        echo(
            f"sweep {sweep.name!r}: {len(specs)} runs, {skipped} already finished, "
            f"{len(todo)} to run -> {out}"
        )
        if todo:
            _prepare_packings(ex, todo, echo)
        futures = {
            ex.submit(execute, s.to_dict(), str(out / s.filename),
                      checkpoint=sweep.checkpointing(out, s), resume=True): s
            for s in todo
        }  # fmt: skip
        bar = _bar(len(specs), skipped, progress)
        try:
            for fut in cf.as_completed(futures):
                spec = futures[fut]
                try:
                    row = fut.result()
                except Exception as exc:  # a crashed run: report it, keep the others going
                    failed.append((spec.run_id, f"{type(exc).__name__}: {exc}"))
                    echo(f"run {spec.run_id} failed: {type(exc).__name__}: {exc}")
                else:
                    done[spec.run_id] = row
                    if is_failed(row):  # it blew up: a failure, with its reason, not a result
                        failed.append((spec.run_id, str(row.get("error") or "outcome error")))
                        echo(f"run {spec.run_id} failed: {row.get('error')}")
                if bar is not None:
                    bar.update(1)
        except BaseException:
            for f in futures:
                f.cancel()
            raise
        finally:
            if bar is not None:
                bar.close()
    rows = [done[s.run_id] for s in specs if s.run_id in done]
    cfg = specs[0].config()
    mm = natural_frequency(cfg)
    peaks = velocity_peaks(rows)
    reduced = any(is_reduced_domain(cfg, phi) for phi in {s.packing_fraction for s in specs})
    table = format_summary(rows, sweep, mm.omega_0, peaks, expected=len(specs),
                           failed=len(failed), reduced=reduced)  # fmt: skip
    _write_csv(out / "summary.csv", rows)
    write_text_atomic(out / "summary.txt", table + "\n")
    echo(table)
    echo(f"wrote {out / 'summary.csv'} and {out / 'summary.txt'}")
    return SweepResult(
        rows=rows, skipped=skipped, computed=len(todo) - len(failed), failed=failed,
        wall_time_s=time.perf_counter() - t0, peaks=peaks, omega_0=mm.omega_0, table=table,
    )  # fmt: skip


SWEEP_FILE = "sweep.yaml"
CHECKPOINT_DIR = "checkpoints"


def _sweep_yaml(sweep: Sweep) -> str:
    return yaml.safe_dump(sweep.as_dict(), sort_keys=False)


def _settings(d: Mapping[str, Any], extend: bool = False) -> dict[str, Any]:
    """What makes two sweeps the same: everything but the worker count and the checkpoints (they
    change no result), and with ``extend`` the time cap."""
    ignored = {"workers", "checkpoint", *(("time_cap",) if extend else ())}
    return {k: v for k, v in d.items() if k not in ignored}


def check_sweep_dir(
    sweep: Sweep, out: Path, overwrite: bool = False, extend: bool = False
) -> None:
    """Raise :class:`SweepError` if ``out`` is a file or already holds a sweep with other
    settings (with ``extend``, a sweep that differs in its time cap alone is accepted)."""
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out {out}: exists and is not a directory (a sweep writes a folder)")
    path = out / SWEEP_FILE
    if overwrite or not path.exists():
        return
    try:
        old = sweep_from_dict(yaml.safe_load(path.read_text(encoding="utf-8")))
    except (OSError, yaml.YAMLError, SweepError) as exc:
        raise SweepError(
            f"{path}: unreadable ({exc}); pass --overwrite to replace it, or use a new --out"
        ) from None
    a, b = _settings(old.as_dict(), extend), _settings(sweep.as_dict(), extend)
    if a != b:
        diff = ", ".join(f"{k}: {a.get(k)!r} -> {b.get(k)!r}" for k in b if a.get(k) != b.get(k))
        hint = "; --extend accepts a change of time_cap alone" if not extend else ""
        raise SweepError(
            f"{out} holds another sweep ({diff}); use a new --out, or pass --overwrite to "
            "replace its sweep.yaml (its other runs are then kept but not summarised or plotted)"
            + hint
        )


def _scan(specs: Sequence[RunSpec], out: Path, echo) -> tuple[dict[str, dict], list[RunSpec]]:
    """(finished rows by run id, specs to run): valid successful files are kept; invalid ones are
    moved to ``.invalid`` and failed ones (outcome error) to ``.failed``, both recomputed."""
    done: dict[str, dict[str, Any]] = {}
    todo: list[RunSpec] = []
    for spec in specs:
        path = out / spec.filename
        row = validate_run_file(path, spec) if path.exists() else None
        if row is not None and not is_failed(row):
            done[spec.run_id] = row
            continue
        if row is not None:
            bad = path.with_name(path.name + ".failed")
            os.replace(path, bad)
            echo(f"{path.name}: failed last time ({row.get('error')}); kept as {bad.name}, "
                 "retrying")  # fmt: skip
        elif path.exists():
            bad = path.with_name(path.name + ".invalid")
            os.replace(path, bad)
            echo(f"{path.name}: not a valid finished run; moved to {bad.name}, recomputing")
        todo.append(spec)
    return done, todo


def _note_versions(done: Mapping[str, Mapping[str, Any]], echo) -> None:
    other = sorted({str(r["code_version"]) for r in done.values()} - {code_version()})
    if other:
        echo(
            f"note: finished runs made by other code versions ({', '.join(other)}) are kept, "
            f"not recomputed (this is {code_version()}); use a new --out to recompute them"
        )


def _bar(total: int, initial: int, progress: bool):
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="run", desc="sweep", file=sys.stderr)


def _prepare_packings(ex: cf.Executor, todo: Sequence[RunSpec], echo) -> None:
    """Build the missing packings first, one task each, so that no two runs build the same one."""
    need: dict[str, RunSpec] = {}
    for s in todo:
        path = s.scenario.cache_path
        if not path.exists():
            need.setdefault(str(path), s)
    if not need:
        return
    echo(f"preparing {len(need)} packing(s) (cached for later runs)")
    futures = {ex.submit(_prepare, s.to_dict()): s for s in need.values()}
    for n, fut in enumerate(cf.as_completed(futures), 1):
        s = futures[fut]
        try:
            echo(f"  packing {n}/{len(need)} ready: {fut.result()}")
        except Exception as exc:  # its runs will fail with the same error and be counted failed
            echo(f"  packing phi={s.packing_fraction:g} seed={s.seed} failed: "
                 f"{type(exc).__name__}: {exc}")  # fmt: skip


# ------------------------------------------------------------------------------ summary
def velocity_peaks(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (phi, F0, policy): the omega whose seed-averaged <V> is largest."""
    groups: dict[tuple, dict[float, list[float]]] = {}
    for r in rows:
        v = r.get("mean_velocity")
        if r.get("outcome") == "error" or not isinstance(v, (int, float)) or not math.isfinite(v):
            continue
        key = (r["packing_fraction"], r["F0"], r["policy"], r.get("basal_rule") or "coulomb")
        groups.setdefault(key, {}).setdefault(float(r["omega"]), []).append(float(v))
    out = []
    for (phi, F0, policy, rule), by_omega in sorted(groups.items()):
        means = {w: sum(vs) / len(vs) for w, vs in by_omega.items()}
        w_best = max(means, key=means.get)
        out.append(
            {"packing_fraction": phi, "F0": F0, "policy": policy, "basal_rule": rule,
             "omega_peak": w_best,
             "mean_velocity_peak": means[w_best], "n_omegas": len(means)}
        )  # fmt: skip
    return out


def _cell(row: Mapping[str, Any], key: str, spec: str) -> str:
    v = row.get(key, "")
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        if not math.isfinite(v):
            return "nan"
        return format(v * 1e3 if key == "delta_s" else v, spec)
    return str(v)


_TABLE = (
    ("phi", "packing_fraction", "g"), ("F0", "F0", "g"), ("omega", "omega", "g"),
    ("policy", "policy", ""), ("rule", "basal_rule", ""), ("seed", "seed", "d"),
    ("outcome", "outcome", ""),
    ("dS_mm", "delta_s", ".3g"), ("dt_s", "delta_t", ".3g"), ("<V>_m/s", "mean_velocity", ".3g"),
    ("<W_app>", "W_applied", ".3g"), ("<W_res>", "W_res", ".3g"), ("<W_diss>", "W_diss", ".3g"),
    ("<Fdx>_N", "drag_x", ".3g"), ("contacts", "mean_grain_contacts", ".4g"),
    ("phi_loc", "mean_local_packing_fraction", ".3f"), ("Z", "mean_Z", ".3g"),
    ("E_err", "energy_balance_error", ".1e"), ("wall_s", "wall_time_s", ".1f"),
)  # fmt: skip


def format_summary(
    rows: Sequence[Mapping[str, Any]],
    sweep: Sweep,
    omega_0: float,
    peaks: Sequence[Mapping],
    *,
    expected: int | None = None,
    failed: int = 0,
    reduced: bool | None = None,
) -> str:
    """The printed summary: honesty labels, one line per run, the peaks beside omega_0 (a low-phi
    peak above 10 rad/s marked as the reverse of the paper), and per basal rule one line naming
    it and where to read how it compares with the paper.

    ``expected``: the sweep's runs (when some have no row, e.g. their packing failed);
    ``failed``: how many failed; ``reduced``: whether the sweep's domain is reduced (by default
    read from the rows, which a sweep without any finished run does not have).
    """
    from .verdict import low_phi_peak_note, rule_line

    buf = io.StringIO()
    if reduced is None:
        reduced = any(r.get("reduced_domain") for r in rows)
    capped = sum(bool(r.get("time_capped")) for r in rows)
    count = f"{len(rows)} runs"
    if (expected is not None and expected != len(rows)) or failed:
        total = len(rows) if expected is None else expected
        count = f"{len(rows)} of {total} runs ({failed} failed)"
    buf.write(f"sweep {sweep.name!r}, preset {sweep.preset!r}: {count}\n")
    domain = ("REDUCED DOMAIN (not the paper's 0.4 m x 0.4 m box / Table III counts); "
              if reduced else "paper domain; ")  # fmt: skip
    if not rows:
        buf.write(domain + f"time cap {sweep.time_cap:g} s physical: no run finished\n")
        return buf.getvalue().rstrip("\n")
    buf.write(
        domain
        + f"time cap {sweep.time_cap:g} s physical: {capped} of {len(rows)} runs ended by the cap"
        + (" (not finished: not the paper's configuration)" if capped else "")
        + "\n"
    )  # fmt: skip
    cells = [[h for h, _, _ in _TABLE]]
    for r in rows:
        cells.append([_cell(r, k, f) for _, k, f in _TABLE])
    widths = [max(len(c[i]) for c in cells) for i in range(len(_TABLE))]
    for c in cells:
        buf.write("  ".join(s.rjust(w) for s, w in zip(c, widths, strict=True)) + "\n")
    buf.write(
        f"minimum model (docs/model.md §12): omega_0 = sqrt(k_eff / m_int) = {omega_0:.1f} rad/s "
        f"(small-overlap Herman k_contact, N_fc = 2, L_fc = 50 d_g)\n"
    )
    for p in peaks:
        note = (low_phi_peak_note(p["packing_fraction"], p["omega_peak"], p["basal_rule"])
                if p["n_omegas"] > 1 else "")  # fmt: skip
        buf.write(
            f"  phi = {p['packing_fraction']:g}, F0 = {p['F0']:g} N, {p['policy']}, "
            f"{p['basal_rule']} rule: <V> peaks at "
            f"omega = {p['omega_peak']:g} rad/s (<V> = {p['mean_velocity_peak']:.3g} m/s, "
            f"{p['n_omegas']} omegas; omega_peak / omega_0 = {p['omega_peak'] / omega_0:.2f})"
            f"{note}\n"
        )
    for grain, intruder in sorted({(r.get("basal_rule") or "coulomb",
                                    r.get("intruder_basal_rule") or None) for r in rows},
                                  key=lambda gi: (gi[0], gi[1] or "")):  # fmt: skip
        buf.write(rule_line(grain, intruder) + "\n")
    return buf.getvalue().rstrip("\n")


def _write_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=[*SUMMARY_COLUMNS, "label"], extrasaction="ignore")
    w.writeheader()
    for r in rows:
        lab = ("reduced domain" if r.get("reduced_domain") else "paper domain") + (
            "; time-capped" if r.get("time_capped") else ""
        )
        w.writerow({**r, "label": lab})
    write_text_atomic(path, buf.getvalue())


__all__ = [
    "SWEEP_FILE",
    "InlineExecutor",
    "Sweep",
    "SweepError",
    "SweepResult",
    "make_executor",
    "check_sweep_dir",
    "clean_temp_files",
    "format_summary",
    "load_sweep",
    "run_sweep",
    "sweep_from_dict",
    "velocity_peaks",
    "write_text_atomic",
]
