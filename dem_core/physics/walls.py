"""The four lateral walls (docs/model.md §3): their geometry and the contact of a body with one.

A wall contact is Herman's law of a disk against a flat
(:func:`dem_core.physics.contact.contact_force` with r_c = r_i, h_m = h_i and m* = m_i), with its
own tangential spring ``State.wall_xi[i, wall]``. Used by the time-stepping kernel
(:mod:`dem_core.engine.integrator`) and by the read-only contact table of
:mod:`dem_core.measurement.observables`, so both see the same walls bit for bit.
"""

from __future__ import annotations

import numpy as np

from ..support.jit import njit
from .contact import contact_scales, scaled_contact_force, spring_energy, spring_scales

# Wall order: x_lo (normal +x), x_hi (-x), y_lo (+y), y_hi (-y); ``box`` = (x_lo, x_hi, y_lo, y_hi).
WALL_X_LO = 0
WALL_X_HI = 1
WALL_Y_LO = 2
WALL_Y_HI = 3
N_WALLS = 4
WALL_NX = np.array([1.0, -1.0, 0.0, 0.0])
WALL_NY = np.array([0.0, 0.0, 1.0, -1.0])


@njit(inline="always")
def wall_overlap(x_i: float, y_i: float, r_i: float, box: np.ndarray, wall: int) -> float:
    """Overlap delta = r_i - gap of a disk at (x_i, y_i) with wall ``wall`` (<= 0: no contact)."""
    if wall == WALL_X_LO:
        gap = x_i - box[0]
    elif wall == WALL_X_HI:
        gap = box[1] - x_i
    elif wall == WALL_Y_LO:
        gap = y_i - box[2]
    else:
        gap = box[3] - y_i
    return r_i - gap


@njit(inline="always")
def wall_scales(r_i: float, h_i: float, m_i: float, E_c: float, g_ratio: float, beta: float):
    """:func:`~dem_core.physics.contact.contact_scales` of a body against a flat wall
    (r_c = r_i, h_m = h_i, m* = m_i): constant while the body touches it, so the kernel computes
    them once per wall candidate at each neighbour-list rebuild."""
    return contact_scales(r_i, h_i, m_i, E_c, g_ratio, beta)


@njit(inline="always")
def scaled_wall_contact(
    wall, delta, vx_i, vy_i, w_i, xi, r_i, x_scale, k_scale, kt_ratio, damp_n, damp_t, mu, dt
):  # fmt: skip
    """The contact of a body with wall ``wall`` at overlap ``delta`` > 0, over one step, with the
    constants of :func:`wall_scales`. Returns ``(nx, ny, c_i, F_n, F_t, xi_new, Fd_n, Fd_t,
    d_slip, sliding)``: the wall's normal (into the box), the lever arm of the contact point,
    then :func:`~dem_core.physics.contact.scaled_contact_force`'s results."""
    nx = WALL_NX[wall]
    ny = WALL_NY[wall]
    tx = -ny
    ty = nx
    c_i = r_i - 0.5 * delta
    v_n = vx_i * nx + vy_i * ny
    u_t = vx_i * tx + vy_i * ty - c_i * w_i
    F_n, F_t, xi_new, Fd_n, Fd_t, d_s, sliding = scaled_contact_force(
        delta, v_n, u_t, xi, x_scale, k_scale, kt_ratio, damp_n, damp_t, mu, dt
    )
    return nx, ny, c_i, F_n, F_t, xi_new, Fd_n, Fd_t, d_s, sliding


@njit(inline="always")
def wall_contact(wall, delta, vx_i, vy_i, w_i, xi, r_i, h_i, m_i, E_c, g_ratio, beta, mu, dt):
    """The contact of a body with wall ``wall`` at overlap ``delta`` > 0, over one step.

    The body's velocity (vx_i, vy_i), spin w_i, spring ``xi`` against this wall, radius, height
    and mass; the wall table's E_c, G_c/E_c, damping beta and mu for the body's kind: Herman's law
    of :func:`~dem_core.physics.contact.contact_force` against a flat, through
    :func:`wall_scales` and :func:`scaled_wall_contact` (the kernel's path, bit for bit). Scalars
    only: a Numba call with array arguments is costly in a contact loop.
    """
    x_scale, k_scale, kt_ratio, damp_n, damp_t = wall_scales(r_i, h_i, m_i, E_c, g_ratio, beta)
    return scaled_wall_contact(
        wall, delta, vx_i, vy_i, w_i, xi, r_i, x_scale, k_scale, kt_ratio, damp_n, damp_t, mu, dt
    )


@njit
def wall_spring_energy(xi: float, h_i: float, E_c: float, g_ratio: float) -> float:
    """Energy of a body's spring ``xi`` against a wall, released when the contact opens."""
    k_scale, kt_ratio = spring_scales(h_i, E_c, g_ratio)
    return spring_energy(xi, kt_ratio, k_scale)


@njit
def build_wall_candidates(x, y, radius, box, skin, out):
    """Bodies within radius + skin of a lateral wall, in index order; returns their count.

    Only these can touch a wall before the next rebuild, so the wall loop visits them alone (on the
    paper's box about 4% of the bodies).
    """
    count = 0
    for i in range(x.shape[0]):
        reach = radius[i] + skin
        if (
            x[i] - box[0] < reach
            or box[1] - x[i] < reach
            or y[i] - box[2] < reach
            or box[3] - y[i] < reach
        ):
            out[count] = i
            count += 1
    return count


__all__ = [
    "N_WALLS",
    "WALL_NX",
    "WALL_NY",
    "WALL_X_HI",
    "WALL_X_LO",
    "WALL_Y_HI",
    "WALL_Y_LO",
    "build_wall_candidates",
    "scaled_wall_contact",
    "wall_contact",
    "wall_overlap",
    "wall_scales",
    "wall_spring_energy",
]
