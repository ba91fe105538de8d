"""The time-stepping kernel: contact forces, walls, drive, basal friction, integration, ledger.

The physics terms are functions of their own modules, one term each: the contact law
(:mod:`dem_core.physics.contact`), the walls (:mod:`dem_core.physics.walls`), the basal friction
rules (:mod:`dem_core.physics.basal`) and the drive (:mod:`dem_core.physics.drive`). This module is
the step that calls them in the order of a LIGGGHTS step (:func:`advance`): neighbour list, (1)
forces (:func:`strip_forces`: :func:`pair_contacts`, :func:`wall_contacts`), the drive force, (2)
the post-force fixes and the integration (:func:`strip_update`), then the step's sums.

One call advances the system by up to ``n_steps`` steps without returning to Python. The scheme is
the semi-implicit (symplectic) Euler used by LIGGGHTS-style DEM codes:

    v_{n+1} = v_n + dt F(x_n, v_n) / m,      x_{n+1} = x_n + dt v_{n+1}

so the stored velocities are the ones that move the bodies over the *next* step. Energy
bookkeeping is exact for kinetic energy: with v_bar = (v_n + v_{n+1}) / 2, the per-body identity
1/2 m (v_{n+1}^2 - v_n^2) = dt F . v_bar holds to round-off, so the work of every non-conservative
force is booked with v_bar: the drive, basal friction, and the viscous contact forces (summed per
body into their own accumulators, ``visc``). Booking viscous work with the pre-step velocity
instead would miss a boundary term of order gamma dt / m per collision (about 1% here, because
Herman's k_n, hence gamma, is finite at first touch). Coulomb slip is booked per contact as
cap |d xi|. The balance then closes up to the elastic energy error of the symplectic scheme: a
bounded oscillation of order dt F.v / 2 (its modified energy is conserved), with no drift.

Basal friction (docs/model.md §4), after all in-plane forces F are known, with N = m g, by
``basal_rule`` (the intruder kind's bodies by ``intruder_basal_rule``, which is the same rule
unless the system sets one of its own):

``coulomb`` (BASAL_COULOMB, the default; independent of dt):
  |v| > v'            -> F += -mu_d N v/|v|                      (sliding)
  |v| <= v', |F| <= mu_s N -> held: v = 0, no motion this step   (static friction cancels F)
  otherwise           -> F += -mu_d N F/|F|                      (breaking loose)
A sliding body whose friction impulse would reverse its velocity is held instead (only possible
for dt far above the paper's).

``coulomb_before_drive`` (BASAL_COULOMB_BEFORE_DRIVE): the same Coulomb hold, placed as a
LIGGGHTS basal fix whose ``post_force`` runs *before* the drive's ``fix addforce``. The hold test
sees only the contact and wall forces F_c; the external forces F_e (the drive, constant external
forces) are added after it:
  |v| > v'                 -> F += -mu_d N v/|v|                  (sliding, as ``coulomb``)
  |v| <= v', |F_c| <= mu_s N -> held: v = 0, F_c cancelled; then v = dt F_e / m (a creep at
                              |F_e| dt / m while that stays <= v')
  otherwise                -> F += -mu_d N F_c/|F_c|               (breaking loose)
A body with F_e = 0 (every grain) is treated exactly as under ``coulomb``, bit for bit. On a
creeping step each force's work is booked with the step's displacement, as under ``stop`` below.

``stop`` (BASAL_STOP, the paper's sentence as written: for v <= v' "a static friction force
-mu_s m g u/|u| is applied and the particle is stopped (by imposing v_i = 0)"). No force test:
  |v| > v'            -> F += -mu_d N v/|v|, usual update
  |v| <= v'           -> KE booked as basal dissipation, v := 0, F += -mu_s N u/|u| (u: the
                         velocity before the stop; no force if u = 0), then the usual update
so a loaded slow body moves by one step's acceleration and is stopped again: it creeps at
|F + F_b| dt/m while that stays <= v'. Our stored velocity is the half-step velocity of
LIGGGHTS's velocity Verlet (both move the bodies by x += dt v), so this is a fix that zeroes v in
``post_force``, between the force computation and ``final_integrate``.

``stop_end_of_step`` (BASAL_STOP_END): the same force, the stop applied to the full-step velocity,
as a fix acting in ``end_of_step`` would: v_full = v + dt/2 F/m; if |v_full| <= v', its KE is
booked and v_full := 0; then v = v_full + dt/2 F/m. The creep is |F + F_b| dt/(2m), half that of
``stop``; both leave the creep when a step's kick |F| dt/m exceeds about v'.

On a stopped step the body moves by dt v_new from a standing start, so every force's work is
booked with that displacement, and what the stop destroys, sum F . dx - (KE_new - KE_old) >= 0,
is basal dissipation: in a steady creep all the work done on the body is dissipated, as under a
viscous drag m/dt. The balance then closes as well as under ``coulomb``.

A held or stopped body keeps its spin: the rules act on translation only, as in the paper; with
``spin_torque`` on, a static/dynamic Coulomb rule (the ``coulomb`` one, under every
``basal_rule``) acts on the spin with the Coulomb torque of a uniformly loaded flat disk,
(2/3) mu N r, and rim speed |omega| r.

One kernel, serial or threaded (``Simulation.strips``): the bodies are split into contiguous index
strips, which are spatial bands because packings are sorted in space; one strip is the serial
run. Each step has a forces phase and an update phase, each a loop over strips, run on Numba's
threads when there are several strips and threads. A strip writes only to its own bodies: a pair
whose partner lies in another strip ("crossing") adds its force to the row body and parks the
partner's share in a share slot, which the partner's strip adds in the update phase in a fixed
order. No sum depends on the thread count, so a run is bitwise the same on 1 or 2 threads; the
strip count changes the order of the crossing pairs' sums (round-off).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..configuration.system import INTRUDER as KIND_INTRUDER
from ..physics.basal import (  # noqa: F401  (the rule indices, re-exported: the kernel's basal_rule)
    BASAL_COULOMB,
    BASAL_COULOMB_BEFORE_DRIVE,
    BASAL_STOP,
    BASAL_STOP_END,
    basal_friction,
    basal_spin_torque,
)
from ..physics.contact import contact_scales, scaled_contact_force, spring_energy
from ..physics.drive import DRIVE_F0, drive_force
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

# Return codes of `advance`.
OK = 0
NEED_CAPACITY = 1
NONFINITE = 2
PAIR_OVERLAP = 3
WALL_OVERLAP = 4

# Ledger slots (cumulative, J).
DRIVE_WORK = 0
BASAL = 1
NORMAL_DAMPING = 2
TANGENTIAL_DAMPING = 3
COULOMB_SLIP = 4
LEDGER_SIZE = 5

# Stats slots: counts of the last step, except N_REBUILDS (cumulative).
N_CONTACTS = 0
N_SLIDING = 1
N_REBUILDS = 2
N_HELD = 3
STATS_SIZE = 4

# Driven-body log (``Workspace.driven_log``, float64, cumulative until reset): what a run of the
# intruder needs at every step and 2 ms samples would miss (a breakout lasting a few steps).
DL_STEPS = 0  # steps counted
DL_HELD_STEPS = 1  # steps on which the driven body was held (or stopped) by basal friction
DL_FIRST_FAST = 2  # 1 + the step index of the first step ending above v' (0: none yet)
DL_MAX_SPEED = 3  # largest speed at the end of a step, m/s
DRIVEN_LOG_SIZE = 4


# Per listed pair, the factors of its contact law that stay fixed while the two bodies touch
# (``pair_const[k, PC_*]``), computed at every list rebuild by :func:`pair_constants`.
PC_R_SUM = 0  # r_i + r_j
PC_BOUND = 1  # overlap bound, max_overlap_ratio x min(r_i, r_j)
PC_X_SCALE = 2  # contact_scales(...)
PC_K_SCALE = 3
PC_KT_RATIO = 4
PC_DAMP_N = 5
PC_DAMP_T = 6
PC_MU = 7
PAIR_CONST_SIZE = 8  # one 64-byte cache line per pair

# Per wall candidate q (body near_wall[q]), the factors of its wall contacts that stay fixed
# (``wall_const[q, WC_*]``), computed with the pair constants by :func:`wall_constants`.
WC_X_SCALE = 0  # wall_scales(...)
WC_K_SCALE = 1
WC_KT_RATIO = 2
WC_DAMP_N = 3
WC_DAMP_T = 4
WC_MU = 5
WC_BOUND = 6  # overlap bound, max_overlap_ratio x r_i
WALL_CONST_SIZE = 8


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


# Per-strip partial sums (one row per strip, padded to 128 bytes so strips do not share a cache
# line): the ledger slots, then the contact, sliding and held counts and the rebuild flag.
P_CONTACTS = 5
P_SLIDING = 6
P_HELD = 7
P_REBUILD = 8
PART_SIZE = 16

# A crossing pair's share for its partner (``share[m]``): fx, fy, tz, then the five viscous terms.
SHARE_SIZE = 8

# Hot loops index with unsigned integers: Numba then skips the negative-index (wraparound) fix-up
# it adds to every access with a signed index, which LLVM cannot drop when a loop starts at a
# value loaded from memory (~12% of the step on the paper system).
ONE = np.uint64(1)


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
            inv_d = 1.0 / d
            nx = dx * inv_d
            ny = dy * inv_d
            tx = -ny
            ty = nx
            dvx = vx_i - vx[j]
            dvy = vy_i - vy[j]
            c_i = r_i - 0.5 * delta
            c_j = radius[j] - 0.5 * delta
            v_n = dvx * nx + dvy * ny
            u_t = dvx * tx + dvy * ty - (c_i * w_i + c_j * w[j])
            F_n, F_t, xi_new, Fd_n, Fd_t, d_s, sliding = scaled_contact_force(
                delta, v_n, u_t, nbr_xi[k], pair_const[k, PC_X_SCALE],
                pair_const[k, PC_K_SCALE], pair_const[k, PC_KT_RATIO],
                pair_const[k, PC_DAMP_N], pair_const[k, PC_DAMP_T], pair_const[k, PC_MU], dt,
            )  # fmt: skip
            nbr_xi[k] = xi_new
            f_x = F_n * nx + F_t * tx
            f_y = F_n * ny + F_t * ty
            fx[i] += f_x
            fy[i] += f_y
            tz[i] -= c_i * F_t
            visc[0, i] += Fd_n * nx
            visc[1, i] += Fd_n * ny
            visc[2, i] += Fd_t * tx
            visc[3, i] += Fd_t * ty
            visc[4, i] -= c_i * Fd_t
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
            fx[i] += F_n * nx + F_t * tx
            fy[i] += F_n * ny + F_t * ty
            tz[i] -= c_i * F_t
            visc[0, i] += Fd_n * nx
            visc[1, i] += Fd_n * ny
            visc[2, i] += Fd_t * tx
            visc[3, i] += Fd_t * ty
            visc[4, i] -= c_i * Fd_t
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


@njit
def add_partner_shares(b0, b1, work):
    """Add to the bodies b0 <= i < b1 the shares that crossing pairs parked for them, in list
    order (a fixed order: no sum depends on the thread count)."""
    in_start, in_m, in_body, share = work.in_start, work.in_m, work.in_body, work.share
    fx, fy, tz, visc = work.fx, work.fy, work.tz, work.visc
    for q in range(np.uint64(in_start[b0]), np.uint64(in_start[b1])):
        i = np.uint64(in_body[q])
        m = np.uint64(in_m[q])
        fx[i] += share[m, 0]
        fy[i] += share[m, 1]
        tz[i] += share[m, 2]
        visc[0, i] += share[m, 3]
        visc[1, i] += share[m, 4]
        visc[2, i] += share[m, 5]
        visc[3, i] += share[m, 6]
        visc[4, i] += share[m, 7]


@njit
def state_guards(b0, b1, x, y, vx, vy, w, x_ref, y_ref, half_skin_sq):
    """``(bad, rebuild)`` of the bodies b0 <= i < b1: some position, velocity or spin is not
    finite (v - v is 0 for a finite v, NaN otherwise); some body moved more than skin/2 from its
    position at the last list rebuild."""
    bad = False
    rebuild = False
    for i in range(np.uint64(b0), np.uint64(b1)):
        residue = (x[i] - x[i]) + (y[i] - y[i]) + (vx[i] - vx[i]) + (vy[i] - vy[i]) + (w[i] - w[i])
        bad |= residue != 0.0
        ddx = x[i] - x_ref[i]
        ddy = y[i] - y_ref[i]
        rebuild |= ddx * ddx + ddy * ddy > half_skin_sq
    return bad, rebuild


@njit
def first_nonfinite(b0, b1, x, y, vx, vy, w):
    """The first body b0 <= i < b1 whose position, velocity or spin is not finite (-1: none)."""
    for i in range(b0, b1):
        if not (
            math.isfinite(x[i]) and math.isfinite(y[i]) and math.isfinite(vx[i])
            and math.isfinite(vy[i]) and math.isfinite(w[i])
        ):  # fmt: skip
            return i
    return -1


@njit
def strip_update(s, bounds, state, bodies, params, work, drive_x, drive_y, step):
    """Phase (2) of a step for strip ``s``: the post-force fixes and the integration of its bodies.

    Per body, in a LIGGGHTS step's order: the partner shares (:func:`add_partner_shares`), the
    external forces and the drive (``fix addforce``), basal friction
    (:func:`dem_core.physics.basal.basal_friction`, the post-force fix), then the symplectic-Euler
    update of translation and spin with each force's work booked (``final_integrate``). Writes the
    step's ledger terms, the held count and the rebuild flag into ``work.part[s]`` (``P_*`` slots)
    and OK or NONFINITE into ``work.strip_err_i[s, 0]`` (then ``err_i`` = (step, i, -1)).
    """
    b0 = bounds[s]
    b1 = bounds[s + 1]
    add_partner_shares(b0, b1, work)
    x, y, vx, vy, w, held = state.x, state.y, state.vx, state.vy, state.omega, state.held
    x_ref, y_ref, ext_fx, ext_fy = state.x_ref, state.y_ref, state.ext_fx, state.ext_fy
    radius, mass, inertia, fixed = bodies.radius, bodies.mass, bodies.inertia, bodies.fixed
    mu_s, mu_d = bodies.basal_static, bodies.basal_dynamic
    gravity, speed_threshold = params.gravity, params.speed_threshold
    grain_rule, intruder_rule = params.basal_rule, params.intruder_basal_rule
    kind = bodies.kind
    spin_torque, dt, driven = params.spin_torque, params.dt, params.driven
    half_skin_sq = 0.25 * params.skin * params.skin
    fx, fy, tz, visc, dt_over_mass = work.fx, work.fy, work.tz, work.visc, work.dt_over_mass
    sums = work.part[s]
    err_i = work.strip_err_i[s, 1:]
    err_f = work.strip_err_f[s]
    drive_work = 0.0
    basal = 0.0
    normal_damping = 0.0
    tangential_damping = 0.0
    n_held = 0
    code = OK
    for i in range(np.uint64(b0), np.uint64(b1)):
        if fixed[i]:
            vx[i] = 0.0
            vy[i] = 0.0
            w[i] = 0.0
            continue
        # fix addforce: the constant external force and the drive
        ex = ext_fx[i]
        ey = ext_fy[i]
        if driven >= 0 and i == np.uint64(driven):
            ex += drive_x
            ey += drive_y
        # the basal fix
        m_i = mass[i]
        normal_load = m_i * gravity
        speed = math.sqrt(vx[i] * vx[i] + vy[i] * vy[i])
        basal_rule = intruder_rule if kind[i] == KIND_INTRUDER else grain_rule
        is_held, moves, vnx, vny, vbx, vby, fbx, fby, dissipated = basal_friction(
            basal_rule, vx[i], vy[i], speed, fx[i], fy[i], ex, ey, m_i, dt_over_mass[i],
            normal_load, mu_s[i], mu_d[i], speed_threshold, dt,
        )  # fmt: skip
        if is_held:
            n_held += 1
            basal += dissipated
        # final_integrate: translation, each force's work booked with (vbx, vby)
        if moves:
            if ex != 0.0 or ey != 0.0:  # adding a zero term would leave the sum as it is
                drive_work += (ex * vbx + ey * vby) * dt
            basal -= (fbx * vbx + fby * vby) * dt
            normal_damping -= (visc[0, i] * vbx + visc[1, i] * vby) * dt
            tangential_damping -= (visc[2, i] * vbx + visc[3, i] * vby) * dt
            vx[i] = vnx
            vy[i] = vny
            x[i] += vnx * dt
            y[i] += vny * dt
        else:
            vx[i] = 0.0
            vy[i] = 0.0
        # spin, with the optional basal torque (off: no torque term and no basal work, which
        # keeps two operations off the loop's dependency chains)
        T = tz[i]
        if spin_torque:
            tb, spin_held = basal_spin_torque(
                w[i], T, radius[i], normal_load, mu_s[i], mu_d[i], speed_threshold
            )
            if spin_held:
                basal += 0.5 * inertia[i] * w[i] * w[i]
                w[i] = 0.0
            else:
                wn = w[i] + (T + tb) * dt / inertia[i]
                wb = 0.5 * (w[i] + wn)
                basal -= tb * wb * dt
                tangential_damping -= visc[4, i] * wb * dt
                w[i] = wn
        else:
            wn = w[i] + T * dt / inertia[i]
            wb = 0.5 * (w[i] + wn)
            tangential_damping -= visc[4, i] * wb * dt
            w[i] = wn
        held[i] = is_held
    # The guards in a pass of their own: a branch-free loop over five arrays that LLVM
    # vectorises, instead of six branches per body inside the update.
    bad, rebuild = state_guards(b0, b1, x, y, vx, vy, w, x_ref, y_ref, half_skin_sq)
    if bad:
        code = NONFINITE
        err_i[0] = step
        err_i[1] = first_nonfinite(b0, b1, x, y, vx, vy, w)
        err_i[2] = -1
        err_f[0] = np.nan
        err_f[1] = np.nan
    sums[DRIVE_WORK] = drive_work
    sums[BASAL] = basal
    sums[NORMAL_DAMPING] = normal_damping
    sums[TANGENTIAL_DAMPING] = tangential_damping
    sums[P_HELD] = n_held
    sums[P_REBUILD] = 1.0 if rebuild else 0.0
    work.strip_err_i[s, 0] = code


@njit(parallel=True)
def _forces_parallel(n_strips, bounds, near_bounds, state, bodies, params, work, step):
    # The parallel loop only calls a compiled function: parfor analysis of a large body is slow.
    for s in numba.prange(n_strips):
        strip_forces(s, bounds, near_bounds, state, bodies, params, work, step)


@njit(parallel=True)
def _update_parallel(n_strips, bounds, state, bodies, params, work, drive_x, drive_y, step):
    for s in numba.prange(n_strips):
        strip_update(s, bounds, state, bodies, params, work, drive_x, drive_y, step)


@njit
def _first_error(n_strips, strip_err_i, strip_err_f, err_i, err_f):
    """The lowest strip's error code (OK if none), copied to err_i / err_f."""
    for s in range(n_strips):
        if strip_err_i[s, 0] != OK:
            err_i[0] = strip_err_i[s, 1]
            err_i[1] = strip_err_i[s, 2]
            err_i[2] = strip_err_i[s, 3]
            err_f[0] = strip_err_f[s, 0]
            err_f[1] = strip_err_f[s, 1]
            return strip_err_i[s, 0]
    return OK


