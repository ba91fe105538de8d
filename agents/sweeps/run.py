"""One run of the paper's experiment: a packing, a policy, the stop rule, metrics, one HDF5 file.

:func:`execute` loads (or builds) the packing with
:func:`dem_core.preparation.cache.cached_packing`, lets the policy set the drive (the sinusoid once,
with phase 0: exactly the paper's Eq. 3), and advances the simulation, sampling

* the intruder every ``sample_every`` steps (default 125 = 0.4 ms): position, velocity, drive
  force F_h, contact force F_c (grains + walls), resultant F_res = F_h + F_c + basal friction;
* the near-intruder observables every ``contact_every`` steps (default 375 = 1.2 ms, the paper's
  storage interval): summed grain-grain contact force per angular sector and the number of
  grain-grain contacts within 2.5 d_int, the local packing fraction within 2.5 d_int (the disk
  area inside the circle over the part of the circle inside the box) and the coordination number
  Z within 2 d_int (:mod:`dem_core.measurement.observables`);

and calling the policy every ``control_steps`` steps. The run stops at the first intruder sample at
which x_f is reached, the run is declared jammed (:class:`dem_core.measurement.jam.JamDetector`; the
after-jam policy switches to the sinusoid at its first jam instead) or the physical time cap is
hit. The result is written with :func:`dem_core.support.files.write_hdf5_atomic` (never
half-written), with every parameter, the code version and the honest labels ``reduced_domain`` (not
the paper's box and Table III counts) and ``time_capped`` (ended by the cap, not by x_f or a jam) as
attributes.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import json
import os
import re
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from dem_core import SimulationError, code_version
from dem_core.configuration.config import (
    BASAL_RULES,
    ConfigError,
    SimulationConfig,
    config_to_dict,
)
from dem_core.configuration.scenario import Scenario, is_reduced_domain
from dem_core.measurement import observables as obs
from dem_core.preparation.cache import DEFAULT_PROTOCOL, cached_packing, resolve_scenario
from dem_core.preparation.packing import PackingProtocol
from dem_core.storage import h5md
from dem_core.support.files import clean_temp_files, write_hdf5_atomic
from dem_core.support.hashing import content_hash, json_hash, to_json
from dem_core.support.schema import MAX_SEED, check_arguments

from . import checkpoint as ckpt
from . import metrics as M
from .policies import CONSTANT, POLICIES, make_policy

RUN_FORMAT = "undulate-run"
RUN_FORMAT_VERSION = 2  # 2: H5MD 1.1 layout; 1 (no /h5md group) is still read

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

_INTRUDER_SERIES = ("time", "x", "y", "vx", "vy", "fhx", "fhy", "fcx", "fcy", "frx", "fry")
_CONTACT_SERIES = ("time", "x", "y", "grain_contacts", "local_packing_fraction", "Z")


@dataclass(frozen=True)
class RunSpec:
    """Everything that determines one run (``cache_dir`` excepted: it only says where packings are).

    ``preset`` is a preset name or a YAML path; ``overrides`` a nested mapping merged into it
    (:func:`dem_core.load_config`). ``time_cap`` is physical time (s). ``packing_protocol``
    overrides fields of :class:`dem_core.preparation.packing.PackingProtocol` (tests use a faster
    one).
    """

    packing_fraction: float
    omega: float
    F0: float
    seed: int = 0
    preset: str = "small"
    policy: str = "sinusoid"
    time_cap: float = 0.3
    sample_every: int = 125
    contact_every: int = 375
    control_steps: int = 625
    jam_window: float = 1.0
    jam_min_progress: float = 1.0e-4
    histogram_bins: int = 50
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
        self.protocol()

    def identity(self) -> dict[str, Any]:
        """The fields that determine the result (JSON-able), in canonical form."""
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

    @property
    def key(self) -> str:
        """SHA-256 (hex) of the canonical JSON of :meth:`identity`."""
        return json_hash(self.identity())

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
        return PackingProtocol.from_overrides(self.packing_protocol, DEFAULT_PROTOCOL)


#: Ranges and choices of the RunSpec fields (their types are the annotations;
#: dem_core.support.schema).
_RUN_RULES: dict[str, dict[str, Any]] = {
    "packing_fraction": {"lo": 0.0, "hi": 1.0, "lo_open": True, "hi_open": True},
    "omega": {"lo": 0.0},
    "F0": {"lo": 0.0},
    "seed": {"lo": 0, "hi": MAX_SEED},
    "preset": {},
    "policy": {"choices": POLICIES},
    "time_cap": {"lo": 0.0, "lo_open": True},
    "sample_every": {"lo": 1},
    "contact_every": {"lo": 1},
    "control_steps": {"lo": 1},
    "jam_window": {"lo": 0.0, "lo_open": True},
    "jam_min_progress": {"lo": 0.0},
    "histogram_bins": {"lo": 1},
    "cache_dir": {"path": True},
    "basal_rule": {"choices": BASAL_RULES},
    "intruder_basal_rule": {"choices": BASAL_RULES},
    "packing_basal_rule": {"choices": BASAL_RULES},
    "packing_time_step": {"lo": 0.0, "lo_open": True},
}


# ------------------------------------------------------------------------------ labels
def label(
    reduced_domain: bool,
    time_capped: bool,
    time_cap: float,
    basal_rule: str = "coulomb",
    intruder_basal_rule: str | None = None,
) -> str:
    """Human-readable honesty label of a run."""
    parts = ["reduced domain (not the paper's box)" if reduced_domain else "paper domain"]
    if time_capped:
        parts.append(f"time-capped at {time_cap:g} s (did not finish)")
    rules = (basal_rule,) if intruder_basal_rule is None else (basal_rule, intruder_basal_rule)
    dt_note = "" if all(r == "coulomb" for r in rules) else " (dt-dependent)"
    if intruder_basal_rule is None:
        parts.append(f"basal rule {basal_rule}{dt_note}")
    else:
        parts.append(f"basal rule {basal_rule} (grains), {intruder_basal_rule} (intruder)"
                     f"{dt_note}")  # fmt: skip
    return ", ".join(parts)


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
    scenario = spec.scenario  # the preset loaded and every setting checked, once
    cfg = scenario.config
    phi = scenario.packing_fraction
    cap_steps = ckpt.steps_of(spec.time_cap, cfg.time_step)
    identity = spec.identity()
    if ck is not None and Path(ck.directory).is_dir():
        clean_temp_files(ck.directory)  # a checkpoint half-written by a process that died
    start = ckpt.latest(ck.directory, identity, cap_steps) if resume and ck else None
    t_wall0 = time.perf_counter()
    if start is None:
        prep = None if progress is None else functools.partial(progress, "packing")
        sim = cached_packing(scenario, progress=prep)
        packing_wall = time.perf_counter() - t_wall0
        # the packing may have been prepared under another rule or time step (it is at rest, at
        # step 0): the run's rules and dt, each a new System (scenario's, checked there)
        sim.set_basal_rule(scenario.basal_rule, scenario.intruder_basal_rule)
        sim.set_time_step(scenario.time_step)
        if spec.initial_speed != 0.0:
            sim.state.vx[sim.system.intruder] = spec.initial_speed
            sim.reset_ledger()  # the balance counts from the launched state
    else:
        sim = start.sim  # rule and time step are the run's: they are part of the snapshot
        packing_wall = float(start.scalars["packing_wall_time_s"])
    system = sim.system
    dt = system.dt
    i = system.intruder
    b = system.bodies
    d_int = 2.0 * float(b.radius[i])
    target_x = float(cfg.intruder.target_x)
    basal = (
        float(b.mass[i]), system.gravity, float(b.basal_static[i]), float(b.basal_dynamic[i]),
        system.speed_threshold, system.basal_rule_of_intruder,
    )  # fmt: skip

    policy = make_policy(spec.policy, spec.omega, spec.F0)
    intr: dict[str, list] = {k: [] for k in (*_INTRUDER_SERIES, "step", "held")}
    cont: dict[str, list] = {k: [] for k in (*_CONTACT_SERIES, "step", "sectors")}
    if start is None:
        policy.reset(sim)
        step0 = sim.state.step
        t0 = sim.time
        x0 = sim.intruder_position[0]
    else:
        sc = start.scalars
        policy.restore(sc["policy"])  # not reset: that would set the drive's phase afresh
        step0, t0, x0 = int(sc["step0"]), float(sc["t0"]), float(sc["x0"])
        _restore_series(intr, cont, start)
    jam = M.JamDetector(spec.jam_window, spec.jam_min_progress, 1.0 if target_x >= x0 else -1.0)
    jam.reset(t0, x0)
    if start is not None:
        jam.restore(start.scalars["jam"])

    def sample_intruder() -> None:
        x, y = sim.intruder_position
        vx, vy = sim.intruder_velocity
        fhx, fhy = sim.drive_force()
        fcx, fcy = obs.intruder_contact_force(sim)
        bx, by, held = M.basal_force(fhx + fcx, fhy + fcy, vx, vy, *basal, fhx, fhy)
        row = (sim.time - t0, x, y, vx, vy, fhx, fhy, fcx, fcy, fhx + fcx + bx, fhy + fcy + by)
        for k, v in zip(_INTRUDER_SERIES, row, strict=True):
            intr[k].append(float(v))
        intr["step"].append(sim.state.step - step0)
        intr["held"].append(bool(held))

    def sample_contacts() -> None:
        c = sim.intruder_position
        cont["time"].append(sim.time - t0)
        cont["step"].append(sim.state.step - step0)
        cont["x"].append(c[0])
        cont["y"].append(c[1])
        r = SECTOR_RADIUS * d_int
        f = obs.contact_forces(sim)
        sectors = obs.contact_force_sectors(sim, c, r, N_SECTORS, forces=f)
        cont["sectors"].append(np.asarray(sectors, dtype=np.float64))
        cont["grain_contacts"].append(int(obs.grain_contacts_within(sim, c, r, forces=f)))
        # clipped to the box: a circle reaching past a wall is not diluted by the outside
        phi_local = obs.local_packing_fraction(sim, c, r, clip_to_box=True)
        cont["local_packing_fraction"].append(float(phi_local))
        cont["Z"].append(float(obs.coordination_number(sim, c, Z_RADIUS * d_int, forces=f)))

    def check_intruder() -> str | None:
        """The outcome the last intruder sample ends the run with, None to go on."""
        t, x = intr["time"][-1], intr["x"][-1]
        if M.reached_target(x0, x, target_x):
            return M.REACHED
        if jam.update(t, x):
            if policy.stop_on_jam or not policy.on_jam(sim):
                return M.JAMMED
            jam.reset(t, x)  # the policy reacted (after-jam switch): a fresh window
        return None

    def at_step(k: int) -> str | None:
        """Everything the run does at step k (on the sampling grids); an outcome, or None."""
        if k % spec.control_steps == 0:
            policy.control(sim)
        if k % spec.contact_every == 0:
            sample_contacts()
        if k % spec.sample_every == 0:
            sample_intruder()
            return check_intruder()
        return None

    wall_before = 0.0 if start is None else float(start.scalars["wall_time_s"])
    resumes = [] if start is None else [*start.scalars["resumes"], {
        "step": start.k, "code_version": code_version(),
        "from_code_version": start.scalars.get("code_version", "")}]  # fmt: skip
    if start is not None and resumes[-1]["from_code_version"] != resumes[-1]["code_version"]:
        print(f"undulate: resuming a checkpoint of code {resumes[-1]['from_code_version']} with "
              f"code {resumes[-1]['code_version']}: the result is the same bits only if the "
              "kernel did not change between them", file=sys.stderr)  # fmt: skip
    t_run0 = time.perf_counter()
    every_steps = None if ck is None else ck.every_steps(dt)
    written: list[int] = []
    last_wall = time.perf_counter()

    def save(k: int) -> None:
        nonlocal last_wall
        assert ck is not None
        scalars = {
            "step0": step0, "t0": t0, "x0": x0, "policy": policy.state(),
            "jam": jam.state(),
            "wall_time_s": wall_before + (time.perf_counter() - t_run0),
            "packing_wall_time_s": packing_wall, "resumes": resumes,
            "code_version": code_version(), "time_cap": float(spec.time_cap),
        }  # fmt: skip
        ckpt.write(ck.directory, sim, k, identity, _series_arrays(intr),
                   _contact_arrays(cont), sim.workspace.driven_log.copy(), scalars)  # fmt: skip
        written.append(k)
        ckpt.prune(ck.directory, ck.keep)
        last_wall = time.perf_counter()

    def due(k: int, k_last: int) -> bool:
        assert ck is not None
        if every_steps is not None and k // every_steps > k_last // every_steps:
            return True
        return ck.minutes is not None and time.perf_counter() - last_wall >= 60.0 * ck.minutes

    error = ""
    if start is None:
        sample_intruder()
        sample_contacts()
        sim.reset_driven_log()  # the kernel's per-step log of the intruder covers the run alone
    else:
        # the kernel's raw log, bit for bit
        sim.workspace.driven_log[:] = start.driven_log
    k = sim.state.step - step0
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
            outcome = at_step(k)
            if outcome is not None:
                break
            if ck is not None and k < cap_steps:
                stop = should_stop is not None and should_stop()
                if stop or due(k, k_last):
                    save(k)
                    k_last = k
                if stop:
                    raise RunInterrupted(k, Path(ck.directory))
        if outcome is None:  # the time cap
            # the state a longer cap would continue from (before the cap's own sample)
            in_use = bool(written) or start is not None  # "auto": this run checkpoints anyway
            if ck is not None and (ck.final or (ck.final is None and in_use)):
                if not (start is not None and start.k == k):
                    save(k)
            if k % spec.sample_every != 0:  # the cap fell between two samples: one more
                sample_intruder()
                outcome = check_intruder()
            outcome = outcome or M.TIME_CAP
    except SimulationError as exc:
        outcome, error = M.ERROR, str(exc)
    run_wall = wall_before + (time.perf_counter() - t_run0)
    steps = sim.state.step - step0

    series = _series_arrays(intr)
    contacts = _contact_arrays(cont)
    met = M.run_metrics(*(series[k] for k in _INTRUDER_SERIES))
    counts, edges = M.speed_histogram(M.speed(series["vx"], series["vy"]), spec.histogram_bins)
    energy = sim.energy().as_dict()
    duration = met["delta_t"]
    met["W_applied_ledger"] = energy["drive_work"] / duration if duration > 0 else float("nan")
    met["energy_balance_error"] = energy["relative_balance_error"]
    log = sim.driven_log()
    met["first_breakout_time"] = (
        (log.first_fast_step - step0) * dt if log.first_fast_step >= 0 else float("nan")
    )
    met["unheld_fraction"] = log.unheld_fraction
    met["max_speed_per_step"] = log.max_speed
    met.update(M.burst_statistics(series["time"], M.speed(series["vx"], series["vy"]),
                                  system.speed_threshold))  # fmt: skip
    if contacts["time"].size:
        met["mean_grain_contacts"] = float(np.mean(contacts["grain_contacts"]))
        met["mean_local_packing_fraction"] = float(np.mean(contacts["local_packing_fraction"]))
        met["mean_Z"] = float(np.mean(contacts["Z"]))
    else:
        met.update(mean_grain_contacts=np.nan, mean_local_packing_fraction=np.nan, mean_Z=np.nan)

    reduced = scenario.reduced_domain
    capped = outcome == M.TIME_CAP
    attrs: dict[str, Any] = {
        "format": RUN_FORMAT,
        "format_version": RUN_FORMAT_VERSION,
        "run_id": spec.run_id,
        "run_key": spec.key,
        "spec_json": to_json(spec.identity()),
        "config_json": to_json(config_to_dict(cfg)),
        "policy_json": to_json(policy.describe()),
        "code_version": code_version(),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "preset": spec.preset,
        "config_name": cfg.name,
        "packing_fraction": float(phi),
        "omega": float(spec.omega),
        "F0": float(spec.F0),
        "seed": int(spec.seed),
        "policy": spec.policy,
        "basal_rule": spec.basal_rule,
        "intruder_basal_rule": spec.intruder_basal_rule or spec.basal_rule,
        "packing_basal_rule": spec.packing_basal_rule or spec.basal_rule,
        "packing_time_step": float(spec.packing_time_step or cfg.time_step),
        "initial_speed": float(spec.initial_speed),
        "switch_time": _or_nan(getattr(policy, "switch_time", None)),
        "outcome": outcome,
        "error": error,
        "reduced_domain": bool(reduced),
        "time_cap": float(spec.time_cap),
        "time_capped": bool(capped),
        "paper_configuration": bool(not reduced and not capped and outcome != M.ERROR),
        "label": label(reduced, capped, spec.time_cap, spec.basal_rule, spec.intruder_basal_rule),
        "box": [cfg.box.length_x, cfg.box.length_y],
        "_system_box": system.box,  # the walls, for the H5MD box (not a root attribute)
        "n_bodies": int(system.n),
        "dt": float(dt),
        "steps": int(steps),
        "physical_time": float(steps * dt),
        "target_x": target_x,
        "x_start": float(x0),
        "intruder_diameter": d_int,
        "sample_every": spec.sample_every,
        "contact_every": spec.contact_every,
        "control_steps": spec.control_steps,
        "jam_window": spec.jam_window,
        "jam_min_progress": spec.jam_min_progress,
        "sector_radius": SECTOR_RADIUS * d_int,
        "z_radius": Z_RADIUS * d_int,
        "packing_cache_file": scenario.cache_path.name,
        "packing_wall_time_s": packing_wall,
        "wall_time_s": run_wall,
        "particle_steps_per_s": system.n * steps / run_wall if run_wall > 0 else float("nan"),
        # where the run was resumed from checkpoints (and with which code): provenance only
        "resumes_json": to_json(resumes),
    }
    final = {
        "x": sim.state.x.copy(),
        "y": sim.state.y.copy(),
        "radius": b.radius.copy(),
        "kind": b.kind.copy(),
    }
    attrs["content_sha256"] = content_hash(series, contacts, final)
    if out_path is not None:
        out_path = Path(out_path)
        out_path.parent.mkdir(parents=True, exist_ok=True)
        write_hdf5_atomic(
            out_path,
            lambda f: _write(f, attrs, met, energy, series, contacts, counts, edges, final),
        )
    if ck is not None and (written or start is not None):
        ckpt.prune(ck.directory, 1)  # the newest: a longer cap continues from it
    return summary_row(attrs, met, out_path)


class RunInterrupted(RuntimeError):
    """A run stopped on request (``should_stop``) after writing a checkpoint at ``step``."""

    def __init__(self, step: int, directory: Path):
        super().__init__(f"stopped at step {step}; checkpoint written to {directory}")
        self.step = step
        self.directory = directory


def _series_arrays(intr: dict[str, list]) -> dict[str, np.ndarray]:
    series = {k: np.asarray(v, dtype=np.float64) for k, v in intr.items() if k != "step"}
    series["step"] = np.asarray(intr["step"], dtype=np.int64)
    series["held"] = np.asarray(intr["held"], dtype=np.uint8)
    return series


def _restore_series(intr: dict[str, list], cont: dict[str, list], start: ckpt.Loaded) -> None:
    """Put a checkpoint's series back into the run's lists, as the run itself built them (Python
    floats and ints, bools, one sector array per sample): the same bits come out at the end."""
    for key in intr:
        a = start.intruder[key]
        intr[key] = [bool(v) for v in a] if key == "held" else a.tolist()
    for key in cont:
        a = start.contacts[key]
        cont[key] = [row.copy() for row in a] if key == "sectors" else a.tolist()


def _or_nan(v: float | None) -> float:
    return float("nan") if v is None else float(v)


def _contact_arrays(cont: dict[str, list]) -> dict[str, np.ndarray]:
    out = {k: np.asarray(cont[k], dtype=np.float64) for k in _CONTACT_SERIES}
    out["step"] = np.asarray(cont["step"], dtype=np.int64)
    out["grain_contacts"] = np.asarray(cont["grain_contacts"], dtype=np.int64)
    sectors = cont["sectors"]
    out["sectors"] = np.asarray(sectors, dtype=np.float64) if sectors else np.zeros((0, N_SECTORS))
    return out


def _attr(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return np.asarray(value, dtype=np.float64)
    return value


#: Units of the energy ledger's entries (J), "1" for the relative balance error.
def _energy_unit(name: str) -> str:
    return "1" if name.startswith("relative") else "J"


#: near-intruder series: (H5MD element name, key of the in-memory series, unit)
_NEAR_INTRUDER = (
    ("grain_contacts", "grain_contacts", None),
    ("local_packing_fraction", "local_packing_fraction", "1"),
    ("coordination_number", "Z", "1"),
    ("contact_force_sectors", "sectors", "N"),
)
#: intruder vector series: (H5MD element name, x key, y key, unit); ``force`` is the resultant
_INTRUDER_VECTORS = (
    ("position", "x", "y", "m"),
    ("velocity", "vx", "vy", "m s-1"),
    ("force", "frx", "fry", "N"),
    ("drive_force", "fhx", "fhy", "N"),
    ("contact_force", "fcx", "fcy", "N"),
)
_GZ = {"compression": "gzip", "shuffle": True}


def _write(f: h5py.File, attrs, met, energy, series, contacts, counts, edges, final) -> None:
    """The run file, H5MD 1.1 (format version 2): the intruder's series as the particles group
    ``intruder``, the final state of every body as ``all``, the near-intruder series, the speed
    histogram, the metrics and the energy ledger under ``observables``, every physical quantity
    with its unit; the run's parameters and labels as root attributes."""
    h5md.write_header(f, attrs["code_version"])
    box = attrs["_system_box"]
    intruder = f.create_group("particles/intruder")
    h5md.write_box(intruder, box)
    step = time = None
    for name, kx, ky, unit in _INTRUDER_VECTORS:
        value = np.stack([series[kx], series[ky]], axis=-1)[:, None, :]  # (T, 1 body, 2)
        g = h5md.write_series(intruder, name, value, unit, step=series["step"] if step is None
                              else step, time=series["time"] if time is None else time, **_GZ)
        step, time = g["step"], g["time"]
    h5md.write_series(intruder, "basal_held", series["held"][:, None], None, step=step, time=time)
    intruder.attrs["sample_every"] = attrs["sample_every"]

    body = f.create_group("particles/all")
    h5md.write_box(body, box)
    value = np.stack([final["x"], final["y"]], axis=-1)[None]  # (1 frame, N, 2)
    h5md.write_series(body, "position", value, "m", step=[attrs["steps"]],
                      time=[attrs["physical_time"]], **_GZ)  # fmt: skip
    h5md.write_fixed(body, "radius", final["radius"], "m", **_GZ)
    h5md.write_fixed(body, "species", final["kind"], None, **_GZ)

    near = f.create_group("observables/intruder")
    g = h5md.write_series(near, "position", np.stack([contacts["x"], contacts["y"]], axis=-1),
                          "m", step=contacts["step"], time=contacts["time"], **_GZ)  # fmt: skip
    for name, key, unit in _NEAR_INTRUDER:
        h5md.write_series(near, name, contacts[key], unit, step=g["step"], time=g["time"], **_GZ)
    near.attrs["sector_radius"] = attrs["sector_radius"]
    near.attrs["z_radius"] = attrs["z_radius"]
    near.attrs["n_sectors"] = N_SECTORS
    h5md.write_fixed(near, "speed_histogram_counts", counts, None)
    h5md.write_fixed(near, "speed_histogram_edges", edges, "m s-1")
    h5md.write_scalars(f.create_group("observables/metrics"), met, M.METRIC_UNITS)
    h5md.write_scalars(f.create_group("observables/energy"), energy,
                       {k: _energy_unit(k) for k in energy})  # fmt: skip
    for k, v in attrs.items():
        if not k.startswith("_"):
            f.attrs[k] = _attr(v)
    f.attrs["complete"] = True  # last: a file without it is not a finished run


