"""The env's packings: a per-process cache of the prepared packings, the driven start states
(the warm-up, cached on disk beside the packings), the pick at reset, the reset noise."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from dem_core import Simulation
from dem_core.preparation.cache import cached_packing, packing_rules, physics_source_hash
from dem_core.storage.snapshot import SnapshotError, read_snapshot, save_snapshot
from dem_core.support.hashing import json_hash, to_json
from dem_core.support.schema import Integer, shown, validate

from .task import TaskSpec

if TYPE_CHECKING:
    from dem_core.configuration.scenario import Scenario

_TEMPLATES: dict[str, Simulation] = {}
logger = logging.getLogger(__name__)
#: Bump when the warm-up procedure changes (old warm states are then rebuilt).
WARMUP_VERSION = 1


def packing_template(spec: TaskSpec, index: int) -> Simulation:
    """The cached packing number ``index`` (its seed) for ``spec``; do not modify it.

    Loaded through :func:`dem_core.preparation.cache.cached_packing` (built and saved on first use)
    and kept in memory for the life of the process, so a reset copies arrays instead of reading a
    file.
    """
    scenario = spec.scenario(index)
    key = _template_key(scenario)
    sim = _TEMPLATES.get(key)
    if sim is None:
        sim = cached_packing(scenario)
        if sim.system.intruder < 0 or sim.system.box is None:
            raise ValueError(f"packing {key}: needs an intruder and walls")
        _TEMPLATES[key] = sim
    return sim


def warmup_payload(spec: TaskSpec, index: int) -> dict:
    """What a warm start depends on: the packing's key, the reference schedule, its duration,
    and the run's basal rules where they are not the packing's own.

    The packing's key holds the rules it was prepared under
    (:func:`~dem_core.preparation.cache.packing_rules`), which can differ from the run's
    (``coulomb_before_drive`` shares the packings of ``coulomb``: no drive acts in a
    preparation), but a warm-up is driven, and there the two rules differ. The run's rules enter
    the payload only where they differ from the key's, so every other warm start keeps its key.
    """
    scenario = spec.scenario(index)
    payload = {
        "warmup_version": WARMUP_VERSION,
        "packing_key": scenario.packing_key,
        "physics_source": physics_source_hash(),
        "F0": spec.F0,
        "omega": spec.warmup_omega,
        "steps": spec.warmup_steps * spec.frame_skip,
        "time_step": spec.time_step,
    }
    if _run_rules(scenario) != packing_rules(scenario.packing_config):
        payload["basal_rule"], payload["intruder_basal_rule"] = _run_rules(scenario)
    return payload


def _run_rules(scenario: Scenario) -> tuple[str, str | None]:
    """(the grains' basal rule, the intruder's own or None) of the run."""
    return scenario.basal_rule, scenario.intruder_basal_rule


def _template_key(scenario: Scenario) -> str:
    """The in-memory key of a scenario's packing: twins (rules that share a packing file) share
    the file, not the loaded System, so that each steps under its own rules."""
    return f"{scenario.cache_path}@rules={_run_rules(scenario)}"


def warm_path(spec: TaskSpec, index: int):
    """``<packing file stem>-warm<key16>.h5`` beside the packing."""
    base = spec.scenario(index).cache_path
    return base.with_name(f"{base.stem}-warm{json_hash(warmup_payload(spec, index))[:16]}.h5")


def at_time_step(spec: TaskSpec, packing: Simulation) -> Simulation:
    """A copy of ``packing`` that steps at the task's ``time_step`` (the packing was prepared at
    the preset's)."""
    sim = packing.copy()
    if sim.system.dt != spec.time_step:
        sim.set_time_step(spec.time_step)
    return sim


def warm_up(spec: TaskSpec, packing: Simulation) -> Simulation:
    """A copy of ``packing`` driven for ``warmup_time`` by the reference schedule, the paper's
    sinusoid F = |F0 cos wt| i + F0 sin wt j at omega = ``warmup_omega`` (exact, in the core), at
    the task's time step."""
    sim = at_time_step(spec, packing)
    sim.set_drive(F0=spec.F0, omega=spec.warmup_omega, phase=0.0)
    sim.run(spec.warmup_steps * spec.frame_skip)
    return sim


