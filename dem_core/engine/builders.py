"""Ready-made systems: two disks, one disk on the plate, a disk against a wall, the paper's box.

Each builder takes a configuration (a preset name, a path, a dict or a
:class:`~dem_core.configuration.config.SimulationConfig`; default the paper's) and returns a
:class:`~dem_core.engine.simulation.Simulation` ready to run.
"""

from __future__ import annotations

import numpy as np

from ..configuration.config import SimulationConfig, load_config
from ..configuration.system import GRAIN, INTRUDER, system_from_config
from .simulation import Simulation


def _config(config) -> SimulationConfig:
    if isinstance(config, SimulationConfig):
        return config
    return load_config(config)


def two_disks(
    config="paper",
    *,
    kinds=(GRAIN, GRAIN),
    diameters=(None, None),
    separation: float | None = None,
    velocity_1=(0.0, 0.0),
    velocity_2=(0.0, 0.0),
    offset_y: float = 0.0,
    walls: bool = False,
) -> Simulation:
    """Two disks on the x axis, disk 1 left of disk 2 (default: just touching), no walls.

    ``diameters`` default to the small grain (kind GRAIN) or the intruder (kind INTRUDER).
    ``offset_y`` shifts disk 2 sideways for oblique contacts.
    """
    cfg = _config(config)
    small = min(s.diameter for s in cfg.grains.species.values())
    d = [
        (cfg.intruder.diameter if k == INTRUDER else small) if dia is None else dia
        for k, dia in zip(kinds, diameters, strict=True)
    ]
    r = 0.5 * np.asarray(d, dtype=float)
    gap = r.sum() if separation is None else separation
    x = np.array([-0.5 * gap, 0.5 * gap])
    y = np.array([0.0, offset_y])
    system = system_from_config(cfg, r, np.asarray(kinds), walls=walls, intruder=-1)
    return Simulation(system, x, y, vx=[velocity_1[0], velocity_2[0]],
                      vy=[velocity_1[1], velocity_2[1]])  # fmt: skip


def disk_on_plate(
    config="paper", *, kind: int = GRAIN, velocity=(0.0, 0.0), diameter: float | None = None
) -> Simulation:
    """One disk at the origin sliding on the basal plate, no walls and no neighbours."""
    cfg = _config(config)
    if diameter is None:
        diameter = (
            cfg.intruder.diameter
            if kind == INTRUDER
            else min(s.diameter for s in cfg.grains.species.values())
        )
    system = system_from_config(
        cfg, np.array([0.5 * diameter]), np.array([kind]), walls=False, intruder=0
    )
    return Simulation(system, [0.0], [0.0], vx=[velocity[0]], vy=[velocity[1]])


def disk_against_wall(
    config="paper", *, kind: int = GRAIN, overlap: float = 0.0, velocity=(0.0, 0.0)
) -> Simulation:
    """One disk touching the right wall (x_hi) of the config's box, at mid-height.

    ``overlap`` pre-compresses the contact. The wall's inward normal is -x, its tangent -y.
    """
    cfg = _config(config)
    diameter = (
        cfg.intruder.diameter
        if kind == INTRUDER
        else min(s.diameter for s in cfg.grains.species.values())
    )
    r = 0.5 * diameter
    system = system_from_config(cfg, np.array([r]), np.array([kind]), walls=True, intruder=0)
    x_hi = system.box[1]
    return Simulation(system, [x_hi - r + overlap], [0.0], vx=[velocity[0]], vy=[velocity[1]])
