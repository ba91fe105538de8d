"""One run of the paper's experiment: a packing, a policy, the stop rule, metrics, one HDF5 file.

:func:`execute` runs a :class:`RunSpec` (defaults: :mod:`dem_core.configuration.run_defaults`) in
named phases, each a function below it:

1. **prepare** (:func:`_prepare`): the start, the packing
   (:func:`dem_core.preparation.cache.cached_packing`) or the checkpoint resumed from, under the
   run's basal rules and time step; then the controls: the policy sets the drive (the sinusoid
   once, with phase 0: exactly the paper's Eq. 3), the jam detector starts;
2. **sample** (``_Run.sample_intruder``, ``_Run.sample_contacts``, each one reading of
   :func:`dem_core.measurement.observables.intruder_sample` and ``near_intruder_sample``): the
   intruder every ``sample_every`` steps (default 125 = 0.4 ms): position, velocity, drive force
   F_h, contact force F_c (grains + walls), resultant F_res = F_h + F_c + basal friction; the
   near-intruder observables every ``contact_every`` steps (default 375 = 1.2 ms, the paper's
   storage interval): summed grain-grain contact force per angular sector and the number of
   grain-grain contacts within 2.5 d_int, the local packing fraction within 2.5 d_int (the disk
   area inside the circle over the part of the circle inside the box) and the coordination number Z
   within 2 d_int (:mod:`dem_core.measurement.observables`);
3. **step loop** (``_Run.step_loop``): from one step at which something is due to the next, the
   policy called every ``control_steps`` steps, checkpoints between; the run stops at the first
   intruder sample at which x_f is reached, the run is declared jammed
   (:class:`dem_core.measurement.jam.JamDetector`; the after-jam policy switches to the sinusoid
   at its first jam instead) or the physical time cap is hit;
4. **metrics** (:func:`_metrics`), 5. **attributes** (:func:`_attributes`: every parameter, the
   code version, the honest labels ``reduced_domain``, not the paper's box and Table III counts,
   and ``time_capped``, ended by the cap and not by x_f or a jam), 6. **write**
   (:func:`agents.sweeps.run_file.write_run_file`: never half-written; the layout, handed to
   :func:`dem_core.storage.h5md.write_layout` as data, and its readers are
   :mod:`agents.sweeps.run_file`).
"""

from __future__ import annotations

import copy
import dataclasses
import datetime as _dt
import functools
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dem_core import Simulation, SimulationError, code_version
from dem_core.configuration.config import ConfigError, SimulationConfig, config_to_dict
from dem_core.configuration.run_defaults import (
    CONTACT_EVERY,
    CONTROL_STEPS,
    HISTOGRAM_BINS,
    JAM_MIN_PROGRESS,
    JAM_WINDOW,
    RUN_RULES,
    SAMPLE_EVERY,
    TIME_CAP,
)
from dem_core.configuration.scenario import Scenario, is_reduced_domain
from dem_core.measurement import observables as obs
from dem_core.preparation.cache import DEFAULT_PROTOCOL, cached_packing, resolve_scenario
from dem_core.preparation.packing import PackingProtocol
from dem_core.support.files import clean_temp_files
from dem_core.support.hashing import json_hash, to_json
from dem_core.support.schema import check_arguments

from . import checkpoint as ckpt
from . import metrics as M
from .policies import CONSTANT, POLICIES, Policy, make_policy
from .run_file import (
    CONTACT_SERIES,
    INTRUDER_SERIES,
    RUN_FORMAT,
    RUN_FORMAT_VERSION,
    SUMMARY_COLUMNS,
    RunRecord,
    contact_arrays,
    is_failed,
    label,
    load_run,
    series_arrays,
    summary_row,
    validate_run_file,
    write_run_file,
)

#: Radii of the near-intruder observables, in intruder diameters (the core's, one home).
SECTOR_RADIUS = obs.NEAR_RADIUS
Z_RADIUS = obs.Z_RADIUS
N_SECTORS = obs.N_SECTORS  # the core's sector count of the near-intruder observables

