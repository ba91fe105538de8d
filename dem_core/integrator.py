"""The time-stepping kernel: contact forces, walls, drive, basal friction, integration, ledger.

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
``basal_rule``:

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

from .config import BASAL_RULES
from .contact import contact_force, contact_scales, herman_f, scaled_contact_force, spring_scales
from .jit import njit
from .jit_cache import guard
from .neighbors import rebuild_list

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

# Basal rules: the kernel's `basal_rule` argument is the index of the name in `BASAL_RULES`.
BASAL_COULOMB = 0
BASAL_STOP = 1
BASAL_STOP_END = 2
BASAL_COULOMB_BEFORE_DRIVE = 3
assert BASAL_RULES == ("coulomb", "stop", "stop_end_of_step", "coulomb_before_drive")

# Driven-body log (``Workspace.driven_log``, float64, cumulative until reset): what a run of the
# intruder needs at every step and 2 ms samples would miss (a breakout lasting a few steps).
DL_STEPS = 0  # steps counted
DL_HELD_STEPS = 1  # steps on which the driven body was held (or stopped) by basal friction
DL_FIRST_FAST = 2  # 1 + the step index of the first step ending above v' (0: none yet)
DL_MAX_SPEED = 3  # largest speed at the end of a step, m/s
DRIVEN_LOG_SIZE = 4

# Wall order: x_lo (normal +x), x_hi (-x), y_lo (+y), y_hi (-y).
WALL_NX = np.array([1.0, -1.0, 0.0, 0.0])
WALL_NY = np.array([0.0, 0.0, 1.0, -1.0])


@njit
def _history_energy(xi, kt_ratio, k_scale):
    """Spring energy dropped when a contact opens: 1/2 k_t(0) xi^2 (factors of contact_scales)."""
    return 0.5 * kt_ratio * k_scale * herman_f(0.0) * xi * xi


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


# fmt: off
@njit
def _wall_contacts(
    q0, q1, near_wall, x, y, vx, vy, w, wall_xi,
    radius, height, mass, kind, wall_Ec, wall_g, wall_beta, wall_mu, box, dt,
    max_overlap_ratio, step, fx, fy, tz, visc, err_i, err_f,
):
    # fmt: on
    """Contacts of the wall candidates near_wall[q0:q1] with the four lateral walls.

    Returns ``(code, slip, n_contacts, n_sliding)``: OK or WALL_OVERLAP (then ``err_i`` =
    (step, i, wall), ``err_f`` = (overlap, bound)), the Coulomb-slip energy and the counts.
    """
    slip = 0.0
    n_contacts = 0
    n_sliding = 0
    for q in range(q0, q1):
        i = near_wall[q]
        ki = kind[i]
        for wall in range(4):
            if wall == 0:
                gap = x[i] - box[0]
            elif wall == 1:
                gap = box[1] - x[i]
            elif wall == 2:
                gap = y[i] - box[2]
            else:
                gap = box[3] - y[i]
            delta = radius[i] - gap
            if delta <= 0.0:
                if wall_xi[i, wall] != 0.0:
                    k_scale, kt_ratio = spring_scales(height[i], wall_Ec[ki], wall_g[ki])
                    slip += _history_energy(wall_xi[i, wall], kt_ratio, k_scale)
                    wall_xi[i, wall] = 0.0
                continue
            bound = max_overlap_ratio * radius[i]
            if delta > bound:
                err_i[0] = step
                err_i[1] = i
                err_i[2] = wall
                err_f[0] = delta
                err_f[1] = bound
                return WALL_OVERLAP, slip, n_contacts, n_sliding
            nx = WALL_NX[wall]
            ny = WALL_NY[wall]
            tx = -ny
            ty = nx
            c_i = radius[i] - 0.5 * delta
            v_n = vx[i] * nx + vy[i] * ny
            u_t = vx[i] * tx + vy[i] * ty - c_i * w[i]
            F_n, F_t, xi_new, Fd_n, Fd_t, d_s, sliding = contact_force(
                delta, v_n, u_t, wall_xi[i, wall], radius[i], height[i], mass[i],
                wall_Ec[ki], wall_g[ki], wall_beta[ki], wall_mu[ki], dt,
            )  # fmt: skip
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


# fmt: off
@njit
def _update_bodies(
    b0, b1, in_start, in_m, in_body, share,
    x, y, vx, vy, w, held, x_ref, y_ref,
    radius, mass, inertia, mu_s, mu_d, fixed,
    gravity, speed_threshold, basal_rule, spin_torque, dt, half_skin_sq,
    ext_fx, ext_fy, driven, drive_x, drive_y, step,
    fx, fy, tz, visc, sums, err_i, err_f,
):
    # fmt: on
    """Partner shares, basal friction and the symplectic-Euler update of bodies b0 <= i < b1.

    First adds to these bodies the shares that crossing pairs parked for them (in list order).
    Writes the step's ledger terms, the held count and the rebuild flag into ``sums`` (``P_*``
    slots); returns OK or NONFINITE (then ``err_i`` = (step, i, -1), ``err_f`` = nan).
    """
    drive_work = 0.0
    basal = 0.0
    normal_damping = 0.0
    tangential_damping = 0.0
    n_held = 0
    rebuild = False
    code = OK
    for q in range(np.uint64(in_start[b0]), np.uint64(in_start[b1])):  # crossing pairs' shares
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
    for i in range(np.uint64(b0), np.uint64(b1)):
        if fixed[i]:
            vx[i] = 0.0
            vy[i] = 0.0
            w[i] = 0.0
            continue
        ex = ext_fx[i]
        ey = ext_fy[i]
        if driven >= 0 and i == np.uint64(driven):
            ex += drive_x
            ey += drive_y
        Fx = fx[i] + ex
        Fy = fy[i] + ey
        m_i = mass[i]
        normal_load = m_i * gravity
        speed = math.sqrt(vx[i] * vx[i] + vy[i] * vy[i])
        fbx = 0.0
        fby = 0.0
        vnx = vx[i]
        vny = vy[i]
        vbx = 0.0  # the velocity each force's work is booked with (exact KE identity)
        vby = 0.0
        is_held = False
        creeping = False  # held, then moved from rest by the external force alone
        if basal_rule == BASAL_COULOMB or basal_rule == BASAL_COULOMB_BEFORE_DRIVE:
            # the load the hold test sees: every force, or (fix before the drive) no external one
            Lx = Fx
            Ly = Fy
            if basal_rule == BASAL_COULOMB_BEFORE_DRIVE:
                Lx = fx[i]
                Ly = fy[i]
            if speed > speed_threshold:
                along = -mu_d[i] * normal_load / speed  # one division per body: the update is hot
                fbx = along * vx[i]
                fby = along * vy[i]
            else:
                F_mag = math.sqrt(Lx * Lx + Ly * Ly)
                if F_mag <= mu_s[i] * normal_load:
                    is_held = True
                else:
                    along = -mu_d[i] * normal_load / F_mag
                    fbx = along * Lx
                    fby = along * Ly
            if not is_held:
                dt_over_m = dt / m_i
                vnx = vx[i] + (Fx + fbx) * dt_over_m
                vny = vy[i] + (Fy + fby) * dt_over_m
                if (
                    speed > speed_threshold
                    and vnx * vx[i] + vny * vy[i] < 0.0
                    and math.sqrt(Lx * Lx + Ly * Ly) <= mu_s[i] * normal_load
                ):
                    is_held = True  # friction would reverse the motion: it stops instead
                vbx = 0.5 * (vx[i] + vnx)
                vby = 0.5 * (vy[i] + vny)
            if is_held:
                n_held += 1
                if basal_rule == BASAL_COULOMB_BEFORE_DRIVE and (ex != 0.0 or ey != 0.0):
                    # static friction cancels the load it saw; the external force, added after
                    # the hold, moves the body from rest. Booked as under ``stop``: what the
                    # hold destroys, sum F . dx - (KE after - KE before), is basal dissipation.
                    creeping = True
                    fbx = -Lx
                    fby = -Ly
                    dt_over_m = dt / m_i
                    vnx = ex * dt_over_m
                    vny = ey * dt_over_m
                    vbx = vnx
                    vby = vny
                    basal += (ex * vnx + ey * vny) * dt - 0.5 * m_i * (
                        vnx * vnx + vny * vny - speed * speed
                    )
                else:
                    basal += 0.5 * m_i * speed * speed
                    vx[i] = 0.0
                    vy[i] = 0.0
        else:
            # The paper's rule as written: the force along -u (dynamic above v', static below),
            # and a stop with no force test. The stop's kinetic energy is basal dissipation.
            if speed > speed_threshold:
                along = -mu_d[i] * normal_load / speed
                fbx = along * vx[i]
                fby = along * vy[i]
            elif speed > 0.0:
                along = -mu_s[i] * normal_load / speed
                fbx = along * vx[i]
                fby = along * vy[i]
            half_kick = 0.5 * dt / m_i
            kx = (Fx + fbx) * half_kick
            ky = (Fy + fby) * half_kick
            if basal_rule == BASAL_STOP:  # post_force: the half-step velocity is zeroed
                is_held = speed <= speed_threshold
                if is_held:
                    vnx = 2.0 * kx
                    vny = 2.0 * ky
                else:
                    vnx = vx[i] + 2.0 * kx
                    vny = vy[i] + 2.0 * ky
            else:  # end_of_step: the full-step velocity is zeroed
                hx = vx[i] + kx
                hy = vy[i] + ky
                is_held = hx * hx + hy * hy <= speed_threshold * speed_threshold
                if is_held:
                    vnx = kx
                    vny = ky
                else:
                    vnx = hx + kx
                    vny = hy + ky
            if is_held:
                # A stopped body moves by dt vn from a standing start: each force's work is
                # booked with that displacement (as F . dx), and what the stop destroys,
                # sum F . dx - (KE after - KE before), is basal dissipation (>= 0). With the
                # mean velocity instead, the creep's displacement would carry half the work.
                vbx = vnx
                vby = vny
                basal += ((Fx + fbx) * vnx + (Fy + fby) * vny) * dt - 0.5 * m_i * (
                    vnx * vnx + vny * vny - speed * speed
                )
            else:
                vbx = 0.5 * (vx[i] + vnx)
                vby = 0.5 * (vy[i] + vny)
            if is_held:
                n_held += 1
        if not is_held or creeping or not (
            basal_rule == BASAL_COULOMB or basal_rule == BASAL_COULOMB_BEFORE_DRIVE
        ):
            drive_work += (ex * vbx + ey * vby) * dt
            basal -= (fbx * vbx + fby * vby) * dt
            normal_damping -= (visc[0, i] * vbx + visc[1, i] * vby) * dt
            tangential_damping -= (visc[2, i] * vbx + visc[3, i] * vby) * dt
            vx[i] = vnx
            vy[i] = vny
            x[i] += vnx * dt
            y[i] += vny * dt
        # spin
        T = tz[i]
        tb = 0.0
        spin_held = False
        if spin_torque:
            lever = (2.0 / 3.0) * radius[i] * normal_load
            if abs(w[i]) * radius[i] > speed_threshold:
                tb = -mu_d[i] * lever if w[i] > 0.0 else mu_d[i] * lever
            elif abs(T) <= mu_s[i] * lever:
                spin_held = True
            else:
                tb = -mu_d[i] * lever if T > 0.0 else mu_d[i] * lever
        if spin_held:
            basal += 0.5 * inertia[i] * w[i] * w[i]
            w[i] = 0.0
        else:
            wn = w[i] + (T + tb) * dt / inertia[i]
            wb = 0.5 * (w[i] + wn)
            basal -= tb * wb * dt
            tangential_damping -= visc[4, i] * wb * dt
            w[i] = wn
        held[i] = is_held
        if not (
            math.isfinite(x[i]) and math.isfinite(y[i]) and math.isfinite(vx[i])
            and math.isfinite(vy[i]) and math.isfinite(w[i])
        ):  # fmt: skip
            code = NONFINITE
            err_i[0] = step
            err_i[1] = i
            err_i[2] = -1
            err_f[0] = np.nan
            err_f[1] = np.nan
            break
        ddx = x[i] - x_ref[i]
        ddy = y[i] - y_ref[i]
        if ddx * ddx + ddy * ddy > half_skin_sq:
            rebuild = True
    sums[DRIVE_WORK] = drive_work
    sums[BASAL] = basal
    sums[NORMAL_DAMPING] = normal_damping
    sums[TANGENTIAL_DAMPING] = tangential_damping
    sums[P_HELD] = n_held
    sums[P_REBUILD] = 1.0 if rebuild else 0.0
    return code



# fmt: off
@njit
def _strip_forces(
    s, bounds, near_bounds, pair_slot, share,
    x, y, vx, vy, w, wall_xi, start, nbr_j, nbr_xi, pair_const,
    radius, height, mass, kind, wall_Ec, wall_g, wall_beta, wall_mu,
    has_walls, box, near_wall, dt, max_overlap_ratio, step,
    fx, fy, tz, visc, part, strip_err_i, strip_err_f,
):
    # fmt: on
    """Contact forces of strip ``s``: the pairs listed under its rows, then its wall contacts.

    A pair k = (i, j) adds its force to the row body i and its opposite to j. If j lies in another
    strip, j's share is parked in ``share[pair_slot[k]]`` instead (zeros when the pair does not
    touch), so a strip writes only to its own bodies. Sets ``strip_err_i[s, 0]`` on an overlap.
    The row body's values are read into locals once per row (``x_i``, ...); its sums stay in the
    arrays, which measured faster than register accumulators (register pressure).
    """
    b0 = np.uint64(bounds[s])
    b1 = np.uint64(bounds[s + 1])
    span = b1 - b0  # j lies in this strip iff j - b0 < span (unsigned: j < b0 wraps around)
    for i in range(b0, b1):
        fx[i] = 0.0
        fy[i] = 0.0
        tz[i] = 0.0
        visc[0, i] = 0.0
        visc[1, i] = 0.0
        visc[2, i] = 0.0
        visc[3, i] = 0.0
        visc[4, i] = 0.0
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
                    slip += _history_energy(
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
                strip_err_i[s, 1] = step
                strip_err_i[s, 2] = i
                strip_err_i[s, 3] = j
                strip_err_f[s, 0] = delta
                strip_err_f[s, 1] = pair_const[k, PC_BOUND]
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
    # ---------------------------------------------------------------- lateral walls
    if has_walls and code == OK:
        code, w_slip, w_contacts, w_sliding = _wall_contacts(
            near_bounds[s], near_bounds[s + 1], near_wall, x, y, vx, vy, w, wall_xi,
            radius, height, mass, kind, wall_Ec, wall_g, wall_beta, wall_mu, box, dt,
            max_overlap_ratio, step, fx, fy, tz, visc, strip_err_i[s, 1:], strip_err_f[s],
        )  # fmt: skip
        slip += w_slip
        n_contacts += w_contacts
        n_sliding += w_sliding
    part[s, COULOMB_SLIP] = slip
    part[s, P_CONTACTS] = n_contacts
    part[s, P_SLIDING] = n_sliding
    strip_err_i[s, 0] = code


# fmt: off
@njit
def _strip_update(
    s, bounds, in_start, in_m, in_body, share,
    x, y, vx, vy, w, held, x_ref, y_ref,
    radius, mass, inertia, mu_s, mu_d, fixed,
    gravity, speed_threshold, basal_rule, spin_torque, dt, half_skin_sq,
    ext_fx, ext_fy, driven, drive_x, drive_y, step,
    fx, fy, tz, visc, part, strip_err_i, strip_err_f,
):
    # fmt: on
    """Partner shares, basal friction and the update of strip ``s``'s bodies."""
    strip_err_i[s, 0] = _update_bodies(
        bounds[s], bounds[s + 1], in_start, in_m, in_body, share,
        x, y, vx, vy, w, held, x_ref, y_ref,
        radius, mass, inertia, mu_s, mu_d, fixed,
        gravity, speed_threshold, basal_rule, spin_torque, dt, half_skin_sq,
        ext_fx, ext_fy, driven, drive_x, drive_y, step,
        fx, fy, tz, visc, part[s], strip_err_i[s, 1:], strip_err_f[s],
    )  # fmt: skip


