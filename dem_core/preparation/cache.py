"""Prepared packings as cached HDF5 artefacts (docs/model.md §10).

Preparing a packing costs seconds (small preset) to minutes (paper system), and every episode,
sweep run and test starts from one, so :func:`cached_packing` keeps each packing as a snapshot
file keyed by a SHA-256 of *everything that determines it*: the physics and geometry of the config
(not the drive, which the preparation does not use), the grain counts of the requested packing
fraction, the seed, the :class:`~dem_core.preparation.packing.PackingProtocol`, and
:data:`PACKING_ALGORITHM_VERSION` and a hash of the source of the modules whose code decides the
bits a preparation produces (:data:`PHYSICS_SOURCES`): editing the integrator, the contact law or
the preparation makes old entries miss (their key no longer matches), and they are rebuilt.

A cache entry is trusted only if it opens, passes the snapshot's own content checksum, carries the
expected key, and its position/velocity/radius checksum matches. Anything else (truncated, corrupt,
stale, edited) is logged, deleted and rebuilt; a bad entry is never used. Writes are atomic
(:mod:`dem_core.support.files`), so concurrent builders of the same entry at worst both build it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import math
import os
import re
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..configuration.config import (
    ConfigError,
    SimulationConfig,
    config_to_dict,
    load_config,
    match_packing_fraction,
    preparation_rule,
)
from ..configuration.run_defaults import PACKING_FRACTION
from ..configuration.scenario import (
    PresetSource,
    Scenario,
    run_configs,
    source_name,
)
from ..configuration.system import GRAIN
from ..engine.simulation import Simulation
from ..storage.hdf5 import SnapshotError
from ..storage.snapshot import read_snapshot, save_snapshot
from ..support.files import clean_temp_files
from ..support.hashing import json_hash, to_json
from ..support.notices import PreparationProgress
from ..support.schema import Number, validate
from .packing import PackingProtocol, prepare_packing

#: Version of the packing preparation; part of every cache key (bump to invalidate the cache).
PACKING_ALGORITHM_VERSION = 3

#: Modules whose code determines a prepared packing bit for bit.
PHYSICS_SOURCES = (
    "support/jit.py", "physics/contact.py", "physics/basal.py", "physics/walls.py",
    "physics/drive.py", "engine/integrator.py", "engine/forces.py", "engine/layout.py",
    "engine/kernel.py", "physics/neighbors.py",
    "preparation/packing.py", "engine/simulation.py", "configuration/system.py",
)  # fmt: skip


def physics_source_hash() -> str:
    """sha256 over the source of :data:`PHYSICS_SOURCES` (cached per process)."""
    global _SOURCE_HASH
    if _SOURCE_HASH is None:
        h = hashlib.sha256()
        root = Path(__file__).resolve().parents[1]  # dem_core/
        for name in PHYSICS_SOURCES:
            h.update(name.encode())
            h.update((root / name).read_bytes())
        _SOURCE_HASH = h.hexdigest()
    return _SOURCE_HASH


_SOURCE_HASH: str | None = None

#: The default preparation (a frozen dataclass, so one shared instance is safe as a default).
DEFAULT_PROTOCOL = PackingProtocol()

#: Environment variable naming the cache directory.
CACHE_DIR_ENV = "UNDULATE_CACHE_DIR"

#: Config sections that determine a packing (everything but the name, the drive, the other
#: packing fractions' counts and the default packing fraction).
KEY_SECTIONS = (
    "materials",
    "intruder",
    "grains",
    "box",
    "contacts",
    "basal_friction",
    "time_step",
    "numerics",
)

logger = logging.getLogger(__name__)


def default_cache_dir() -> Path:
    """``$UNDULATE_CACHE_DIR`` if set, else ``~/.cache/undulate/packings``."""
    env = os.environ.get(CACHE_DIR_ENV)
    if env:
        return Path(env).expanduser()
    return Path.home() / ".cache" / "undulate" / "packings"


def check_cache_dir(cache_dir: str | os.PathLike[str] | None = None) -> Path:
    """The packing cache folder (``cache_dir``, else :func:`default_cache_dir`), created if
    missing; a ValueError naming it if it is a file or cannot be created (checked before a
    packing is prepared, not after minutes of work)."""
    root = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    if root.exists() and not root.is_dir():
        raise ValueError(f"packing cache {root}: exists and is not a directory (give a folder: "
                         f"--cache-dir or ${CACHE_DIR_ENV})")  # fmt: skip
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise ValueError(f"packing cache {root}: cannot be created ({reason})") from None
    return root


def _config(config: Any) -> SimulationConfig:
    return config if isinstance(config, SimulationConfig) else load_config(config)


def resolve_packing_fraction(cfg: SimulationConfig, packing_fraction: Any) -> float:
    """The key of ``cfg.packings`` matching ``packing_fraction`` (None: the config's default).

    A fraction's one check where its preset is known, for an entrance that hands the fraction
    on unchecked (the env's task): a float that matches a key is that key (the table's keys are
    checked fractions); anything else is checked as a fraction first (a number in (0, 1), in the
    entrances' words: ``packing_fraction: got 1.5; must be in (0, 1)``) and then against the
    table (a :class:`ConfigError` naming the keys).
    """
    if packing_fraction is None:
        return cfg.packing_fraction
    if type(packing_fraction) is float:
        key = match_packing_fraction(cfg.packings, packing_fraction, missing=None)
        if key is not None:
            return key
    # the range as every entrance words it (dem_core.configuration.run_defaults)
    phi = validate(Number(**PACKING_FRACTION), packing_fraction, ConfigError, "packing_fraction")
    return match_packing_fraction(cfg.packings, phi)


def resolve_scenario(
    preset: PresetSource,
    overrides: Mapping[str, Any] | None = None,
    *,
    packing_fraction: float | None = None,
    seed: int = 0,
    protocol: PackingProtocol = DEFAULT_PROTOCOL,
    rules: Mapping[str, str | None] | None = None,
    packing_basal_rule: str | None = None,
    packing_time_step: float | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
) -> Scenario:
    """The :class:`~dem_core.configuration.scenario.Scenario` of a run, resolved once.

    The preset and ``overrides`` are loaded and validated with the run's basal ``rules``
    (:func:`~dem_core.configuration.scenario.run_configs`), the packing fraction matched against
    the table (None: the config's default), and the packing's cache key and file computed from
    the packing's configuration, ``seed`` and ``protocol``.
    """
    cfg, packing = run_configs(preset, overrides, rules=rules,
                               packing_basal_rule=packing_basal_rule,
                               packing_time_step=packing_time_step)  # fmt: skip
    phi = resolve_packing_fraction(cfg, packing_fraction)
    key = _key(packing, phi, seed, protocol)  # phi is a key of the table now: not matched again
    return Scenario(
        preset=source_name(preset), config=cfg, packing_config=packing, packing_fraction=phi,
        seed=int(seed), protocol=protocol, packing_key=key,
        cache_path=_cache_file(packing, phi, seed, key, cache_dir),
    )  # fmt: skip


def scenario_with_seed(scenario: Scenario, seed: int) -> Scenario:
    """``scenario`` with packing seed ``seed``: its packing's cache key and file follow from the
    seed, everything else (configurations, packing fraction, protocol) is the scenario's, not
    loaded or matched again."""
    cfg, phi = scenario.packing_config, scenario.packing_fraction
    key = _key(cfg, phi, seed, scenario.protocol)
    return dataclasses.replace(
        scenario, seed=int(seed), packing_key=key,
        cache_path=_cache_file(cfg, phi, seed, key, scenario.cache_path.parent),
    )  # fmt: skip


def key_payload(
    cfg: SimulationConfig, packing_fraction: float, seed: int, protocol: PackingProtocol
) -> dict[str, Any]:
    """The canonical description hashed into the cache key."""
    return _payload(cfg, resolve_packing_fraction(cfg, packing_fraction), seed, protocol)


def packing_rules(cfg: SimulationConfig) -> tuple[str, str | None]:
    """The basal rules a packing's key holds for ``cfg``: (the grains' rule, the intruder's own or
    None), each as the rule it prepares under. Rules that prepare the same packing bit for bit
    share it (no drive acts in a preparation), and the intruder's rule is named only where it
    prepares another packing than the grains'."""
    bf = cfg.basal_friction
    rule = preparation_rule(bf.rule)
    intruder = None if bf.intruder_rule is None else preparation_rule(bf.intruder_rule)
    return rule, (intruder if intruder != rule else None)


def _payload(
    cfg: SimulationConfig, phi: float, seed: int, protocol: PackingProtocol
) -> dict[str, Any]:
    """:func:`key_payload` of ``phi``, a key of ``cfg.packings`` (already matched)."""
    full = config_to_dict(cfg)
    config = {name: full[name] for name in KEY_SECTIONS}
    rule, intruder_rule = packing_rules(cfg)
    config["basal_friction"] = {**config["basal_friction"], "rule": rule}
    config["basal_friction"].pop("intruder_rule", None)
    if intruder_rule is not None:
        config["basal_friction"]["intruder_rule"] = intruder_rule
    # The radii are concatenated in species order before the seeded shuffle, so the order of the
    # species matters although canonical JSON sorts mapping keys.
    config["species_order"] = list(cfg.grains.species)
    config["counts"] = dict(cfg.packings[phi].counts)
    return {
        "algorithm_version": PACKING_ALGORITHM_VERSION,
        "physics_source": physics_source_hash(),
        "config": config,
        "packing_fraction": float(phi),
        "seed": int(seed),
        "protocol": dataclasses.asdict(protocol),
    }


def packing_key(
    config: Any,
    packing_fraction: float | None,
    seed: int,
    protocol: PackingProtocol = DEFAULT_PROTOCOL,
) -> str:
    """SHA-256 (hex) of the canonical JSON of :func:`key_payload`."""
    cfg = _config(config)
    return _key(cfg, resolve_packing_fraction(cfg, packing_fraction), seed, protocol)


def _key(cfg: SimulationConfig, phi: float, seed: int, protocol: PackingProtocol) -> str:
    """:func:`packing_key` of ``phi``, a key of ``cfg.packings`` (already matched)."""
    return json_hash(_payload(cfg, phi, seed, protocol))


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "config"


def cache_path(
    config: Any,
    packing_fraction: float | None,
    seed: int,
    protocol: PackingProtocol = DEFAULT_PROTOCOL,
    cache_dir: str | os.PathLike[str] | None = None,
) -> Path:
    """Where :func:`cached_packing` keeps a packing: ``{preset}-phi{phi}-seed{seed}-{key16}.h5``."""
    cfg = _config(config)
    phi = resolve_packing_fraction(cfg, packing_fraction)
    return _cache_file(cfg, phi, seed, _key(cfg, phi, seed, protocol), cache_dir)


def _cache_file(
    cfg: SimulationConfig, phi: float, seed: int, key: str, cache_dir: Any
) -> Path:
    root = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    return root / f"{_safe(cfg.name)}-phi{phi}-seed{int(seed)}-{key[:16]}.h5"


def state_checksum(sim: Simulation) -> str:
    """SHA-256 of positions, velocities, spins and radii (float64 little-endian, in that order)."""
    h = hashlib.sha256()
    st = sim.state
    for a in (st.x, st.y, st.vx, st.vy, st.omega, sim.system.bodies.radius):
        h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    return h.hexdigest()


def _verify(path: Path, key: str, rules: Mapping[str, int] | None = None) -> Simulation:
    """The cached Simulation, or ValueError/SnapshotError saying why the entry is unusable.
    ``rules``: checked rule names and their indices (:func:`read_snapshot`)."""
    # content checksum, format, datasets and rule names checked here
    sim, attrs = read_snapshot(path, rules=rules)
    if attrs.get("packing_key") != key:
        raise ValueError(f"stale key {attrs.get('packing_key')!r} (expected {key!r})")
    if attrs.get("checksum") != state_checksum(sim):
        raise ValueError("position/velocity/radius checksum mismatch")
    return sim


def cached_packing(
    config: Any,
    packing_fraction: float | None = None,
    seed: int = 0,
    protocol: PackingProtocol = DEFAULT_PROTOCOL,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> Simulation:
    """The packing :func:`~dem_core.preparation.packing.prepare_packing` would give, from the cache
    if valid.

    ``progress(done, total)`` is called during a preparation (steps; see ``prepare_packing``).

    A valid entry is loaded (milliseconds); a missing one is built and saved; an invalid one
    (unreadable, corrupt, stale key, checksum mismatch) is logged as a warning, deleted, rebuilt
    and saved again. The returned Simulation is the same, bit for bit, either way.

    ``config`` may be a :class:`~dem_core.configuration.scenario.Scenario`: its packing (the
    packing configuration, fraction, seed, protocol, key and file, resolved once) is used and the
    other arguments but ``progress`` are ignored.
    """
    rules = None  # a file read for a bare configuration: its rule names checked in full
    if isinstance(config, Scenario):
        cfg, phi, seed = config.packing_config, config.packing_fraction, config.seed
        protocol, key, path = config.protocol, config.packing_key, config.cache_path
        # the scenario's rules, checked where they entered: a stored name equal to one of them
        # (the key encodes the packing's rule) takes its index instead of being matched again
        rules = config.rule_indices
    else:
        cfg = _config(config)
        phi = resolve_packing_fraction(cfg, packing_fraction)
        key = _key(cfg, phi, seed, protocol)
        path = _cache_file(cfg, phi, seed, key, cache_dir)
    if path.exists():
        try:
            sim = _verify(path, key, rules)
        except (SnapshotError, ValueError, OSError) as exc:
            logger.warning("packing cache: discarding bad entry %s: %s", path, exc)
            try:
                path.unlink()
            except FileNotFoundError:
                pass
        else:
            logger.debug("packing cache: hit %s", path)
            sim.system.metadata["config"] = cfg.name
            # it may have been built under a twin (rules the key shares): then the config's rules
            # are set; the config checked them
            rules = (cfg.basal_friction.rule, cfg.basal_friction.intruder_rule)
            if (sim.system.basal_rule, sim.system.intruder_basal_rule) != rules:
                sim.set_basal_rule(*rules)
            return sim
    logger.info("packing cache: building %s (phi = %s, seed = %s)", path.name, phi, seed)
    t0 = time.perf_counter()
    check_cache_dir(path.parent)
    shown = None
    if progress is None:  # say what the wait is for (seconds to a minute), once per packing
        shown = PreparationProgress(f"{cfg.name} phi = {phi:g} seed {seed}", path)
        progress = shown
    sim = prepare_packing(cfg, phi, seed, protocol, progress=progress)
    wall = time.perf_counter() - t0
    if shown is not None:
        shown.close()
    path.parent.mkdir(parents=True, exist_ok=True)
    clean_temp_files(path.parent)  # leftovers of writers that died (a full disk, a kill)
    attrs = {
        "packing_key": key,
        "packing_key_payload": to_json(_payload(cfg, phi, seed, protocol)),
        "packing_algorithm_version": PACKING_ALGORITHM_VERSION,
        "checksum": state_checksum(sim),
        "preparation_wall_time_s": wall,
        "quality": to_json(packing_quality(sim, cfg)),
        "config_name": cfg.name,
        "packing_fraction": float(phi),
        "seed": int(seed),
    }
    save_snapshot(sim, path, attrs)
    return sim


def packing_quality(
    sim: Simulation, config: Any = None, *, settle_steps: int = 0
) -> dict[str, Any]:
    """Independent checks of a packing: counts, overlaps, kinetic energy, containment.

    Overlaps are recomputed from the positions with a k-d tree (scipy), not from the simulation's
    neighbour list, so a bug in the list cannot hide an overlap. ``config`` (default: the preset
    named in ``sim.system.metadata["config"]``, if loadable) names the species and the intruder's
    start; without it, counts are keyed by diameter in metres.

    ``prepare_packing`` zeroes the velocities at hand-over, so the kinetic energy of a fresh
    packing is 0 by construction. With ``settle_steps`` > 0 a copy is also run that many steps
    (``sim`` is untouched) and the kinetic energy and largest displacement it reaches are reported:
    a relaxed packing stays put, held by static basal friction; residual forces would set it moving.
    """
    cfg = None
    if config is not None:
        cfg = _config(config)
    else:
        try:
            cfg = load_config(sim.system.metadata.get("config", ""))
        except (ConfigError, TypeError):
            cfg = None
    st, b = sim.state, sim.system.bodies
    x, y, r = st.x, st.y, b.radius
    grains = b.kind == GRAIN
    counts: dict[str, int] = {}
    if cfg is not None:
        for name, sp in cfg.grains.species.items():
            counts[name] = int(np.count_nonzero(grains & (np.abs(r - 0.5 * sp.diameter) < 1e-12)))
        counts["unmatched"] = int(np.count_nonzero(grains)) - sum(counts.values())
    else:
        for radius in np.unique(r[grains]):
            counts[f"{2.0 * radius:g}"] = int(np.count_nonzero(grains & (r == radius)))
    d_small = 2.0 * float(r[grains].min()) if grains.any() else 2.0 * float(r.min())

    # Pair overlaps: every pair closer than the two largest radii together is a candidate.
    top = np.sort(r)[-2:] if r.size > 1 else r
    # Imported here: scipy is a runtime dependency, but only this check needs it, and importing
    # it costs ~0.3 s that every env/CLI start would otherwise pay.
    from scipy.spatial import cKDTree

    tree = cKDTree(np.column_stack([x, y]))
    pairs = tree.query_pairs(float(top.sum()), output_type="ndarray")
    max_pair = 0.0
    n_overlapping = 0
    if pairs.size:
        i, j = pairs[:, 0], pairs[:, 1]
        overlap = r[i] + r[j] - np.hypot(x[i] - x[j], y[i] - y[j])
        max_pair = max(0.0, float(overlap.max()))
        n_overlapping = int(np.count_nonzero(overlap > 0.0))

    max_wall = 0.0
    n_outside = 0
    if sim.system.box is not None:
        x_lo, x_hi, y_lo, y_hi = sim.system.box
        wall = np.max(np.stack([x_lo - (x - r), (x + r) - x_hi, y_lo - (y - r), (y + r) - y_hi]), 0)
        max_wall = max(0.0, float(wall.max()))
        # Outside: the centre is not in the box, or the disk pokes through a wall by more than
        # the overlap the integrator would accept.
        centre_out = (x < x_lo) | (x > x_hi) | (y < y_lo) | (y > y_hi)
        n_outside = int(np.count_nonzero(centre_out | (wall > sim.system.max_overlap_ratio * r)))

    e_t, e_r = sim.kinetic_energy()
    n_grains = int(np.count_nonzero(grains))
    out: dict[str, Any] = {
        "n_bodies": int(sim.system.n),
        "n_grains": n_grains,
        "counts": counts,
        "small_diameter": d_small,
        "max_overlap": max_pair,
        "max_overlap_fraction": max_pair / d_small,
        "max_wall_overlap": max_wall,
        "max_wall_overlap_fraction": max_wall / d_small,
        "n_overlapping_pairs": n_overlapping,
        "kinetic_energy": float(e_t + e_r),
        "kinetic_energy_per_grain": float(e_t + e_r) / max(n_grains, 1),
        "n_outside_box": n_outside,
    }
    if settle_steps > 0:
        probe = sim.copy()
        probe.run(int(settle_steps))
        e_t, e_r = probe.kinetic_energy()
        out["settle_steps"] = int(settle_steps)
        out["kinetic_energy_after_settle"] = float(e_t + e_r)
        out["kinetic_energy_per_grain_after_settle"] = float(e_t + e_r) / max(n_grains, 1)
        out["max_displacement_after_settle"] = float(
            np.max(np.hypot(probe.state.x - x, probe.state.y - y))
        )
    i = sim.system.intruder
    if i >= 0:
        out["intruder_position"] = [float(x[i]), float(y[i])]
        if cfg is not None:
            x0, y0 = cfg.intruder.start
            out["intruder_displacement"] = math.hypot(float(x[i]) - x0, float(y[i]) - y0)
    return out


def paper_system(
    config="paper",
    packing_fraction: float | None = None,
    seed: int = 0,
    *,
    cache_dir: str | os.PathLike[str] | None = None,
) -> Simulation:
    """The paper's system (or another preset's), prepared, with the config's drive switched on.

    The packing comes from the packing cache (:func:`cached_packing`, default
    protocol; ``cache_dir`` or ``$UNDULATE_CACHE_DIR``): the first call prepares it (~15 s for the
    paper's box), later ones load it in milliseconds, bit for bit the same.
    """
    cfg = config if isinstance(config, SimulationConfig) else load_config(config)
    sim = cached_packing(cfg, packing_fraction, seed, cache_dir=cache_dir)
    sim.set_drive(F0=cfg.drive.F0, omega=cfg.drive.omega, phase=0.0)
    return sim


__all__ = [
    "paper_system",
    "CACHE_DIR_ENV",
    "check_cache_dir",
    "packing_rules",
    "DEFAULT_PROTOCOL",
    "KEY_SECTIONS",
    "PACKING_ALGORITHM_VERSION",
    "cache_path",
    "cached_packing",
    "default_cache_dir",
    "key_payload",
    "packing_key",
    "packing_quality",
    "resolve_packing_fraction",
    "resolve_scenario",
    "scenario_with_seed",
    "state_checksum",
]