#: RunSpec fields added after run files were first written, with the value all those runs had.
_LATER_FIELDS: dict[str, Any] = {
    "basal_rule": "coulomb",
    "packing_basal_rule": None,
    "packing_time_step": None,
    "initial_speed": 0.0,
    "intruder_basal_rule": None,
}


@dataclass(frozen=True)
class RunSpec:
    """Everything that determines one run (``cache_dir`` excepted: it only says where packings are).

    ``preset`` is a preset name or a YAML path; ``overrides`` a nested mapping merged into it
    (:func:`dem_core.load_config`). ``time_cap`` is physical time (s). ``packing_protocol``
    overrides fields of :class:`dem_core.preparation.packing.PackingProtocol` (tests use a faster
    one). The defaults are :mod:`dem_core.configuration.run_defaults`'.
    """

    packing_fraction: float
    omega: float
    F0: float
    seed: int = 0
    preset: str = "small"
    policy: str = "sinusoid"
    time_cap: float = TIME_CAP
    sample_every: int = SAMPLE_EVERY
    contact_every: int = CONTACT_EVERY
    control_steps: int = CONTROL_STEPS
    jam_window: float = JAM_WINDOW
    jam_min_progress: float = JAM_MIN_PROGRESS
    histogram_bins: int = HISTOGRAM_BINS
    overrides: Mapping[str, Any] = field(default_factory=dict)
    packing_protocol: Mapping[str, Any] = field(default_factory=dict)
    cache_dir: str | None = None
    #: basal rule of the run (a name in ``dem_core.physics.basal.BASAL_RULES``; docs/model.md), and
    #: the rule and time step the packing is prepared under (None: the run's), so that one packing
    #: can be run under either rule or at dt/2; the intruder's initial velocity along +x (m/s)
    basal_rule: str = "coulomb"
    packing_basal_rule: str | None = None
    packing_time_step: float | None = None
    initial_speed: float = 0.0
    #: the intruder's own basal rule (None: ``basal_rule`` for every body)
    intruder_basal_rule: str | None = None

    def __post_init__(self) -> None:
        # Checked here, before any packing is built, so that a bad value fails in milliseconds
        # with its name instead of deep inside a run (or, worse, runs and means nothing).
        for name, value in check_arguments(self, _RUN_RULES, ConfigError).items():
            object.__setattr__(self, name, value)
        if self.policy == CONSTANT:
            object.__setattr__(self, "omega", 0.0)  # a constant force has no frequency
        self.protocol()  # its fields checked now too

    def identity(self) -> dict[str, Any]:
        """The fields that determine the result (JSON-able), in canonical form (a copy of the one
        computed once: the spec is constant)."""
        return copy.deepcopy(self._identity)

    @functools.cached_property
    def _identity(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d.pop("cache_dir")
        # Fields added later are keyed only off their defaults, so the files of every earlier run
        # (all made under these defaults) keep their keys and a rerun still finds them.
        for name, default in _LATER_FIELDS.items():
            if d[name] == default:
                d.pop(name)
        d["overrides"] = json.loads(to_json(dict(self.overrides)))
        d["packing_protocol"] = json.loads(to_json(dict(self.packing_protocol)))
        for k in ("packing_fraction", "omega", "F0", "time_cap", "jam_window", "jam_min_progress"):
            d[k] = float(d[k])
        return d

    def to_dict(self) -> dict[str, Any]:
        return {**self.identity(), "cache_dir": self.cache_dir}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RunSpec:
        return cls(**dict(d))

    @functools.cached_property
    def key(self) -> str:
        """SHA-256 (hex) of the canonical JSON of :meth:`identity` (computed once: the spec is
        constant)."""
        return json_hash(self._identity)

    @property
    def run_id(self) -> str:
        """Deterministic readable id: preset, phi, F0, omega, policy, seed, a hash of the rest."""
        preset = re.sub(r"[^A-Za-z0-9.-]+", "_", Path(self.preset).stem)
        rule = "" if self.basal_rule == "coulomb" else f"_{self.basal_rule}"
        if self.intruder_basal_rule is not None:
            rule += f"_int-{self.intruder_basal_rule}"
        return (
            f"{preset}_phi{self.packing_fraction:g}_F{self.F0:g}_w{self.omega:g}_"
            f"{self.policy}{rule}_s{self.seed}_{self.key[:8]}"
        )

    @property
    def lineage_id(self) -> str:
        """Like :attr:`run_id`, with a hash of the settings without the time cap: the name of
        the checkpoint folder that runs differing only in their cap share
        (:mod:`agents.sweeps.checkpoint`)."""
        head = self.run_id.rsplit("_", 1)[0]
        return f"{head}_{ckpt.lineage_key(self.identity())[:8]}"

    @property
    def filename(self) -> str:
        return f"{self.run_id}.h5"

    @functools.cached_property
    def scenario(self) -> Scenario:
        """The run's :class:`~dem_core.configuration.scenario.Scenario`: the preset with its
        overrides and basal rules, the packing it starts from (its rule and time step), resolved
        and checked once, when first asked for."""
        return resolve_scenario(
            self.preset, self.overrides, packing_fraction=self.packing_fraction, seed=self.seed,
            protocol=self.protocol(),
            rules={"rule": self.basal_rule, "intruder_rule": self.intruder_basal_rule},
            packing_basal_rule=self.packing_basal_rule,
            packing_time_step=self.packing_time_step, cache_dir=self.cache_dir,
        )  # fmt: skip

    def config(self) -> SimulationConfig:
        """The run's configuration: the preset, its overrides and the basal rules."""
        return self.scenario.config

    def packing_config(self) -> SimulationConfig:
        """The configuration the packing is prepared (and cached) under."""
        return self.scenario.packing_config

    def protocol(self) -> PackingProtocol:
        """The packing's preparation protocol: the default with ``packing_protocol`` over it
        (built and checked once: the spec is constant)."""
        return self._protocol

    @functools.cached_property
    def _protocol(self) -> PackingProtocol:
        return PackingProtocol.from_overrides(self.packing_protocol, DEFAULT_PROTOCOL)


#: Ranges and choices of the RunSpec fields (their types are the annotations;
#: dem_core.support.schema): the shared ones of every run entrance, and the spec's own.
_RUN_RULES: dict[str, dict[str, Any]] = {
    **RUN_RULES,
    "preset": {},
    "policy": {"choices": POLICIES},
    "cache_dir": {"path": True},
}


# ------------------------------------------------------------------------------ the run
#: ``progress(stage, done, total)``: stage "packing" (steps of the preparation, only when the
#: packing is not cached) or "run" (physical time, s, of the run against its time cap).
Progress = Callable[[str, float, float], None]


def execute(
    spec: RunSpec | Mapping[str, Any],
    out_path: str | os.PathLike[str] | None,
    *,
    progress: Progress | None = None,
    checkpoint: ckpt.Checkpointing | Mapping[str, Any] | None = None,
    resume: bool = False,
    should_stop: Callable[[], bool] | None = None,
) -> dict:
    """Run ``spec``; write its HDF5 file to ``out_path`` (None: don't write). Returns the summary.

    A :class:`dem_core.SimulationError` (blow-up) ends the run with outcome ``error``; the file is
    still written with the message in its ``error`` attribute and summary column, so that the
    reason is kept. Callers must treat such a run as failed: ``undulate run`` exits non-zero, a
    sweep counts it as failed and recomputes it on its next pass.

    ``checkpoint`` (:class:`agents.sweeps.checkpoint.Checkpointing`, or its fields as a mapping):
    write checkpoints while the run goes; with ``resume`` the run continues from the newest
    intact checkpoint in that folder (from the start if it holds none), with the same bits as a
    run that was never interrupted. :class:`~agents.sweeps.checkpoint.CheckpointError` if the
    folder's checkpoints were made with other settings. ``should_stop()`` is asked at each
    checkpoint opportunity; when it returns True a checkpoint is written and
    :class:`RunInterrupted` raised (a graceful stop, e.g. on SIGTERM).
    """
    spec = spec if isinstance(spec, RunSpec) else RunSpec.from_dict(spec)
    ck = None if checkpoint is None else ckpt.Checkpointing.of(checkpoint)
    if resume and ck is None:
        raise ValueError("execute: resume=True needs a checkpoint folder (checkpoint=...)")
    run = _prepare(spec, ck, resume, progress)
    outcome, error = run.step_loop(progress, should_stop)
    parts = _metrics(run)
    record = RunRecord(attrs=_attributes(run, outcome, error), **parts)
    if out_path is not None:
        write_run_file(out_path, record)
    if ck is not None and (run.written or run.start is not None):
        ckpt.prune(ck.directory, 1)  # the newest: a longer cap continues from it
    return summary_row(record.attrs, record.metrics, out_path)


class RunInterrupted(RuntimeError):
    """A run stopped on request (``should_stop``) after writing a checkpoint at ``step``."""

    def __init__(self, step: int, directory: Path):
        super().__init__(f"stopped at step {step}; checkpoint written to {directory}")
        self.step = step
        self.directory = directory


# ------------------------------------------------------------------------------ 1. prepare
def _prepare(
    spec: RunSpec, ck: ckpt.Checkpointing | None, resume: bool, progress: Progress | None
) -> _Run:
    """The run at its start: the packing (or the checkpoint resumed from) under the run's rules
    and time step, the policy's drive set, the jam detector started, the series empty (or the
    checkpoint's)."""
    scenario = spec.scenario  # the preset loaded and every setting checked, once
    cap_steps = steps_of(spec.time_cap, scenario.time_step)
    identity = spec.identity()
    if ck is not None and Path(ck.directory).is_dir():
        clean_temp_files(ck.directory)  # a checkpoint half-written by a process that died
    start = ckpt.latest(ck.directory, identity, cap_steps) if resume and ck else None
    intr: dict[str, list] = {k: [] for k in (*INTRUDER_SERIES, "step", "held")}
    cont: dict[str, list] = {k: [] for k in (*CONTACT_SERIES, "step", "sectors")}
    # the start: the simulation, its step, time and intruder x, the wall time spent before it
    if start is None:
        t_wall0 = time.perf_counter()
        sim = _start_from_packing(spec, progress)
        packing_wall = time.perf_counter() - t_wall0
        step0, t0, x0 = sim.state.step, sim.time, sim.intruder_position[0]
        wall_before, resumes = 0.0, []
    else:
        sim = start.sim  # rule and time step are the run's: they are part of the snapshot
        sc = start.scalars
        packing_wall = float(sc["packing_wall_time_s"])
        step0, t0, x0 = int(sc["step0"]), float(sc["t0"]), float(sc["x0"])
        ckpt.restore_series(start, intr, cont)
        wall_before, resumes = float(sc["wall_time_s"]), _resumes(start)
    # the controls: the policy (its drive set) and the jam detector, each started or restored
    target_x = float(scenario.config.intruder.target_x)
    policy = make_policy(spec.policy, spec.omega, spec.F0)
    if start is None:
        policy.reset(sim)
    else:
        policy.restore(start.scalars["policy"])  # not reset: that would set the drive's phase
    jam = M.JamDetector(spec.jam_window, spec.jam_min_progress, 1.0 if target_x >= x0 else -1.0)
    jam.reset(t0, x0)
    if start is not None:
        jam.restore(start.scalars["jam"])
    # the intruder's size and basal friction, as the samples read them
    system = sim.system
    i, b = system.intruder, system.bodies
    basal = (
        float(b.mass[i]), system.gravity, float(b.basal_static[i]), float(b.basal_dynamic[i]),
        system.speed_threshold, system.intruder_basal_rule_index,  # resolved with the System
    )  # fmt: skip
    return _Run(
        spec=spec, ck=ck, start=start, identity=identity, cap_steps=cap_steps, sim=sim,
        policy=policy, jam=jam, step0=step0, t0=t0, x0=x0, d_int=2.0 * float(b.radius[i]),
        target_x=target_x, basal=basal, intr=intr, cont=cont, packing_wall=packing_wall,
        wall_before=wall_before, resumes=resumes,
    )  # fmt: skip


def steps_of(time_s: float, dt: float) -> int:
    """A physical time cap in steps, as :func:`execute` counts it."""
    return int(math.ceil(time_s / dt - 1e-9))


def _start_from_packing(spec: RunSpec, progress: Progress | None) -> Simulation:
    """The cached packing (built first if missing) under the run's rules, time step and initial
    speed."""
    scenario = spec.scenario
    prep = None if progress is None else functools.partial(progress, "packing")
    sim = cached_packing(scenario, progress=prep)
    # The packing may have been prepared under another rule or time step (it is at rest, at
    # step 0): the run's rules and dt, each a new System (the scenario checked them). Where they
    # are the packing's already, setting them again would change nothing.
    rules = (scenario.basal_rule, scenario.intruder_basal_rule)
    if (sim.system.basal_rule, sim.system.intruder_basal_rule) != rules:
        sim.set_basal_rule(*rules)
    if sim.system.dt != scenario.time_step:
        sim.set_time_step(scenario.time_step)
    if spec.initial_speed != 0.0:
        sim.state.vx[sim.system.intruder] = spec.initial_speed
        sim.reset_ledger()  # the balance counts from the launched state
    return sim


def _resumes(start: ckpt.Loaded) -> list[dict[str, Any]]:
    """Where the run was resumed from checkpoints, this resume added (provenance only); a
    warning on stderr when the checkpoint's code is not this one."""
    this = {"step": start.k, "code_version": code_version(),
            "from_code_version": start.scalars.get("code_version", "")}  # fmt: skip
    if this["from_code_version"] != this["code_version"]:
        print(f"undulate: resuming a checkpoint of code {this['from_code_version']} with "
              f"code {this['code_version']}: the result is the same bits only if the "
              "kernel did not change between them", file=sys.stderr)  # fmt: skip
    return [*start.scalars["resumes"], this]


@dataclass
class _Run:
    """A run in progress: its settings, the simulation, the policy and the stop rule, the series
    sampled so far (lists, as the samples append them) and the clocks."""

    spec: RunSpec
    ck: ckpt.Checkpointing | None
    start: ckpt.Loaded | None  # the checkpoint resumed from (None: from the packing)
    identity: dict[str, Any]
    cap_steps: int
    sim: Simulation
    policy: Policy
    jam: M.JamDetector
    step0: int  # the simulation's step, time and intruder x at the run's start
    t0: float
    x0: float
    d_int: float  # the intruder's diameter, m
    target_x: float  # x_f, m
    basal: tuple  # the intruder's basal-friction parameters (M.basal_force's)
    intr: dict[str, list]
    cont: dict[str, list]
    packing_wall: float  # s of wall time to load (or build) the packing
    wall_before: float  # s of wall time of the run before the checkpoint resumed from
    resumes: list[dict[str, Any]]
    t_run0: float = field(default_factory=time.perf_counter)
    last_wall: float = field(default_factory=time.perf_counter)  # of the last checkpoint
    written: list[int] = field(default_factory=list)  # steps of the checkpoints written
    wall_time: float = 0.0  # s of wall time of the whole run, set at its end
    steps: int = 0  # steps run, set at the end

    # -------------------------------------------------------------------------- 2. sample
    def sample_intruder(self) -> None:
        """Append one intruder sample: position, velocity, drive, contact and resultant forces,
        and whether basal friction holds it."""
        s, intr = obs.intruder_sample(self.sim), self.intr
        fhx, fhy, fcx, fcy = s.fhx, s.fhy, s.fcx, s.fcy
        bx, by, held = M.basal_force(fhx + fcx, fhy + fcy, s.vx, s.vy, *self.basal, fhx, fhy)
        row = (self.sim.time - self.t0, s.x, s.y, s.vx, s.vy, fhx, fhy, fcx, fcy,
               fhx + fcx + bx, fhy + fcy + by)  # fmt: skip
        for k, v in zip(INTRUDER_SERIES, row, strict=True):
            intr[k].append(float(v))
        intr["step"].append(self.sim.state.step - self.step0)
        intr["held"].append(bool(held))

    def sample_contacts(self) -> None:
        """Append one sample of the near-intruder observables (contact forces computed once)."""
        sim, cont = self.sim, self.cont
        c = sim.intruder_position
        near = obs.near_intruder_sample(sim, c, SECTOR_RADIUS * self.d_int, Z_RADIUS * self.d_int,
                                        N_SECTORS)  # fmt: skip
        cont["time"].append(sim.time - self.t0)
        cont["step"].append(sim.state.step - self.step0)
        cont["x"].append(c[0])
        cont["y"].append(c[1])
        cont["sectors"].append(np.asarray(near.sectors, dtype=np.float64))
        cont["grain_contacts"].append(int(near.grain_contacts))
        cont["local_packing_fraction"].append(float(near.local_packing_fraction))
        cont["Z"].append(float(near.Z))

    def check_intruder(self) -> str | None:
        """The outcome the last intruder sample ends the run with, None to go on."""
        t, x = self.intr["time"][-1], self.intr["x"][-1]
        if M.reached_target(self.x0, x, self.target_x):
            return M.REACHED
        if self.jam.update(t, x):
            if self.policy.stop_on_jam or not self.policy.on_jam(self.sim):
                return M.JAMMED
            self.jam.reset(t, x)  # the policy reacted (after-jam switch): a fresh window
        return None

    def at_step(self, k: int) -> str | None:
        """Everything the run does at step k (on the sampling grids); an outcome, or None."""
        spec = self.spec
        if k % spec.control_steps == 0:
            self.policy.control(self.sim)
        if k % spec.contact_every == 0:
            self.sample_contacts()
        if k % spec.sample_every == 0:
            self.sample_intruder()
            return self.check_intruder()
        return None

    # -------------------------------------------------------------------------- 3. step loop
    def step_loop(
        self, progress: Progress | None, should_stop: Callable[[], bool] | None
    ) -> tuple[str, str]:
        """Advance the run to its end; (its outcome, the error message of a blow-up or "").

        The simulation runs from one step at which something is due (a sample, the policy's
        control, the cap) to the next; checkpoints are written between them.
        """
        spec, sim, ck, start, cap_steps = self.spec, self.sim, self.ck, self.start, self.cap_steps
        dt = sim.system.dt
        self.t_run0 = self.last_wall = time.perf_counter()
        every_steps = None if ck is None else ck.every_steps(dt)
        error = ""
        if start is None:
            self.sample_intruder()
            self.sample_contacts()
            sim.reset_driven_log()  # the kernel's per-step log of the intruder: the run's alone
        else:
            sim.workspace.driven_log[:] = start.driven_log  # the kernel's raw log, bit for bit
        k = sim.state.step - self.step0
        k_last = k  # the step of the last checkpoint (or of the start)
        if progress is not None and start is not None:
            progress("run", k * dt, cap_steps * dt)
        outcome: str | None = None
        try:
            while k < cap_steps:
                nxt = min(
                    (k // spec.sample_every + 1) * spec.sample_every,
                    (k // spec.contact_every + 1) * spec.contact_every,
                    (k // spec.control_steps + 1) * spec.control_steps,
                    cap_steps,
                )
                sim.run(nxt - k)
                k = nxt
                if progress is not None:
                    progress("run", k * dt, cap_steps * dt)
                outcome = self.at_step(k)
                if outcome is not None:
                    break
                if ck is not None and k < cap_steps:
                    stop = should_stop is not None and should_stop()
                    if stop or self.checkpoint_due(every_steps, k, k_last):
                        self.save_checkpoint(k)
                        k_last = k
                    if stop:
                        raise RunInterrupted(k, Path(ck.directory))
            if outcome is None:  # the time cap
                # the state a longer cap would continue from (before the cap's own sample)
                in_use = bool(self.written) or start is not None  # "auto": it checkpoints anyway
                if ck is not None and (ck.final or (ck.final is None and in_use)):
                    if not (start is not None and start.k == k):
                        self.save_checkpoint(k)
                if k % spec.sample_every != 0:  # the cap fell between two samples: one more
                    self.sample_intruder()
                    outcome = self.check_intruder()
                outcome = outcome or M.TIME_CAP
        except SimulationError as exc:
            outcome, error = M.ERROR, str(exc)
        self.wall_time = self.wall_before + (time.perf_counter() - self.t_run0)
        self.steps = sim.state.step - self.step0
        return outcome, error

    def checkpoint_due(self, every_steps: int | None, k: int, k_last: int) -> bool:
        """Whether a checkpoint is due at step k: a multiple of its physical interval passed since
        the last one at ``k_last``, or its wall-clock minutes did."""
        ck = self.ck
        assert ck is not None
        if every_steps is not None and k // every_steps > k_last // every_steps:
            return True
        return ck.minutes is not None and time.perf_counter() - self.last_wall >= 60.0 * ck.minutes

    def save_checkpoint(self, k: int) -> None:
        """Write the checkpoint of step k and keep the newest ``ck.keep`` ones."""
        ck = self.ck
        assert ck is not None
        scalars = {
            "step0": self.step0, "t0": self.t0, "x0": self.x0, "policy": self.policy.state(),
            "jam": self.jam.state(),
            "wall_time_s": self.wall_before + (time.perf_counter() - self.t_run0),
            "packing_wall_time_s": self.packing_wall, "resumes": self.resumes,
            "code_version": code_version(), "time_cap": float(self.spec.time_cap),
        }  # fmt: skip
        ckpt.write(ck.directory, self.sim, k, self.identity, series_arrays(self.intr),
                   contact_arrays(self.cont), self.sim.workspace.driven_log.copy(),
                   scalars)  # fmt: skip
        self.written.append(k)
        ckpt.prune(ck.directory, ck.keep)
        self.last_wall = time.perf_counter()


# ------------------------------------------------------------------------------ 4. metrics
def _metrics(run: _Run) -> dict[str, Any]:
    """What the run file holds but its attributes (:class:`~agents.sweeps.run_file.RunRecord`'s
    other fields): the series as arrays, the metrics (motion, powers, bursts, the kernel's log,
    near-intruder means), the speed histogram, the energy ledger and the final state of every
    body."""
    sim, step0 = run.sim, run.step0
    series = series_arrays(run.intr)
    contacts = contact_arrays(run.cont)
    # what the simulation holds at the end: the energy ledger, the kernel's per-step log, bodies
    report, log, system = sim.energy(), sim.driven_log(), sim.system
    energy = report.as_dict()
    b = system.bodies
    final = {"x": sim.state.x.copy(), "y": sim.state.y.copy(), "radius": b.radius.copy(),
             "kind": b.kind.copy()}  # fmt: skip
    # the metrics of the series, of the ledger and of the log
    met = M.run_metrics(*(series[k] for k in INTRUDER_SERIES))
    speed = M.speed(series["vx"], series["vy"])
    counts, edges = M.speed_histogram(speed, run.spec.histogram_bins)
    duration = met["delta_t"]
    met["W_applied_ledger"] = energy["drive_work"] / duration if duration > 0 else float("nan")
    met["energy_balance_error"] = energy["relative_balance_error"]
    met["first_breakout_time"] = (
        (log.first_fast_step - step0) * system.dt if log.first_fast_step >= 0 else float("nan")
    )
    met["unheld_fraction"] = log.unheld_fraction
    met["max_speed_per_step"] = log.max_speed
    met.update(M.burst_statistics(series["time"], speed, system.speed_threshold))
    if contacts["time"].size:
        met["mean_grain_contacts"] = float(np.mean(contacts["grain_contacts"]))
        met["mean_local_packing_fraction"] = float(np.mean(contacts["local_packing_fraction"]))
        met["mean_Z"] = float(np.mean(contacts["Z"]))
    else:
        met.update(mean_grain_contacts=np.nan, mean_local_packing_fraction=np.nan, mean_Z=np.nan)
    return {
        "metrics": met, "energy": energy, "intruder": series, "contacts": contacts,
        "histogram_counts": counts, "histogram_edges": edges, "final": final,
        "box": system.box,
    }  # fmt: skip


# ------------------------------------------------------------------------------ 5. attributes
def _attributes(run: _Run, outcome: str, error: str) -> dict[str, Any]:
    """The run file's root attributes: the run's parameters, labels, provenance and timings."""
    spec, sim, scenario = run.spec, run.sim, run.spec.scenario
    cfg, system = scenario.config, sim.system
    reduced = scenario.reduced_domain
    capped = outcome == M.TIME_CAP
    steps, dt, wall = run.steps, system.dt, run.wall_time
    return {
        "format": RUN_FORMAT,
        "format_version": RUN_FORMAT_VERSION,
        "run_id": spec.run_id,
        "run_key": spec.key,
        "spec_json": to_json(run.identity),
        "config_json": to_json(config_to_dict(cfg)),
        "policy_json": to_json(run.policy.describe()),
        "code_version": code_version(),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "preset": spec.preset,
        "config_name": cfg.name,
        "packing_fraction": float(scenario.packing_fraction),
        "omega": float(spec.omega),
        "F0": float(spec.F0),
        "seed": int(spec.seed),
        "policy": spec.policy,
        "basal_rule": spec.basal_rule,
        "intruder_basal_rule": spec.intruder_basal_rule or spec.basal_rule,
        "packing_basal_rule": spec.packing_basal_rule or spec.basal_rule,
        "packing_time_step": float(spec.packing_time_step or cfg.time_step),
        "initial_speed": float(spec.initial_speed),
        "switch_time": _or_nan(getattr(run.policy, "switch_time", None)),
        "outcome": outcome,
        "error": error,
        "reduced_domain": bool(reduced),
        "time_cap": float(spec.time_cap),
        "time_capped": bool(capped),
        "paper_configuration": bool(not reduced and not capped and outcome != M.ERROR),
        "label": label(reduced, capped, spec.time_cap, spec.basal_rule, spec.intruder_basal_rule),
        "box": [cfg.box.length_x, cfg.box.length_y],
        "n_bodies": int(system.n),
        "dt": float(dt),
        "steps": int(steps),
        "physical_time": float(steps * dt),
        "target_x": run.target_x,
        "x_start": float(run.x0),
        "intruder_diameter": run.d_int,
        "sample_every": spec.sample_every,
        "contact_every": spec.contact_every,
        "control_steps": spec.control_steps,
        "jam_window": spec.jam_window,
        "jam_min_progress": spec.jam_min_progress,
        "sector_radius": SECTOR_RADIUS * run.d_int,
        "z_radius": Z_RADIUS * run.d_int,
        "packing_cache_file": scenario.cache_path.name,
        "packing_wall_time_s": run.packing_wall,
        "wall_time_s": wall,
        "particle_steps_per_s": system.n * steps / wall if wall > 0 else float("nan"),
        # where the run was resumed from checkpoints (and with which code): provenance only
        "resumes_json": to_json(run.resumes),
    }


def _or_nan(v: float | None) -> float:
    return float("nan") if v is None else float(v)


__all__ = [
    "N_SECTORS",
    "RUN_FORMAT",
    "RUN_FORMAT_VERSION",
    "SECTOR_RADIUS",
    "SUMMARY_COLUMNS",
    "Z_RADIUS",
    "Progress",
    "RunInterrupted",
    "RunSpec",
    "code_version",
    "execute",
    "is_failed",
    "is_reduced_domain",
    "label",
    "load_run",
    "steps_of",
    "summary_row",
    "validate_run_file",
]