def _read_parts(f: h5py.File) -> dict[str, dict[str, Any]]:
    """The in-memory groups of a run file of either format version: ``intruder``, ``contacts``
    and ``final`` (the arrays its content hash covers), ``histogram``, ``metrics``, ``energy``."""
    if not h5md.is_h5md(f):  # format version 1 (before H5MD)
        out = {
            key: {k: f[f"{name}/{k}"][()] for k in f[name]}
            for key, name in (
                ("intruder", "series/intruder"), ("contacts", "series/contacts"),
                ("histogram", "histogram"), ("final", "final"),
            )
        }  # fmt: skip
        for name in ("metrics", "energy"):
            out[name] = {k: _plain(v) for k, v in f[name].attrs.items()}
        return out
    intr = f["particles/intruder"]
    series: dict[str, Any] = {"time": intr["position/time"][()], "step": intr["position/step"][()]}
    for name, kx, ky, _ in _INTRUDER_VECTORS:
        v = intr[f"{name}/value"][()]
        series[kx], series[ky] = v[:, 0, 0], v[:, 0, 1]
    series["held"] = intr["basal_held/value"][()][:, 0]
    near = f["observables/intruder"]
    pos = near["position/value"][()]
    contacts: dict[str, Any] = {"time": near["position/time"][()],
                                "step": near["position/step"][()], "x": pos[:, 0], "y": pos[:, 1]}
    for name, key, _ in _NEAR_INTRUDER:
        contacts[key] = near[f"{name}/value"][()]
    body = f["particles/all"]
    p = body["position/value"][()][-1]
    final = {"x": p[:, 0].copy(), "y": p[:, 1].copy(), "radius": body["radius"][()],
             "kind": body["species"][()]}  # fmt: skip
    hist = {"counts": near["speed_histogram_counts"][()],
            "edges": near["speed_histogram_edges"][()]}  # fmt: skip
    out = {"intruder": series, "contacts": contacts, "final": final, "histogram": hist}
    for name in ("metrics", "energy"):
        out[name] = {k: _plain(ds[()]) for k, ds in f[f"observables/{name}"].items()}
    return out