def _make_advance(threaded: bool):
    """The kernel, built serial (``threaded`` False) or with its two phases on Numba's threads.

    ``threaded`` is a constant of each build, so Numba prunes the other branch before typing: the
    serial build never compiles the parallel-region functions (~4 s of a cold start). Both builds
    run the same per-strip functions; caching keys a closure on its cell contents.
    """

    def advance(state, bodies, params, work, n_steps):
        """Advance by ``n_steps``; returns ``(code, steps_done)``. The four inputs are the bundles
        of :mod:`dem_core.engine.kernel` (StateArrays, BodyArrays, Parameters, Workspace).

        ``counters`` = [step, rebuild_needed]. On NEED_CAPACITY the state is untouched for the step
        that failed; ``err_i[0]`` holds the number of pairs needed. On NONFINITE / *_OVERLAP,
        ``err_i`` holds (step, i, j or wall) and ``err_f`` (value, bound) for the diagnostic.
        ``visc`` is (5, n) scratch: the normal-damping force (x, y) and tangential-damping force and
        torque (x, y, z).

        A step, in the order of a LIGGGHTS step: the neighbour list if a body moved more than
        skin/2 (:func:`rebuild_neighbour_list`); (1) forces, :func:`strip_forces` (pair and wall
        contacts); the drive force (:func:`dem_core.physics.drive.drive_force`); (2) post-force
        fixes and integration, :func:`strip_update` (external forces and the drive, basal friction,
        the symplectic-Euler update); then the step's ledger, counts and the driven body's log. Each
        phase is a loop over ``n_strips`` index ranges of the bodies: in order in
        :func:`advance`, on Numba's threads in :func:`advance_threaded`. The result depends on
        ``n_strips`` (the order of the crossing pairs' sums) but not on the build or the number of
        threads: it is bitwise the same on 1, 2 or more threads.
        """
        counters, ledger, drive = state.counters, state.ledger, state.drive
        stats, driven_log, err_i, err_f = work.stats, work.driven_log, work.err_i, work.err_f
        part, strip_err_i, strip_err_f = work.part, work.strip_err_i, work.strip_err_f
        dt, driven, speed_threshold = params.dt, params.driven, params.speed_threshold
        vx, vy, held = state.vx, state.vy, state.held
        n_strips = part.shape[0]
        bounds = strip_bounds(state.x.shape[0], n_strips)
        near_bounds = np.zeros(n_strips + 1, dtype=np.int64)
        # The list may have been (re)built outside this kernel: its derived tables afresh.
        list_tables(state, bodies, params, work, bounds, near_bounds)
        for s_step in range(n_steps):
            step = counters[0]
            # ---------------------------------------------------------------- neighbour list
            if counters[1] != 0:
                n_pairs = rebuild_neighbour_list(state, bodies, params, work)
                if n_pairs < 0:
                    err_i[0] = -n_pairs
                    return NEED_CAPACITY, s_step
                list_tables(state, bodies, params, work, bounds, near_bounds)
                counters[1] = 0
                stats[N_REBUILDS] += 1
            # ---------------------------------------------------------------- (1) forces
            if threaded:  # a constant of the build, pruned before typing
                _forces_parallel(n_strips, bounds, near_bounds, state, bodies, params, work, step)
            else:  # the same strips in order, no thread launches
                for s in range(n_strips):
                    strip_forces(s, bounds, near_bounds, state, bodies, params, work, step)
            code = _first_error(n_strips, strip_err_i, strip_err_f, err_i, err_f)
            if code != OK:
                return code, s_step
            slip = 0.0
            n_contacts = 0.0
            n_sliding = 0.0
            for s in range(n_strips):
                slip += part[s, COULOMB_SLIP]
                n_contacts += part[s, P_CONTACTS]
                n_sliding += part[s, P_SLIDING]
            ledger[COULOMB_SLIP] += slip
            # ---------------------------------------------------------------- the drive
            drive_x = 0.0
            drive_y = 0.0
            if driven >= 0 and drive[DRIVE_F0] != 0.0:
                drive_x, drive_y = drive_force(drive, step, dt)
            # ---------------------------------------------------------------- (2) fixes + update
            if threaded:  # a constant of the build, pruned before typing
                _update_parallel(
                    n_strips, bounds, state, bodies, params, work, drive_x, drive_y, step
                )
            else:
                for s in range(n_strips):
                    strip_update(s, bounds, state, bodies, params, work, drive_x, drive_y, step)
            code = _first_error(n_strips, strip_err_i, strip_err_f, err_i, err_f)
            if code != OK:
                return code, s_step
            # ---------------------------------------------------------------- the step's sums
            n_held = 0.0
            for s in range(n_strips):
                for slot in range(COULOMB_SLIP):  # the update phase's ledger slots
                    ledger[slot] += part[s, slot]
                n_held += part[s, P_HELD]
                if part[s, P_REBUILD] != 0.0:
                    counters[1] = 1
            counters[0] = step + 1
            stats[N_CONTACTS] = int(n_contacts)
            stats[N_SLIDING] = int(n_sliding)
            stats[N_HELD] = int(n_held)
            if driven >= 0:
                speed = math.sqrt(vx[driven] * vx[driven] + vy[driven] * vy[driven])
                driven_log[DL_STEPS] += 1.0
                if held[driven]:
                    driven_log[DL_HELD_STEPS] += 1.0
                if speed > speed_threshold and driven_log[DL_FIRST_FAST] == 0.0:
                    driven_log[DL_FIRST_FAST] = step + 1.0
                if speed > driven_log[DL_MAX_SPEED]:
                    driven_log[DL_MAX_SPEED] = speed
        return OK, n_steps

    # Its own name per build: Numba's cache files and `guard`'s stamps are named after it.
    advance.__name__ = advance.__qualname__ = "advance_threaded" if threaded else "advance"
    return njit(advance)


advance = _make_advance(threaded=False)
advance_threaded = _make_advance(threaded=True)


# `advance` inlines code from contact.py, basal.py, walls.py, drive.py and neighbors.py: flush its
# on-disk cache when they change.
guard([advance, advance_threaded, _forces_parallel, _update_parallel])
