"""The env's packings: a per-process cache of the prepared packings, the pick at reset, the
reset noise."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from dem_core import Simulation
from dem_core.cache import cache_path, cached_packing
from dem_core.schema import Integer, shown, validate

from .task import TaskSpec

_TEMPLATES: dict[str, Simulation] = {}


def packing_template(spec: TaskSpec, index: int) -> Simulation:
    """The cached packing number ``index`` (its seed) for ``spec``; do not modify it.

    Loaded through :func:`dem_core.cache.cached_packing` (built and saved on first use) and kept in
    memory for the life of the process, so a reset copies arrays instead of reading a file.
    """
    key = str(cache_path(spec.config, spec.packing_fraction, index, cache_dir=spec.cache_dir))
    sim = _TEMPLATES.get(key)
    if sim is None:
        sim = cached_packing(spec.config, spec.packing_fraction, index, cache_dir=spec.cache_dir)
        if sim.system.intruder < 0 or sim.system.box is None:
            raise ValueError(f"packing {key}: needs an intruder and walls")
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


__all__ = ["choose_packing", "packing_template", "perturb"]