# ------------------------------------------------------------------------------ reading
SUMMARY_COLUMNS = (
    "run_id", "preset", "packing_fraction", "omega", "F0", "seed", "policy", "basal_rule",
    "intruder_basal_rule", "packing_basal_rule", "initial_speed", "outcome",
    "reduced_domain", "time_cap", "time_capped", "delta_s", "delta_s_path", "delta_x", "delta_t",
    "mean_velocity", "mean_velocity_path", "first_breakout_time", "unheld_fraction",
    "max_speed_per_step", "fast_sample_fraction", "n_bursts", "mean_burst_duration",
    "W_applied", "W_res", "W_diss", "drag_x", "mean_grain_contacts",
    "mean_local_packing_fraction", "mean_Z", "energy_balance_error", "n_bodies", "steps",
    "wall_time_s", "particle_steps_per_s", "code_version", "error", "file",
)  # fmt: skip


def is_failed(row: Mapping[str, Any]) -> bool:
    """Whether a summary row is a run that blew up (outcome ``error``; the reason in ``error``)."""
    return row.get("outcome") == M.ERROR


def summary_row(attrs: Mapping[str, Any], met: Mapping[str, Any], path) -> dict[str, Any]:
    """One flat row of the sweep summary table."""
    row = {k: attrs[k] for k in SUMMARY_COLUMNS if k in attrs}
    row.update({k: met[k] for k in SUMMARY_COLUMNS if k in met})
    row["file"] = "" if path is None else Path(path).name
    return {k: _plain(row.get(k, "")) for k in SUMMARY_COLUMNS}