# fmt: off
@njit(parallel=True)
def _forces_parallel(
    n_strips, bounds, near_bounds, pair_slot, share,
    x, y, vx, vy, w, wall_xi, start, nbr_j, nbr_xi, pair_const,
    radius, height, mass, kind, wall_Ec, wall_g, wall_beta, wall_mu,
    has_walls, box, near_wall, dt, max_overlap_ratio, step,
    fx, fy, tz, visc, part, strip_err_i, strip_err_f,
):
    # The parallel loop only calls a compiled function: parfor analysis of a large body is slow.
    for s in numba.prange(n_strips):
        _strip_forces(
            s, bounds, near_bounds, pair_slot, share,
            x, y, vx, vy, w, wall_xi, start, nbr_j, nbr_xi, pair_const,
            radius, height, mass, kind, wall_Ec, wall_g, wall_beta, wall_mu,
            has_walls, box, near_wall, dt, max_overlap_ratio, step,
            fx, fy, tz, visc, part, strip_err_i, strip_err_f,
        )


@njit(parallel=True)
def _update_parallel(
    n_strips, bounds, in_start, in_m, in_body, share,
    x, y, vx, vy, w, held, x_ref, y_ref,
    radius, mass, inertia, mu_s, mu_d, fixed,
    gravity, speed_threshold, basal_rule, spin_torque, dt, half_skin_sq,
    ext_fx, ext_fy, driven, drive_x, drive_y, step,
    fx, fy, tz, visc, part, strip_err_i, strip_err_f,
):
    for s in numba.prange(n_strips):
        _strip_update(
            s, bounds, in_start, in_m, in_body, share,
            x, y, vx, vy, w, held, x_ref, y_ref,
            radius, mass, inertia, mu_s, mu_d, fixed,
            gravity, speed_threshold, basal_rule, spin_torque, dt, half_skin_sq,
            ext_fx, ext_fy, driven, drive_x, drive_y, step,
            fx, fy, tz, visc, part, strip_err_i, strip_err_f,
        )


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
        of :mod:`dem_core.kernel` (StateArrays, BodyArrays, Parameters, Workspace).

        ``counters`` = [step, rebuild_needed]. On NEED_CAPACITY the state is untouched for the step
        that failed; ``err_i[0]`` holds the number of pairs needed. On NONFINITE / *_OVERLAP,
        ``err_i`` holds (step, i, j or wall) and ``err_f`` (value, bound) for the diagnostic.
        ``visc`` is (5, n) scratch: the normal-damping force (x, y) and tangential-damping force and
        torque (x, y, z).

        Each step has two phases, forces (:func:`_strip_forces`) then update
        (:func:`_update_bodies`), each a loop over ``n_strips`` index ranges of the bodies: in order
        in :func:`advance`, on Numba's threads in :func:`advance_threaded`. The result depends on
        ``n_strips`` (the order of the crossing pairs' sums) but not on the build or the number of
        threads: it is bitwise the same on 1, 2 or more threads.
        """
        # The bundles' arrays under the names the step loop below uses.
        x, y, vx, vy, w, held = state.x, state.y, state.vx, state.vy, state.omega, state.held
        x_ref, y_ref, wall_xi, counters = state.x_ref, state.y_ref, state.wall_xi, state.counters
        start, nbr_j, nbr_xi, ledger = state.nbr_start, state.nbr_j, state.nbr_xi, state.ledger
        ext_fx, ext_fy = state.ext_fx, state.ext_fy
        F0, omega, phase_ref = state.drive[0], state.drive[1], state.drive[2]
        step_ref = np.int64(state.drive[3])
        radius, height, mass, inertia = bodies.radius, bodies.height, bodies.mass, bodies.inertia
        kind, mu_s, mu_d = bodies.kind, bodies.basal_static, bodies.basal_dynamic
        fixed = bodies.fixed
        pair_Ec, pair_g, pair_beta = params.pair_Ec, params.pair_g, params.pair_beta
        wall_Ec, wall_g, wall_beta = params.wall_Ec, params.wall_g, params.wall_beta
        pair_mu, wall_mu = params.pair_mu, params.wall_mu
        has_walls, box, dt, gravity = params.has_walls, params.box, params.dt, params.gravity
        speed_threshold, basal_rule = params.speed_threshold, params.basal_rule
        spin_torque, max_overlap_ratio = params.spin_torque, params.max_overlap_ratio
        skin, driven = params.skin, params.driven
        start_b, nbr_j_b, nbr_xi_b = work.start_b, work.nbr_j_b, work.nbr_xi_b
        pair_i, pair_j, pair_const = work.pair_i, work.pair_j, work.pair_const
        is_large, r_small_max = work.is_large, work.r_small_max[0]
        near_wall, n_near = work.near_wall, work.n_near
        stats, driven_log, err_i, err_f = work.stats, work.driven_log, work.err_i, work.err_f
        fx, fy, tz, visc = work.fx, work.fy, work.tz, work.visc
        pair_slot, in_start, in_m, in_body = work.pair_slot, work.in_start, work.in_m, work.in_body
        share, part = work.share, work.part
        strip_err_i, strip_err_f = work.strip_err_i, work.strip_err_f
        n_strips = part.shape[0]
        n = x.shape[0]
        half_skin_sq = 0.25 * skin * skin
        bounds = strip_bounds(n, n_strips)
        near_bounds = np.zeros(n_strips + 1, dtype=np.int64)
        # The list may have been (re)built outside this kernel: its derived tables afresh.
        pair_constants(
            start, nbr_j, radius, height, mass, fixed, kind, pair_Ec, pair_g, pair_beta, pair_mu,
            max_overlap_ratio, pair_const,
        )  # fmt: skip
        classify_pairs(start, nbr_j, bounds, pair_slot, in_start, in_m, in_body)
        _near_wall_bounds(near_wall, n_near[0], bounds, near_bounds)
        for s_step in range(n_steps):
            step = counters[0]
            # ---------------------------------------------------------------- neighbour list
            if counters[1] != 0:
                n_pairs = rebuild_list(
                    x, y, radius, is_large, skin, r_small_max, start, nbr_j, nbr_xi, start_b,
                    nbr_j_b, nbr_xi_b, pair_i, pair_j, has_walls, box, near_wall, n_near, x_ref,
                    y_ref,
                )  # fmt: skip
                if n_pairs < 0:
                    err_i[0] = -n_pairs
                    return NEED_CAPACITY, s_step
                pair_constants(
                    start, nbr_j, radius, height, mass, fixed, kind, pair_Ec, pair_g, pair_beta,
                    pair_mu, max_overlap_ratio, pair_const,
                )  # fmt: skip
                classify_pairs(start, nbr_j, bounds, pair_slot, in_start, in_m, in_body)
                _near_wall_bounds(near_wall, n_near[0], bounds, near_bounds)
                counters[1] = 0
                stats[N_REBUILDS] += 1
            # ---------------------------------------------------------------- (1) forces
            if threaded:  # a constant of the build, pruned before typing
                _forces_parallel(
                    n_strips, bounds, near_bounds, pair_slot, share,
                    x, y, vx, vy, w, wall_xi, start, nbr_j, nbr_xi, pair_const,
                    radius, height, mass, kind, wall_Ec, wall_g, wall_beta, wall_mu,
                    has_walls, box, near_wall, dt, max_overlap_ratio, step,
                    fx, fy, tz, visc, part, strip_err_i, strip_err_f,
                )  # fmt: skip
            else:  # the same strips in order, no thread launches
                for s in range(n_strips):
                    _strip_forces(
                        s, bounds, near_bounds, pair_slot, share,
                        x, y, vx, vy, w, wall_xi, start, nbr_j, nbr_xi, pair_const,
                        radius, height, mass, kind, wall_Ec, wall_g, wall_beta, wall_mu,
                        has_walls, box, near_wall, dt, max_overlap_ratio, step,
                        fx, fy, tz, visc, part, strip_err_i, strip_err_f,
                    )  # fmt: skip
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
            # ---------------------------------------------------------------- drive
            drive_x = 0.0
            drive_y = 0.0
            if driven >= 0 and F0 != 0.0:
                theta = phase_ref + omega * ((step - step_ref) * dt)
                drive_x = abs(F0 * math.cos(theta))
                drive_y = F0 * math.sin(theta)
            # ---------------------------------------------------------------- (2) basal + update
            if threaded:  # a constant of the build, pruned before typing
                _update_parallel(
                    n_strips, bounds, in_start, in_m, in_body, share,
                    x, y, vx, vy, w, held, x_ref, y_ref,
                    radius, mass, inertia, mu_s, mu_d, fixed,
                    gravity, speed_threshold, basal_rule, spin_torque, dt, half_skin_sq,
                    ext_fx, ext_fy, driven, drive_x, drive_y, step,
                    fx, fy, tz, visc, part, strip_err_i, strip_err_f,
                )  # fmt: skip
            else:
                for s in range(n_strips):
                    _strip_update(
                        s, bounds, in_start, in_m, in_body, share,
                        x, y, vx, vy, w, held, x_ref, y_ref,
                        radius, mass, inertia, mu_s, mu_d, fixed,
                        gravity, speed_threshold, basal_rule, spin_torque, dt, half_skin_sq,
                        ext_fx, ext_fy, driven, drive_x, drive_y, step,
                        fx, fy, tz, visc, part, strip_err_i, strip_err_f,
                    )  # fmt: skip
            code = _first_error(n_strips, strip_err_i, strip_err_f, err_i, err_f)
            if code != OK:
                return code, s_step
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


# `advance` inlines code from contact.py and neighbors.py: flush its on-disk cache when they change.
guard([advance, advance_threaded, _forces_parallel, _update_parallel])
