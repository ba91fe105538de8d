"""Packing preparation (docs/model.md §10): a relaxed bidisperse monolayer, intruder at its start.

The paper places grains at random in a region larger than the box and compresses them until the box
is filled. We do the equivalent in the box's own frame: grains are placed at random (random
sequential addition, no overlaps) with radii shrunk by a factor s0, then grown back to full size in
small stages with frictionless, strongly damped contacts while basal friction drains kinetic energy
(shrinking the radii by s is the same geometry as a box larger by 1/s, compressed). A final stage
relaxes with the real coefficients, the intruder free. The intruder is held fixed at its start
position while the grains grow. Everything is deterministic from ``seed``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..configuration.config import SimulationConfig, load_config, match_packing_fraction
from ..configuration.system import GRAIN, INTRUDER, system_from_config
from ..engine.simulation import Simulation
from ..physics.contact import damping_beta
from ..support.jit import njit
from ..support.schema import (
    AnyMapping,
    Integer,
    Number,
    check_arguments,
    check_arguments_mapping,
    validate,
)


@njit
def _random_sequential_addition(radius, fixed_x, fixed_y, fixed_r, box, seed, max_attempts):
    """Place disks of the given radii one by one without overlaps; -1 in `ok` if one failed."""
    np.random.seed(seed)
    n = radius.shape[0]
    x = np.empty(n)
    y = np.empty(n)
    r_max = max(radius.max(), 1e-12)
    cell = 2.0 * r_max
    nx = int((box[1] - box[0]) / cell) + 1
    ny = int((box[3] - box[2]) / cell) + 1
    head = np.full(nx * ny, -1, dtype=np.int64)
    link = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        r = radius[i]
        placed = False
        for _ in range(max_attempts):
            px = box[0] + r + (box[1] - box[0] - 2.0 * r) * np.random.random()
            py = box[2] + r + (box[3] - box[2] - 2.0 * r) * np.random.random()
            clash = False
            for f in range(fixed_x.shape[0]):
                dx = px - fixed_x[f]
                dy = py - fixed_y[f]
                if dx * dx + dy * dy < (r + fixed_r[f]) ** 2:
                    clash = True
                    break
            if clash:
                continue
            cx = int((px - box[0]) / cell)
            cy = int((py - box[2]) / cell)
            for jy in range(max(cy - 1, 0), min(cy + 2, ny)):
                for jx in range(max(cx - 1, 0), min(cx + 2, nx)):
                    j = head[jx + nx * jy]
                    while j >= 0 and not clash:
                        dx = px - x[j]
                        dy = py - y[j]
                        if dx * dx + dy * dy < (r + radius[j]) ** 2:
                            clash = True
                        j = link[j]
            if clash:
                continue
            x[i] = px
            y[i] = py
            c = cx + nx * cy
            link[i] = head[c]
            head[c] = i
            placed = True
            break
        if not placed:
            return x, y, i
    return x, y, -1


_Fraction = Number(0.0, 1.0, lo_open=True, hi_open=True)
_Restitution = Number(0.0, 1.0, lo_open=True)
_Positive = Number(0.0, lo_open=True)
_AtLeastOne = Integer(1)
_Count = Integer(0)


@dataclass(frozen=True)
class PackingProtocol:
    """Parameters of the preparation (all in steps of the config's dt); validated on construction
    (a ``ValueError`` naming the field), so that no value makes another packing or never ends."""

    initial_packing_fraction: _Fraction = 0.40  # of the shrunk grains at placement
    growth_stages: _AtLeastOne = 60
    steps_per_stage: _AtLeastOne = 400
    growth_restitution: _Restitution = 0.1  # strong damping while growing
    relax_steps: _Count = 60_000  # final relaxation with the real coefficients (upper bound)
    relax_chunk: _AtLeastOne = 1_000
    # J: stop relaxing once the mean translational kinetic energy is below this (a 4 mm grain at
    # 2e-5 m/s, 25x below the basal speed threshold v')
    kinetic_energy_per_grain: _Positive = 1e-14

    def __post_init__(self) -> None:
        for name, value in check_arguments(self, None, ValueError, "packing_protocol").items():
            object.__setattr__(self, name, value)

    @classmethod
    def from_overrides(
        cls, overrides: Mapping[str, Any] | None, base: PackingProtocol | None = None
    ) -> PackingProtocol:
        """``base`` (default: the default protocol) with the fields of ``overrides`` replaced;
        a ``ValueError`` naming ``packing_protocol.<field>`` for an unknown or bad one."""
        merged = {**dataclasses.asdict(base or cls()), **dict(validate(AnyMapping, overrides,
                  ValueError, "packing_protocol"))}  # fmt: skip
        if not set(merged) <= _PROTOCOL_FIELDS:  # an unknown key: the schema's error names it
            check_arguments_mapping(cls, merged, ValueError, "packing_protocol")
        return cls(**merged)  # its fields checked once, by the constructor


_PROTOCOL_FIELDS = frozenset(f.name for f in dataclasses.fields(PackingProtocol))


def grain_radii(cfg: SimulationConfig, packing_fraction: float, seed: int) -> np.ndarray:
    """The Table III grain radii for ``packing_fraction``, in a seed-determined random order."""
    key = _packing_key(cfg, packing_fraction)
    counts = cfg.packings[key].counts
    radii = np.concatenate(
        [np.full(counts[name], 0.5 * sp.diameter) for name, sp in cfg.grains.species.items()]
    )
    return np.random.default_rng(seed).permutation(radii)


def spatial_order(x: np.ndarray, y: np.ndarray, column_width: float, x_lo: float) -> np.ndarray:
    """Permutation visiting points column by column, alternating up and down (a snake)."""
    column = np.floor((x - x_lo) / column_width).astype(np.int64)
    along = np.where(column % 2 == 0, y, -y)
    return np.lexsort((along, column))


def _packing_key(cfg: SimulationConfig, packing_fraction: float | None) -> float:
    if packing_fraction is None:
        return cfg.packing_fraction
    return match_packing_fraction(cfg.packings, packing_fraction)


def prepare_packing(
    config="paper",
    packing_fraction: float | None = None,
    seed: int = 0,
    protocol: PackingProtocol = PackingProtocol(),
    progress: Callable[[float, float], None] | None = None,
) -> Simulation:
    """A relaxed packing at rest with the intruder (body 0) at its start position, drive off.

    Returns a :class:`Simulation` with the config's full physics. Raises ``ConfigError`` if the
    packing fraction is not in the config's table, ``RuntimeError`` if placement fails.
    ``progress(done, total)`` is called after each growth stage and relaxation chunk, in steps;
    ``total`` is the most the preparation can take (relaxation stops early once at rest).
    """
    cfg = config if isinstance(config, SimulationConfig) else load_config(config)
    key = _packing_key(cfg, packing_fraction)
    grains = grain_radii(cfg, key, seed)
    r_int = 0.5 * cfg.intruder.diameter
    radius = np.concatenate([[r_int], grains])
    kind = np.concatenate([[INTRUDER], np.full(grains.size, GRAIN)])
    area = cfg.box.length_x * cfg.box.length_y
    phi_grains = np.pi * np.sum(grains**2) / area
    s0 = min(1.0, np.sqrt(protocol.initial_packing_fraction / phi_grains))
    hx, hy = 0.5 * cfg.box.length_x, 0.5 * cfg.box.length_y
    box = np.array([-hx, hx, -hy, hy])
    x0, y0 = cfg.intruder.start
    gx, gy, failed = _random_sequential_addition(
        grains * s0, np.array([x0]), np.array([y0]), np.array([r_int]), box, seed, 100_000
    )
    if failed >= 0:
        raise RuntimeError(
            f"prepare_packing: could not place grain {failed} of {grains.size} at "
            f"initial_packing_fraction = {protocol.initial_packing_fraction}; lower it"
        )
    # Number the grains along a space-filling snake (columns two grain diameters wide), so that
    # neighbours are close in memory: the force loop then stays in cache.
    order = spatial_order(gx, gy, 4.0 * float(grains.max()), float(box[0]))
    grains, gx, gy = grains[order], gx[order], gy[order]
    radius = np.concatenate([[r_int], grains])
    fixed = np.zeros(radius.size, dtype=np.uint8)
    fixed[0] = 1
    system = system_from_config(cfg, radius, kind, walls=True, intruder=0, fixed=fixed)
    system.bodies.radius[1:] = grains * s0  # masses stay those of the full-size grains
    real_contacts = system.contacts
    growth = _growth_contacts(real_contacts, protocol.growth_restitution)
    system.contacts = growth
    sim = Simulation(system, np.concatenate([[x0], gx]), np.concatenate([[y0], gy]))
    growth_steps = protocol.growth_stages * protocol.steps_per_stage
    total_steps = float(growth_steps + protocol.relax_steps)
    for n_stage, s in enumerate(np.linspace(s0, 1.0, protocol.growth_stages + 1)[1:], 1):
        system.bodies.radius[1:] = grains * s
        sim.radii_changed()
        sim.run(protocol.steps_per_stage)
        if progress is not None:
            progress(float(n_stage * protocol.steps_per_stage), total_steps)
    system.bodies.radius[:] = radius
    system.contacts = real_contacts
    sim.radii_changed()
    sim.state.nbr_xi[:] = 0.0
    sim.state.wall_xi[:] = 0.0
    # Final relaxation with the real coefficients and the intruder free, so that the hand-over
    # state is one the intruder itself is in balance with. The criterion is translational: without
    # a basal torque (the paper has none) a spinning grain keeps its spin forever.
    system.bodies.fixed[0] = 0
    target = protocol.kinetic_energy_per_grain * grains.size
    done = 0
    e_trans = np.inf
    while done < protocol.relax_steps:
        sim.run(protocol.relax_chunk)
        done += protocol.relax_chunk
        e_trans = sim.kinetic_energy()[0]
        if progress is not None:
            progress(float(growth_steps + min(done, protocol.relax_steps)), total_steps)
        if e_trans < target:
            break
    if progress is not None:
        progress(total_steps, total_steps)
    st = sim.state
    st.vx[:] = 0.0
    st.vy[:] = 0.0
    st.omega[:] = 0.0
    st.counters[0] = 0
    st.ledger[:] = 0.0
    sim.state.initial_mechanical = sim.mechanical_energy()
    system.metadata.update(
        packing_fraction=key,
        seed=seed,
        relax_steps_used=done,
        relaxed_translational_energy=float(e_trans),
        relaxed=bool(e_trans < target),
    )
    return sim


def _growth_contacts(table, restitution: float):
    """Frictionless, strongly damped copy of a contact table, for the growth stage."""
    from dataclasses import replace

    beta = damping_beta(restitution)
    return replace(
        table,
        pair_mu=np.zeros_like(table.pair_mu),
        wall_mu=np.zeros_like(table.wall_mu),
        pair_beta=np.full_like(table.pair_beta, beta),
        wall_beta=np.full_like(table.wall_beta, beta),
    )