def _plain(v: Any) -> Any:
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def validate_run_file(path: str | os.PathLike[str], spec: RunSpec | None = None) -> dict | None:
    """The summary row of a finished, intact run file (matching ``spec`` if given), else None."""
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            a = {k: _plain(v) for k, v in f.attrs.items()}
            if a.get("format") != RUN_FORMAT or not a.get("complete", False):
                return None
            if spec is not None and a.get("run_key") != spec.key:
                return None
            parts = _read_parts(f)
            if content_hash(*(parts[k] for k in _HASHED)) != a.get("content_sha256"):
                return None
    except (OSError, KeyError, ValueError, RuntimeError, IndexError):
        return None
    return summary_row(a, parts["metrics"], path)


#: the groups a run file's ``content_sha256`` covers, in order
_HASHED = ("intruder", "contacts", "final")


def load_run(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A run file (either format version) as nested dicts: ``attrs``, ``metrics``, ``energy``,
    ``intruder``, ``contacts``, ``histogram``, ``final`` (arrays) and ``spec`` (decoded)."""
    with h5py.File(path, "r") as f:
        out: dict[str, Any] = {"attrs": {k: _plain(v) for k, v in f.attrs.items()}}
        out.update(_read_parts(f))
    out["spec"] = json.loads(out["attrs"]["spec_json"])
    out["path"] = str(path)
    return out


__all__ = [
    "N_SECTORS",
    "RUN_FORMAT",
    "SECTOR_RADIUS",
    "SUMMARY_COLUMNS",
    "Z_RADIUS",
    "RunInterrupted",
    "RunSpec",
    "code_version",
    "execute",
    "is_failed",
    "is_reduced_domain",
    "label",
    "load_run",
    "summary_row",
    "validate_run_file",
]
