"""The time-stepping kernel: contact forces, walls, drive, basal friction, integration, ledger.

The physics terms are functions of their own modules, one term each: the contact law
(:mod:`dem_core.physics.contact`), the walls (:mod:`dem_core.physics.walls`), the basal friction
rules (:mod:`dem_core.physics.basal`) and the drive (:mod:`dem_core.physics.drive`). This module is
the step that calls them in the order of a LIGGGHTS step (:func:`advance`): neighbour list, (1)
forces (:func:`dem_core.engine.forces.strip_forces`: pair and wall contacts), the drive force, (2)
the post-force fixes and the integration (:func:`strip_update`), then the step's sums. The
indices of the kernel's arrays (return codes, ledger and stats slots) are
:mod:`dem_core.engine.layout`'s.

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
from ..physics.drive import DRIVE_F0, drive_force
from ..support.jit import njit
from ..support.jit_cache import guard
from .forces import list_tables, rebuild_neighbour_list, strip_bounds, strip_forces
from .layout import (
    BASAL,
    COULOMB_SLIP,
    DL_FIRST_FAST,
    DL_HELD_STEPS,
    DL_MAX_SPEED,
    DL_STEPS,
    DRIVE_WORK,
    N_CONTACTS,
    N_HELD,
    N_REBUILDS,
    N_SLIDING,
    NEED_CAPACITY,
    NONFINITE,
    NORMAL_DAMPING,
    OK,
    P_CONTACTS,
    P_HELD,
    P_REBUILD,
    P_SLIDING,
    TANGENTIAL_DAMPING,
)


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


# `advance` inlines code from forces.py, contact.py, basal.py, walls.py, drive.py and neighbors.py:
# flush its on-disk cache when they change, and that of the per-strip update, which carries the
# basal rules' code (a cached callee would otherwise be reloaded stale into a recompiled advance).
guard([advance, advance_threaded, _forces_parallel, _update_parallel, strip_update])