def start_template(spec: TaskSpec, index: int) -> Simulation:
    """The state an episode on packing ``index`` starts from; do not modify it.

    With ``warmup_time`` = 0 the packing at rest (:func:`packing_template`, a copy stepping at
    the task's ``time_step`` if that is not the preset's); else the packing
    after the warm-up (:func:`warm_up`), built once, saved atomically beside the packing (a
    snapshot with its key and checksum, rebuilt when unreadable or stale) and kept in memory.
    """
    if spec.warmup_steps == 0:
        packing = packing_template(spec, index)
        if packing.system.dt == spec.time_step:
            return packing
        key = f"{_template_key(spec.scenario(index))}@dt={spec.time_step!r}"
        if key not in _TEMPLATES:
            _TEMPLATES[key] = at_time_step(spec, packing)
        return _TEMPLATES[key]
    path = warm_path(spec, index)
    key = str(path)
    sim = _TEMPLATES.get(key)
    if sim is not None:
        return sim
    scenario = spec.scenario(index)
    payload = warmup_payload(spec, index)
    want = json_hash(payload)
    if path.exists():
        try:
            # the task's rules, checked where they entered: stored names equal to them are not
            # matched again (any other stored name is)
            sim, attrs = read_snapshot(path, rules=scenario.rule_indices)
            if attrs.get("warmup_key") != want:
                raise ValueError(f"stale key {attrs.get('warmup_key')!r}")
            # a state warmed under other rules is another state, whatever its key says (files
            # written before the rules entered the key)
            stored = (sim.system.basal_rule, sim.system.intruder_basal_rule)
            if stored != _run_rules(scenario):
                raise ValueError(f"warmed under basal rules {stored}, the run's are "
                                 f"{_run_rules(scenario)}")
        except (SnapshotError, ValueError, OSError) as exc:
            logger.warning("warm start cache: discarding bad entry %s: %s", path, exc)
            path.unlink(missing_ok=True)
            sim = None
    if sim is None:
        t0 = time.perf_counter()
        sim = warm_up(spec, packing_template(spec, index))
        wall = time.perf_counter() - t0
        path.parent.mkdir(parents=True, exist_ok=True)
        save_snapshot(sim, path, {
            "warmup_key": want, "warmup_payload": to_json(payload),
            "warmup_wall_time_s": wall,
        })  # fmt: skip
    if not math.isfinite(sim.intruder_position[0]):
        raise ValueError(f"warm start {path}: the intruder position is not finite")
    _TEMPLATES[key] = sim
    return sim


def choose_packing(spec: TaskSpec, rng: np.random.Generator, seed: int | None, options) -> int:
    """Packing index: ``options["packing"]`` if given, else ``seed % n_packings``, else drawn."""
    if options is not None and not isinstance(options, Mapping):
        raise ValueError(f"options: got {shown(options)}; must be a mapping or None")
    if options and options.get("packing") is not None:
        last = spec.n_packings - 1
        return validate(Integer(0, last), options["packing"], ValueError, "options['packing']")
    if seed is not None:
        return validate(Integer(0), seed, ValueError, "seed") % spec.n_packings
    return int(rng.integers(spec.n_packings))


def perturb(sim: Simulation, spec: TaskSpec, rng: np.random.Generator) -> None:
    """Add U(-s, s) m/s to every free body's velocity components (s = reset_noise_scale)."""
    s = spec.reset_noise_scale
    if s <= 0.0:
        return
    n = sim.system.n
    free = sim.system.bodies.fixed == 0
    sim.state.vx[:] += np.where(free, rng.uniform(-s, s, n), 0.0)  # in place: a batch row's view
    sim.state.vy[:] += np.where(free, rng.uniform(-s, s, n), 0.0)


__all__ = [
    "choose_packing", "packing_template", "perturb", "start_template", "warm_path", "warm_up",
]  # fmt: skip
