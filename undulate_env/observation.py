"""The observation of GranularIntruder-v0, computed in Numba from the DEM state (the table of the
env docstring): the intruder's position and velocity, the drive, and its neighbourhood's local
packing fraction, coordination number and contact-force sectors
(:mod:`dem_core.measurement.observables`); with ``observe_interval``, the blocks of
:func:`interval_observation` after them."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from dem_core import Simulation
from dem_core.engine.kernel import BodyArrays, StateArrays
from dem_core.measurement.observables import (
    NEAR_RADIUS,
    Z_RADIUS,
    circle_box_area,
    intruder_contact_force,
    neighbourhood_kernel,
)
from dem_core.support.jit import guard, njit

from .schedules import action_of_omega
from .task import N_OBSERVATION_SECTORS, SCHEDULE_MODES, TaskSpec


class ObservationScales(NamedTuple):
    """The task's constants of the observation (:meth:`of` a TaskSpec), passed to the kernel."""

    include_x: bool  # the intruder's x is part of the observation
    x_start: float  # x0 and x_f: x is observed as (x - x0) / (x_f - x0)
    target_x: float
    half_ly: float  # y is observed as y / (Ly / 2)
    v_scale: float
    has_extra: bool  # the action mode's drive parameter (frequency or amplitude) is observed
    phi_reference: float  # phi_local is observed as (phi - phi_reference) / phi_scale
    phi_scale: float
    d_int: float  # the intruder's diameter: the neighbourhood radii are multiples of it
    F_ref: float  # the sector forces are observed in units of it (observation_force_reference)
    n_sectors: int

    @classmethod
    def of(cls, spec: TaskSpec) -> ObservationScales:
        return cls(
            not spec.exclude_current_positions_from_observation, spec.x_start, spec.target_x,
            spec.half_width_y, spec.velocity_scale, spec.action_mode != "angle",
            spec.packing_fraction_reference, spec.packing_fraction_scale, spec.intruder_diameter,
            spec.observation_force_reference,
            N_OBSERVATION_SECTORS,
        )  # fmt: skip


@njit
def observation_kernel(state, bodies, params, is_large, r_small_max, scales, phase, extra):
    """The observation vector (float32) and (phi_local, Z, n_grain_contacts).

    ``state``, ``bodies``, ``params``: the kernel bundles of the simulation; ``scales``: its
    :class:`ObservationScales`; ``phase``, ``extra``: the drive's phase and the observed drive
    parameter of the action mode.
    """
    (include_x, x_start, target_x, half_ly, v_scale, has_extra, phi_reference, phi_scale, d_int,
     F_ref, n_sectors) = scales  # fmt: skip
    x, y, vx, vy, box = state.x, state.y, state.vx, state.vy, params.box
    intruder = params.driven
    cx = x[intruder]
    cy = y[intruder]
    r_phi = NEAR_RADIUS * d_int
    area = circle_box_area(cx, cy, r_phi, box[0], box[1], box[2], box[3])
    phi, z, nc, sectors = neighbourhood_kernel(
        state, bodies, params, is_large, r_small_max, cx, cy, r_phi, area, Z_RADIUS * d_int,
        NEAR_RADIUS * d_int, n_sectors,
    )  # fmt: skip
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
    out[m] = (phi - phi_reference) / phi_scale
    out[m + 1] = z / 6.0
    m += 2
    for s in range(n_sectors):
        out[m + s] = sectors[s] / F_ref
    return out, phi, z, nc


guard([observation_kernel])  # recompile when dem_core (its callees) changes


def observe(
    sim: Simulation, spec: TaskSpec, schedule_argument: float = 0.0
) -> tuple[np.ndarray, float, float, int]:
    """``(observation, local packing fraction, coordination number, grain-grain contacts)``.

    ``schedule_argument``: in the schedule modes, the schedule's waveform argument omega t +
    phase (rad) now; observed wrapped to [-1, 1) as the drive's extra slot."""
    st = sim.state
    phase = sim.drive_phase()
    if spec.action_mode in SCHEDULE_MODES:
        extra = (schedule_argument % (2.0 * math.pi)) / math.pi - 1.0
    elif spec.action_mode == "frequency":
        omega = max(sim.drive_omega, spec.omega_min)
        extra = action_of_omega(omega, spec.omega_min, spec.omega_max)
    elif spec.action_mode == "amplitude":
        extra = sim.drive_amplitude / spec.observation_force_reference
    else:
        extra = 0.0
    obs, phi, z, nc = observation_kernel(
        StateArrays.of(st), BodyArrays.of(sim.system.bodies), sim.parameters(), sim.is_large,
        sim.r_small_max, ObservationScales.of(spec), phase, extra,
    )  # fmt: skip
    return obs, float(phi), float(z), int(nc)


def interval_observation(
    sim: Simulation,
    spec: TaskSpec,
    progress: float,
    positive_work: float,
    elapsed_steps: int,
    previous_action: float | np.ndarray,
    schedule_vector: np.ndarray,
) -> np.ndarray:
    """The ``observe_interval`` blocks (float32), in the order of the env docstring's table: the
    intruder's contact force / F_ref (the resultant of the contacts the next DEM step applies,
    from grains and walls, no drive and no basal friction:
    :func:`~dem_core.measurement.observables.intruder_contact_force`), the last interval's
    progress dx / d_int and drive work max(dW, 0) / (F_ref d_int), t / T, the previous clipped
    action and, in the schedule modes, ``schedule_vector`` (the applied u mapped to [-1, 1]).
    F_ref is the task's ``observation_force_reference`` (its F0 unless given).

    ``progress`` (m) and ``positive_work`` (J) are the interval's, ``elapsed_steps`` the control
    steps played, T the task's ``observation_horizon``."""
    fx, fy = intruder_contact_force(sim)
    F_ref, d_int = spec.observation_force_reference, spec.intruder_diameter
    head = (fx / F_ref, fy / F_ref, progress / d_int, positive_work / (F_ref * d_int),
            elapsed_steps / spec.observation_horizon)  # fmt: skip
    return np.concatenate((head, np.atleast_1d(previous_action), schedule_vector)).astype(
        np.float32
    )


__all__ = ["ObservationScales", "interval_observation", "observation_kernel", "observe"]
