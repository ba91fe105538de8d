"""Phase (1) of a kernel step, the forces, and the tables it reads (docs/model.md §2-§3).

:func:`strip_forces` zeroes a strip's forces and adds its pair contacts (:func:`pair_contacts`)
and wall contacts (:func:`wall_contacts`); the contact law is
:func:`dem_core.physics.contact.scaled_contact_force` of the pair's frame and relative velocity,
:func:`dem_core.physics.contact.pair_kinematics`. At every neighbour-list rebuild
:func:`list_tables` fills the factors of each listed pair's law that stay fixed while it touches
(:func:`pair_constants`, :func:`wall_constants`) and the strips' crossing-pair slots
(:func:`classify_pairs`). The strips and the order of their sums are described in
:mod:`dem_core.engine.integrator`.
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.contact import contact_scales, pair_kinematics, scaled_contact_force, spring_energy
from ..physics.neighbors import rebuild_list
from ..physics.walls import (
    N_WALLS,
    scaled_wall_contact,
    wall_overlap,
    wall_scales,
    wall_spring_energy,
)
from ..support.jit import njit
from ..support.jit_cache import guard
from .layout import (
    COULOMB_SLIP,
    OK,
    ONE,
    P_CONTACTS,
    P_SLIDING,
    PAIR_OVERLAP,
    PC_BOUND,
    PC_DAMP_N,
    PC_DAMP_T,
    PC_K_SCALE,
    PC_KT_RATIO,
    PC_MU,
    PC_R_SUM,
    PC_X_SCALE,
    SHARE_SIZE,
    WALL_OVERLAP,
    WC_BOUND,
    WC_DAMP_N,
    WC_DAMP_T,
    WC_K_SCALE,
    WC_KT_RATIO,
    WC_MU,
    WC_X_SCALE,
)


@njit
def pair_scales(r_i, r_j, h_i, h_j, m_i, m_j, fixed_i, fixed_j, E_c, g_ratio, beta):
    """contact_scales of two disks: r_c, h_m and the reduced mass (a fixed body's partner keeps
    its own mass). Scalars only: a Numba call with array arguments is costly in a pair loop."""
    r_c = r_i * r_j / (r_i + r_j)
    h_m = min(h_i, h_j)
    if fixed_j:
        m_eff = m_i
    elif fixed_i:
        m_eff = m_j
    else:
        m_eff = m_i * m_j / (m_i + m_j)
    return contact_scales(r_c, h_m, m_eff, E_c, g_ratio, beta)


# fmt: off
@njit
def pair_constants(
    start, nbr_j, radius, height, mass, fixed, kind, pair_Ec, pair_g, pair_beta, pair_mu,
    max_overlap_ratio, pair_const,
):
    # fmt: on
    """Fill ``pair_const`` (PC_* columns) for every pair of the list ``start`` / ``nbr_j``."""
    n = start.shape[0] - 1
    for i in range(n):
        for k in range(np.uint64(start[i]), np.uint64(start[i + 1])):
            j = np.uint64(nbr_j[k])
            ki = kind[i]
            kj = kind[j]
            x_scale, k_scale, kt_ratio, damp_n, damp_t = pair_scales(
                radius[i], radius[j], height[i], height[j], mass[i], mass[j], fixed[i], fixed[j],
                pair_Ec[ki, kj], pair_g[ki, kj], pair_beta[ki, kj],
            )  # fmt: skip
            pair_const[k, PC_R_SUM] = radius[i] + radius[j]
            pair_const[k, PC_BOUND] = max_overlap_ratio * min(radius[i], radius[j])
            pair_const[k, PC_X_SCALE] = x_scale
            pair_const[k, PC_K_SCALE] = k_scale
            pair_const[k, PC_KT_RATIO] = kt_ratio
            pair_const[k, PC_DAMP_N] = damp_n
            pair_const[k, PC_DAMP_T] = damp_t
            pair_const[k, PC_MU] = pair_mu[ki, kj]


@njit
def wall_constants(
    near_wall, n_near, radius, height, mass, kind, wall_Ec, wall_g, wall_beta, wall_mu,
    max_overlap_ratio, wall_const,
):  # fmt: skip
    """Fill ``wall_const`` (WC_* columns) for the wall candidates ``near_wall[:n_near]``."""
    for q in range(n_near):
        i = near_wall[q]
        ki = kind[i]
        x_scale, k_scale, kt_ratio, damp_n, damp_t = wall_scales(
            radius[i], height[i], mass[i], wall_Ec[ki], wall_g[ki], wall_beta[ki]
        )
        wall_const[q, WC_X_SCALE] = x_scale
        wall_const[q, WC_K_SCALE] = k_scale
        wall_const[q, WC_KT_RATIO] = kt_ratio
        wall_const[q, WC_DAMP_N] = damp_n
        wall_const[q, WC_DAMP_T] = damp_t
        wall_const[q, WC_MU] = wall_mu[ki]
        wall_const[q, WC_BOUND] = max_overlap_ratio * radius[i]



@njit
def classify_pairs(start, nbr_j, bounds, pair_slot, in_start, in_m, in_body):
    """Give each crossing pair (partner in another strip) a share slot, and list the slots by
    partner: ``in_m[q]`` / ``in_body[q]`` for ``in_start[j] <= q < in_start[j + 1]`` are the slots
    whose partner is j, in list order. ``pair_slot[k]`` is -1 for a pair inside one strip.
    Returns the number of crossing pairs. With one strip there is none: only ``in_start`` is
    cleared (the kernel reads ``pair_slot`` only for crossing pairs), so serial runs skip the work.
    """
    n = start.shape[0] - 1
    in_start[:] = 0
    if bounds.shape[0] == 2:
        return 0
    strip = np.empty(n, dtype=np.int64)
    for s in range(bounds.shape[0] - 1):
        strip[bounds[s] : bounds[s + 1]] = s
    n_cross = 0
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            j = nbr_j[k]
            if strip[j] == strip[i]:
                pair_slot[k] = -1
            else:
                pair_slot[k] = n_cross
                n_cross += 1
                in_start[j + 1] += 1
    for i in range(n):
        in_start[i + 1] += in_start[i]
    fill = in_start[:-1].copy()
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            m = pair_slot[k]
            if m >= 0:
                j = nbr_j[k]
                in_m[fill[j]] = m
                in_body[fill[j]] = j
                fill[j] += 1
    return n_cross


@njit
def strip_bounds(n, n_strips):
    """Strip s holds the bodies bounds[s] <= i < bounds[s + 1] (contiguous, equal counts)."""
    bounds = np.empty(n_strips + 1, dtype=np.int64)
    for s in range(n_strips + 1):
        bounds[s] = (s * n) // n_strips
    return bounds


@njit
def _near_wall_bounds(near_wall, n_near, bounds, near_bounds):
    """near_wall[near_bounds[s]:near_bounds[s + 1]] are the wall candidates of strip s."""
    q = 0
    for s in range(bounds.shape[0] - 1):
        while q < n_near and near_wall[q] < bounds[s]:
            q += 1
        near_bounds[s] = q
    near_bounds[bounds.shape[0] - 1] = n_near


@njit
def list_tables(state, bodies, params, work, bounds, near_bounds):
    """The tables derived from the neighbour list and the strips: the per-pair and per-wall-
    candidate constants, the crossing pairs' share slots and each strip's range of wall
    candidates; and dt / m per body (dt may change between two calls of the kernel)."""
    pair_constants(
        state.nbr_start, state.nbr_j, bodies.radius, bodies.height, bodies.mass, bodies.fixed,
        bodies.kind, params.pair_Ec, params.pair_g, params.pair_beta, params.pair_mu,
        params.max_overlap_ratio, work.pair_const,
    )  # fmt: skip
    dt_over_mass = work.dt_over_mass
    for i in range(dt_over_mass.shape[0]):
        dt_over_mass[i] = params.dt / bodies.mass[i]
    if params.has_walls:
        wall_constants(
            work.near_wall, work.n_near[0], bodies.radius, bodies.height, bodies.mass,
            bodies.kind, params.wall_Ec, params.wall_g, params.wall_beta, params.wall_mu,
            params.max_overlap_ratio, work.wall_const,
        )  # fmt: skip
    classify_pairs(
        state.nbr_start, state.nbr_j, bounds, work.pair_slot, work.in_start, work.in_m,
        work.in_body,
    )  # fmt: skip
    _near_wall_bounds(work.near_wall, work.n_near[0], bounds, near_bounds)


@njit
def rebuild_neighbour_list(state, bodies, params, work):
    """:func:`~dem_core.physics.neighbors.rebuild_list` of the kernel bundles: the list, its
    springs, the wall candidates and the reference positions, in place. Returns the number of pairs,
    or -(needed) if the capacity is short."""
    return rebuild_list(
        state.x, state.y, bodies.radius, work.is_large, params.skin, work.r_small_max[0],
        (state.nbr_start, state.nbr_j, state.nbr_xi),
        (work.start_b, work.nbr_j_b, work.nbr_xi_b, work.pair_i, work.pair_j),
        (params.has_walls, params.box, work.near_wall, work.n_near), (state.x_ref, state.y_ref),
    )  # fmt: skip


@njit(inline="always")
def add_contact(fx, fy, tz, visc, i, f_x, f_y, c_i, F_t, Fd_n, Fd_t, nx, ny, tx, ty):
    """Add one contact's force (f_x, f_y) and torque -c_i F_t to body i's sums, and its viscous
    parts (the damping forces Fd_n n and Fd_t t, the damping torque -c_i Fd_t) to ``visc``, from
    which the ledger books the damping's work. Inlined (at Numba's level) into the pair and the
    wall loops: no call per contact, the same operations in the same order as written there."""
    fx[i] += f_x
    fy[i] += f_y
    tz[i] -= c_i * F_t
    visc[0, i] += Fd_n * nx
    visc[1, i] += Fd_n * ny
    visc[2, i] += Fd_t * tx
    visc[3, i] += Fd_t * ty
    visc[4, i] -= c_i * Fd_t


@njit
def pair_contacts(b0, b1, state, bodies, work, dt, step, err_i, err_f):
    """Contact forces of the pairs listed under the rows b0 <= i < b1 (one strip), added to
    ``work.fx``, ``fy``, ``tz`` and the viscous parts to ``work.visc``.

    A pair k = (i, j) adds its force to the row body i and its opposite to j. If j lies outside
    the strip ("crossing"), j's share is parked in ``work.share[pair_slot[k]]`` instead (zeros
    when the pair does not touch), so a strip writes only to its own bodies. A contact that opens
    releases its tangential spring's energy (booked as Coulomb slip). Returns ``(code, slip,
    n_contacts, n_sliding)``; on PAIR_OVERLAP ``err_i`` = (step, i, j), ``err_f`` = (overlap,
    bound). The row body's values are read into locals once per row (``x_i``, ...); its sums stay
    in the arrays, which measured faster than register accumulators (register pressure).
    """
    x, y, vx, vy, w = state.x, state.y, state.vx, state.vy, state.omega
    start, nbr_j, nbr_xi = state.nbr_start, state.nbr_j, state.nbr_xi
    radius = bodies.radius
    pair_const, pair_slot, share = work.pair_const, work.pair_slot, work.share
    fx, fy, tz, visc = work.fx, work.fy, work.tz, work.visc
    span = b1 - b0  # j lies in this strip iff j - b0 < span (unsigned: j < b0 wraps around)
    slip = 0.0
    n_contacts = 0
    n_sliding = 0
    code = OK
    for i in range(b0, b1):
        x_i = x[i]
        y_i = y[i]
        vx_i = vx[i]
        vy_i = vy[i]
        w_i = w[i]
        r_i = radius[i]
        for k in range(np.uint64(start[i]), np.uint64(start[i + ONE])):
            j = np.uint64(nbr_j[k])
            dx = x_i - x[j]
            dy = y_i - y[j]
            d2 = dx * dx + dy * dy
            r_sum = pair_const[k, PC_R_SUM]
            if d2 >= r_sum * r_sum:
                if nbr_xi[k] != 0.0:
                    slip += spring_energy(
                        nbr_xi[k], pair_const[k, PC_KT_RATIO], pair_const[k, PC_K_SCALE]
                    )
                    nbr_xi[k] = 0.0
                if j - b0 >= span:  # no stale share for a crossing pair out of contact
                    m = pair_slot[k]
                    for c in range(SHARE_SIZE):
                        share[m, c] = 0.0
                continue
            d = math.sqrt(d2)
            delta = r_sum - d
            if delta > pair_const[k, PC_BOUND]:
                code = PAIR_OVERLAP
                err_i[0] = step
                err_i[1] = i
                err_i[2] = j
                err_f[0] = delta
                err_f[1] = pair_const[k, PC_BOUND]
                break
            nx, ny, tx, ty, c_i, c_j, v_n, u_t = pair_kinematics(
                dx, dy, d, delta, r_i, radius[j], vx_i, vy_i, w_i, vx[j], vy[j], w[j]
            )
            F_n, F_t, xi_new, Fd_n, Fd_t, d_s, sliding = scaled_contact_force(
                delta, v_n, u_t, nbr_xi[k], pair_const[k, PC_X_SCALE],
                pair_const[k, PC_K_SCALE], pair_const[k, PC_KT_RATIO],
                pair_const[k, PC_DAMP_N], pair_const[k, PC_DAMP_T], pair_const[k, PC_MU], dt,
            )  # fmt: skip
            nbr_xi[k] = xi_new
            f_x = F_n * nx + F_t * tx
            f_y = F_n * ny + F_t * ty
            add_contact(fx, fy, tz, visc, i, f_x, f_y, c_i, F_t, Fd_n, Fd_t, nx, ny, tx, ty)
            if j - b0 < span:
                fx[j] -= f_x
                fy[j] -= f_y
                tz[j] -= c_j * F_t
                visc[0, j] -= Fd_n * nx
                visc[1, j] -= Fd_n * ny
                visc[2, j] -= Fd_t * tx
                visc[3, j] -= Fd_t * ty
                visc[4, j] -= c_j * Fd_t
            else:
                m = pair_slot[k]
                share[m, 0] = -f_x
                share[m, 1] = -f_y
                share[m, 2] = -c_j * F_t
                share[m, 3] = -Fd_n * nx
                share[m, 4] = -Fd_n * ny
                share[m, 5] = -Fd_t * tx
                share[m, 6] = -Fd_t * ty
                share[m, 7] = -c_j * Fd_t
            slip += d_s
            n_contacts += 1
            if sliding:
                n_sliding += 1
        if code != OK:
            break
    return code, slip, n_contacts, n_sliding


@njit
def wall_contacts(q0, q1, state, bodies, params, work, step, err_i, err_f):
    """Contacts of the wall candidates ``work.near_wall[q0:q1]`` with the four lateral walls
    (:func:`dem_core.physics.walls.wall_contact`), added to the forces as :func:`pair_contacts`
    does.

    Returns ``(code, slip, n_contacts, n_sliding)``: OK or WALL_OVERLAP (then ``err_i`` =
    (step, i, wall), ``err_f`` = (overlap, bound)), the Coulomb-slip energy and the counts.
    """
    near_wall, wall_xi, wall_const = work.near_wall, state.wall_xi, work.wall_const
    x, y, vx, vy, w = state.x, state.y, state.vx, state.vy, state.omega
    radius, height, kind = bodies.radius, bodies.height, bodies.kind
    wall_Ec, wall_g = params.wall_Ec, params.wall_g
    box, dt = params.box, params.dt
    fx, fy, tz, visc = work.fx, work.fy, work.tz, work.visc
    slip = 0.0
    n_contacts = 0
    n_sliding = 0
    for q in range(q0, q1):
        i = near_wall[q]
        for wall in range(N_WALLS):
            delta = wall_overlap(x[i], y[i], radius[i], box, wall)
            if delta <= 0.0:
                if wall_xi[i, wall] != 0.0:
                    ki = kind[i]
                    slip += wall_spring_energy(
                        wall_xi[i, wall], height[i], wall_Ec[ki], wall_g[ki]
                    )
                    wall_xi[i, wall] = 0.0
                continue
            bound = wall_const[q, WC_BOUND]
            if delta > bound:
                err_i[0] = step
                err_i[1] = i
                err_i[2] = wall
                err_f[0] = delta
                err_f[1] = bound
                return WALL_OVERLAP, slip, n_contacts, n_sliding
            nx, ny, c_i, F_n, F_t, xi_new, Fd_n, Fd_t, d_s, sliding = scaled_wall_contact(
                wall, delta, vx[i], vy[i], w[i], wall_xi[i, wall], radius[i],
                wall_const[q, WC_X_SCALE], wall_const[q, WC_K_SCALE], wall_const[q, WC_KT_RATIO],
                wall_const[q, WC_DAMP_N], wall_const[q, WC_DAMP_T], wall_const[q, WC_MU], dt,
            )  # fmt: skip
            tx = -ny
            ty = nx
            wall_xi[i, wall] = xi_new
            add_contact(fx, fy, tz, visc, i, F_n * nx + F_t * tx, F_n * ny + F_t * ty, c_i, F_t,
                        Fd_n, Fd_t, nx, ny, tx, ty)  # fmt: skip
            slip += d_s
            n_contacts += 1
            if sliding:
                n_sliding += 1
    return OK, slip, n_contacts, n_sliding


@njit
def strip_forces(s, bounds, near_bounds, state, bodies, params, work, step):
    """Phase (1) of a step for strip ``s``: its bodies' forces zeroed, then its pair contacts and
    its wall contacts. Writes the slip and the counts into ``work.part[s]`` and the code (OK or
    an overlap) into ``work.strip_err_i[s, 0]``."""
    b0 = np.uint64(bounds[s])
    b1 = np.uint64(bounds[s + 1])
    fx, fy, tz, visc = work.fx, work.fy, work.tz, work.visc
    for i in range(b0, b1):
        fx[i] = 0.0
        fy[i] = 0.0
        tz[i] = 0.0
        visc[0, i] = 0.0
        visc[1, i] = 0.0
        visc[2, i] = 0.0
        visc[3, i] = 0.0
        visc[4, i] = 0.0
    err_i = work.strip_err_i[s, 1:]
    err_f = work.strip_err_f[s]
    code, slip, n_contacts, n_sliding = pair_contacts(
        b0, b1, state, bodies, work, params.dt, step, err_i, err_f
    )
    if params.has_walls and code == OK:
        code, w_slip, w_contacts, w_sliding = wall_contacts(
            near_bounds[s], near_bounds[s + 1], state, bodies, params, work, step, err_i, err_f
        )
        slip += w_slip
        n_contacts += w_contacts
        n_sliding += w_sliding
    part = work.part
    part[s, COULOMB_SLIP] = slip
    part[s, P_CONTACTS] = n_contacts
    part[s, P_SLIDING] = n_sliding
    work.strip_err_i[s, 0] = code


# These carry the code of the contact law, the walls and the neighbour list (other files): flush
# their on-disk caches when dem_core changes, as the kernel's own (a compiled function keeps the
# code of the functions it calls).
guard([pair_scales, pair_constants, wall_constants, rebuild_neighbour_list, pair_contacts,
       wall_contacts, strip_forces])  # fmt: skip
