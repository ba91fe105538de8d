"""The observation of GranularIntruder-v0, computed in Numba from the DEM state (the table of the
env docstring): the intruder's position and velocity, the drive, and its neighbourhood's local
packing fraction, coordination number and contact-force sectors (:mod:`dem_core.observables`)."""

from __future__ import annotations

import math

import numpy as np

from dem_core.jit import njit
from dem_core.jit_cache import guard
from dem_core.observables import circle_box_area, neighbourhood_kernel
from dem_core.simulation import Simulation

from .task import N_SECTORS, SCHEDULE_MODES, TaskSpec


# fmt: off
@njit
def observation_kernel(
    x, y, vx, vy, w, radius, height, mass, kind, fixed, is_large, r_small_max, skin, stale,
    start, nbr_j, nbr_xi, wall_xi,
    pair_Ec, pair_g, pair_beta, pair_mu, wall_Ec, wall_g, wall_beta, wall_mu, box, dt,
    intruder, include_x, x_start, target_x, half_ly, v_scale, phase, extra, has_extra,
    phi_nominal, phi_scale, d_int, F0, n_sectors,
):
    # fmt: on
    """The observation vector (float32) and (phi_local, Z, n_grain_contacts)."""
    cx = x[intruder]
    cy = y[intruder]
    r_phi = 2.5 * d_int
    area = circle_box_area(cx, cy, r_phi, box[0], box[1], box[2], box[3])
    phi, z, nc, sectors = neighbourhood_kernel(
        x, y, vx, vy, w, radius, height, mass, kind, fixed, is_large, r_small_max, skin, stale,
        start, nbr_j, nbr_xi, wall_xi,
        pair_Ec, pair_g, pair_beta, pair_mu, wall_Ec, wall_g, wall_beta, wall_mu, True, box, dt,
        cx, cy, r_phi, area, 2.0 * d_int, 2.5 * d_int, n_sectors,
    )
    size = 1 + 2 + 2 + 1 + 1 + n_sectors + (1 if include_x else 0) + (1 if has_extra else 0)
    out = np.empty(size, dtype=np.float32)
    m = 0
    if include_x:
        out[m] = (cx - x_start) / (target_x - x_start)
        m += 1
    out[m] = cy / half_ly
    out[m + 1] = vx[intruder] / v_scale
    out[m + 2] = vy[intruder] / v_scale
    out[m + 3] = math.cos(phase)
    out[m + 4] = math.sin(phase)
    m += 5
    if has_extra:
        out[m] = extra
        m += 1
    out[m] = (phi - phi_nominal) / phi_scale
    out[m + 1] = z / 6.0
    m += 2
    for s in range(n_sectors):
        out[m + s] = sectors[s] / F0
    return out, phi, z, nc


guard([observation_kernel])  # recompile when dem_core (its callees) changes


def observe(
    sim: Simulation, spec: TaskSpec, schedule_argument: float = 0.0
) -> tuple[np.ndarray, float, float, int]:
    """``(observation, local packing fraction, coordination number, grain-grain contacts)``.

    ``schedule_argument``: in the schedule modes, the schedule's waveform argument omega t +
    phase (rad) now; observed wrapped to [-1, 1) as the drive's extra slot."""
    st, b, c, s = sim.state, sim.system.bodies, sim.system.contacts, sim.system
    phase = sim.drive_phase()
    if spec.action_mode in SCHEDULE_MODES:
        extra = (schedule_argument % (2.0 * math.pi)) / math.pi - 1.0
    elif spec.action_mode == "frequency":
        omega = max(float(st.drive[1]), spec.omega_min)
        extra = 2.0 * math.log(omega / spec.omega_min) / math.log(
            spec.omega_max / spec.omega_min
        ) - 1.0
    elif spec.action_mode == "amplitude":
        extra = float(st.drive[0]) / spec.F0
    else:
        extra = 0.0
    obs, phi, z, nc = observation_kernel(
        st.x, st.y, st.vx, st.vy, st.omega, b.radius, b.height, b.mass, b.kind, b.fixed,
        sim.is_large, sim.r_small_max, s.skin, int(st.counters[1]),
        st.nbr_start, st.nbr_j, st.nbr_xi, st.wall_xi,
        c.pair_Ec, c.pair_g, c.pair_beta, c.pair_mu, c.wall_Ec, c.wall_g, c.wall_beta, c.wall_mu,
        sim.box_array, s.dt, s.intruder, not spec.exclude_current_positions_from_observation,
        spec.x_start, spec.target_x, spec.half_width_y, spec.velocity_scale, phase, extra,
        spec.action_mode != "angle", spec.packing_fraction, spec.packing_fraction_scale,
        spec.intruder_diameter, spec.F0, N_SECTORS,
    )  # fmt: skip
    return obs, float(phi), float(z), int(nc)


__all__ = ["observation_kernel", "observe"]
