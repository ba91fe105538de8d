"""Binary collisions and frictional contacts with a wall or a pinned grain, against analysis.

Basal friction is switched off with gravity = 0 (N = m g = 0), so each body moves under contact
and external forces only. References are independent of dem_core's integrator: an adaptive ODE
solution of the normal impact, and rigid-body mechanics (rolling without slipping vs Coulomb
sliding) for forced contacts.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import dem_core as dc
from dem_core.physics.contact import normal_stiffness

DT = 3.2e-6
R = 2.0e-3  # small grain radius
H = 3.2e-3


def approx(expected, rel=1e-12, abs=0.0):
    """pytest.approx without its default abs = 1e-12 (velocities, spins and energies here are
    small numbers)."""
    return pytest.approx(expected, rel=rel, abs=abs)


def no_basal(**extra) -> dc.SimulationConfig:
    overrides = {"basal_friction": {"gravity": 0.0}}
    for key, value in extra.items():
        overrides[key] = value
    return dc.load_config("paper", overrides=overrides)


# ------------------------------------------------------------------------------------------------
# Head-on collision: restitution
# ------------------------------------------------------------------------------------------------


def ode_restitution(v0: float, m_eff: float, r_c: float, h_m: float, E_c: float, beta: float):
    """Integrate m* delta'' = -F_n(delta, delta') from first touch to separation (delta = 0).

    F_n = k_n(delta) delta - gamma_n v_n with v_n = (v_i - v_j).n = -delta' (n from j to i:
    approaching means v_n < 0, delta' > 0), so F_n = k_n delta + gamma_n delta', with
    gamma_n = -beta sqrt(5 k_n m*). No clipping: the force may be attractive near the end, as in
    the kernel. Returns (e, contact time).
    """

    def rhs(_t, y):
        d, dd = y
        k = normal_stiffness(max(d, 0.0), r_c, h_m, E_c)
        gamma = -beta * math.sqrt(5.0 * k * m_eff)
        return [dd, -(k * d + gamma * dd) / m_eff]

    def separated(_t, y):
        return y[0]

    separated.terminal = True
    separated.direction = -1
    sol = solve_ivp(
        rhs, (0.0, 1.0), [0.0, v0], events=separated, rtol=1e-10, atol=1e-16, method="DOP853"
    )
    assert sol.status == 1  # ended on the separation event
    return -sol.y_events[0][0][1] / v0, sol.t_events[0][0]


def dem_restitution(cfg, v0: float, gap_phase: float = 0.0) -> tuple[float, dc.Simulation]:
    """Two small grains approaching at relative speed v0 (each at v0/2), measured e.

    ``gap_phase`` in [0, 1) starts them gap_phase * v0 dt apart, which shifts the instant of first
    touch within a time step.
    """
    sim = dc.two_disks(
        cfg,
        separation=2.0 * R + gap_phase * v0 * cfg.time_step,
        velocity_1=(0.5 * v0, 0.0),
        velocity_2=(-0.5 * v0, 0.0),
    )
    sim.run(400)  # contact lasts ~100 steps (t_c ~ 0.3 ms); afterwards free flight
    st = sim.state
    assert st.x[1] - st.x[0] > 2.0 * R  # separated
    assert sim.stats().contacts == 0
    assert np.all(np.abs(st.vx) > cfg.basal_friction.speed_threshold)  # not stopped by the hold
    return -(st.vx[1] - st.vx[0]) / (-v0), sim


@pytest.mark.parametrize(
    ("e_nominal", "e_expected"),
    [(0.3, 0.2540), (0.7, 0.6709)],  # ODE values at v0 = 0.1 m/s, quoted for the report
)
def test_head_on_restitution(e_nominal, e_expected):
    """Measured e vs the ODE of the same contact law, and vs the nominal e.

    Measured (v0 = 0.1 m/s, grains touching at t = 0, dt = 3.2e-6 s):
        nominal 0.3 -> ODE 0.25398, DEM 0.25553 (+0.6 %)
        nominal 0.7 -> ODE 0.67095, DEM 0.67172 (+0.1 %)
    Why e < nominal: beta -> gamma_n = -beta sqrt(5 k_n m*) is LIGGGHTS' Hertz damping
    (2 sqrt(5/6) beta sqrt(S_n m*) with S_n = 3/2 k_n); for Hertz's F ~ delta^3/2 it returns the
    nominal e exactly (checked: 0.30000, 0.70000 with the same ODE). Herman's k_n is nearly
    constant at these overlaps (x ~ 5e-4, k_n varies by ~1.5 %), i.e. a linear spring, for which
    the damping ratio is zeta = -beta sqrt(5) / 2 instead of -beta, and e_lin =
    exp(-pi zeta / sqrt(1 - zeta^2)) = 0.2537 / 0.6707: this, not the stiffness law's shape,
    sets e, and it is nearly speed independent. Not clipping the attractive end of the force
    lowers e further: clipping F_n >= 0 in the same ODE would give 0.364 / 0.693.
    DEM vs ODE: the damping force does not vanish at delta = 0, and the discrete first and last
    contact steps each carry an impulse error up to ~gamma_n v dt, ~2 zeta omega dt ~ 2.7 %
    (e = 0.3) or 0.9 % (e = 0.7) of the relative velocity change, varying with where in a
    step the touch falls; averaged over touch phases it is 0.8 % and 0.0 %. Hence: one collision
    within 1 % here (as specified), each of 8 touch phases within 3 %, their mean within 1 %.
    """
    cfg = no_basal(contacts={"grain_grain": {"restitution": e_nominal}})
    v0 = 0.1
    e_dem, sim = dem_restitution(cfg, v0)
    b, c = sim.system.bodies, sim.system.contacts
    m_eff = b.mass[0] * b.mass[1] / (b.mass[0] + b.mass[1])
    e_ode, t_c = ode_restitution(v0, m_eff, R / 2.0, H, c.pair_Ec[0, 0], c.pair_beta[0, 0])
    print(f"\ne nominal {e_nominal}: ODE {e_ode:.5f}, DEM {e_dem:.5f}, contact {t_c * 1e3:.3f} ms")
    assert e_ode == approx(e_expected, rel=2e-4)
    assert e_dem == approx(e_ode, rel=0.01)

    # the linear-oscillator estimate explains the offset from the nominal value
    zeta = -c.pair_beta[0, 0] * math.sqrt(5.0) / 2.0
    e_lin = math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))
    assert e_ode == approx(e_lin, rel=2e-3)
    assert e_ode < e_nominal - 0.02

    phases = [dem_restitution(cfg, v0, k / 8.0)[0] for k in range(8)]
    assert np.all(np.abs(np.asarray(phases) / e_ode - 1.0) < 0.03)
    assert np.mean(phases) == approx(e_ode, rel=0.01)

    # energy: initial kinetic = final kinetic + normal damping; nothing else acts (no friction
    # head-on, no basal). The scheme's energy error is O(dt) while in contact (symplectic Euler
    # conserves a shadow energy differing by ~dt F.v / 2) and vanishes with F once the contact
    # has opened: measured 1.6e-5 (e = 0.3) and 8.9e-5 (e = 0.7).
    E = sim.energy()
    assert E.dissipated_normal_damping > 0.0
    assert E.dissipated_basal == 0.0 and E.dissipated_coulomb_slip == 0.0
    assert abs(E.relative_balance_error) < 1e-3
    assert E.kinetic / E.initial_mechanical == approx(e_dem**2, rel=1e-9)  # momentum is zero


def test_collision_speed_independence():
    """e barely depends on the impact speed: zeta = -beta sqrt(5)/2 does not depend on k_n, and
    Herman's k_n changes by only ~1 % between the peak overlaps at 0.05 and 0.1 m/s (4.7 and
    9.4 um). Measured with the ODE: 0.25385 vs 0.25398 (5e-4 apart); tolerance 3e-3."""
    cfg = no_basal()
    sim = dc.two_disks(cfg)
    b, c = sim.system.bodies, sim.system.contacts
    m_eff = 0.5 * b.mass[0]
    e = [
        ode_restitution(v, m_eff, R / 2, H, c.pair_Ec[0, 0], c.pair_beta[0, 0])[0]
        for v in (0.05, 0.1)
    ]
    assert e[0] == approx(e[1], rel=3e-3)


# ------------------------------------------------------------------------------------------------
# Disk pressed against the right wall: rolling vs sliding
# ------------------------------------------------------------------------------------------------


def _pressed_on_wall(F_N: float) -> dc.Simulation:
    """A small grain pushed into the right wall by F_N (+x) and settled.

    The disk starts just touching and the load compresses it (no reliance on pre-compression,
    which HEAD cba6846 rejected, see test_guards); the wall contact (e = 0.7, zeta ~ 0.13,
    omega ~ 1.1e4 rad/s) rings down with time constant ~0.75 ms, so 3000 steps (9.6 ms) leave
    ~1e-6 of the initial transient; the equilibrium overlap F_N = k_n(delta) delta is checked.
    """
    sim = dc.disk_against_wall(no_basal())
    sim.set_external_force(0, F_N, 0.0)
    sim.run(3000)
    r, h = sim.system.bodies.radius[0], sim.system.bodies.height[0]
    delta = sim.state.x[0] + r - sim.system.box[1]
    k = normal_stiffness(delta, r, h, sim.system.contacts.wall_Ec[0])
    assert k * delta == approx(F_N, rel=1e-6)  # the equilibrium overlap F_N = k_n(delta) delta
    return sim


def _accelerations(sim: dc.Simulation, n_transient: int, n_window: int):
    """(a_y, alpha) from the velocity change across a window after a transient."""
    st = sim.state
    sim.run(n_transient)
    t1, v1, w1 = sim.time, st.vy[0], st.omega[0]
    sim.run(n_window)
    t2, v2, w2 = sim.time, st.vy[0], st.omega[0]
    return (v2 - v1) / (t2 - t1), (w2 - w1) / (t2 - t1)


F_N_WALL = 0.01  # N, ~20 grain weights; overlap 1.7 um


@pytest.mark.parametrize("load_ratio", [0.5, 0.96])  # F_T / 3 as a fraction of mu F_N
def test_wall_rolling_without_slipping(load_ratio):
    """F_T / 3 < mu F_N: the disk rolls, a_y = F_T / (m + I/c^2), omega = -v_y / c (clockwise).

    Rigid-body mechanics: m a = F_T + f, I alpha = c f (friction f along +y acting at the contact
    point +c x), rolling a = -c alpha; so f = -(I/c^2) a and the needed friction is
    F_T (I/c^2) / (m + I/c^2) ~ F_T/3, below mu F_N here even at 96 % of the limit. The tangential
    spring settles within ~0.2 ms (damped, omega_t ~ 1.3e4 rad/s); the window starts at 1.6 ms.
    Agreement is to ~1e-4 (measured 3e-5); tolerance 1 %.
    """
    sim = _pressed_on_wall(F_N_WALL)
    b, c = sim.system.bodies, sim.system.contacts
    m, inertia, mu = b.mass[0], b.inertia[0], c.wall_mu[0]
    F_T = 3.0 * load_ratio * mu * F_N_WALL
    sim.set_external_force(0, F_N_WALL, F_T)
    a_y, alpha = _accelerations(sim, 500, 1000)
    lever = b.radius[0] - 0.5 * (sim.state.x[0] + b.radius[0] - sim.system.box[1])
    a_roll = F_T / (m + inertia / lever**2)
    print(f"\nwall stick F_T={F_T:.4g}: a_y {a_y:.5g} vs {a_roll:.5g}")
    assert a_y == approx(a_roll, rel=0.01)
    assert alpha == approx(-a_roll / lever, rel=0.01)
    assert sim.state.omega[0] < 0.0  # clockwise for a disk rolling up (+y) a wall on its right
    assert sim.state.omega[0] == approx(-sim.state.vy[0] / lever, rel=1e-4)
    assert sim.stats().sliding_contacts == 0


@pytest.mark.parametrize("load_ratio", [1.04, 2.5])
def test_wall_sliding(load_ratio):
    """F_T / 3 > mu F_N: the contact slides, a_y = (F_T - mu F_N)/m, alpha = -mu F_N c / I.

    The friction force sits on the cone (mu F_N, opposing the upward slip) and its torque about
    the centre is -c mu F_N (clockwise). The spin lags the rolling value, |omega| c < v_y: the
    contact point slides up the wall.
    """
    sim = _pressed_on_wall(F_N_WALL)
    b, c = sim.system.bodies, sim.system.contacts
    m, inertia, mu = b.mass[0], b.inertia[0], c.wall_mu[0]
    F_T = 3.0 * load_ratio * mu * F_N_WALL
    sim.set_external_force(0, F_N_WALL, F_T)
    a_y, alpha = _accelerations(sim, 500, 1000)
    lever = b.radius[0] - 0.5 * (sim.state.x[0] + b.radius[0] - sim.system.box[1])
    a_slide = (F_T - mu * F_N_WALL) / m
    alpha_slide = -mu * F_N_WALL * lever / inertia
    print(f"\nwall slide F_T={F_T:.4g}: a_y {a_y:.5g} vs {a_slide:.5g}, alpha {alpha:.5g} vs "
          f"{alpha_slide:.5g}")  # fmt: skip
    assert a_y == approx(a_slide, rel=0.01)
    assert alpha == approx(alpha_slide, rel=0.01)
    assert sim.state.omega[0] < 0.0
    assert -sim.state.omega[0] * lever < 0.99 * sim.state.vy[0]
    assert sim.stats().sliding_contacts == 1


# ------------------------------------------------------------------------------------------------
# Disk pressed obliquely against a pinned grain
# ------------------------------------------------------------------------------------------------


def _pressed_on_pinned_grain(F: float, theta: float, n_steps: int = 400):
    """Grain 0 pushed against pinned grain 1 by a force at angle theta to the line of centres.

    The load co-rotates with the line of centres (updated every step): F_N = F cos(theta) along
    -n (into grain 1), F_T = F sin(theta) along -t, plus the centripetal m v^2 / d along -n so
    that the contact normal force stays F_N as grain 0 orbits grain 1 (without it N would drop
    by m v^2/(d F_N), up to ~30 % in the sliding cases). In that frame the mechanics is the same
    as for the wall: rolling a_t = F_T / (m + I/c^2), or sliding a_t = (F_T - mu F_N)/m.
    Returns (times, orbital speeds, spins, lever arm, sim).
    """
    cfg = no_basal()
    sim = dc.two_disks(cfg)
    b, st = sim.system.bodies, sim.state
    b.fixed[1] = 1
    m = b.mass[0]
    F_N, F_T = F * math.cos(theta), F * math.sin(theta)
    sim.set_external_force(0, F_N, 0.0)  # n = -x at the start: +x pushes into grain 1
    sim.run(1500)  # normal contact (e = 0.3, zeta = 0.4) settles in ~0.3 ms; 4.8 ms here

    def frame():
        dx, dy = st.x[0] - st.x[1], st.y[0] - st.y[1]
        d = math.hypot(dx, dy)
        n = np.array([dx, dy]) / d
        return n, np.array([-n[1], n[0]]), d

    times, speeds, spins = [], [], []
    for _ in range(n_steps):
        n, t, d = frame()
        f = -(F_N + m * (st.vx[0] ** 2 + st.vy[0] ** 2) / d) * n - F_T * t
        sim.set_external_force(0, f[0], f[1])
        sim.run(1)
        n, t, d = frame()
        times.append(sim.time)
        speeds.append(-(st.vx[0] * t[0] + st.vy[0] * t[1]))  # along -t, the push direction
        spins.append(st.omega[0])
    lever = b.radius[0] - 0.5 * (2.0 * b.radius[0] - d)
    return np.asarray(times), np.asarray(speeds), np.asarray(spins), lever, sim


@pytest.mark.parametrize("theta_deg", [60.0, 72.0])  # tan(theta) < 3 mu = 3.6 (74.5 deg)
def test_pinned_grain_oblique_stick(theta_deg):
    F_push = 0.004
    times, speeds, spins, lever, sim = _pressed_on_pinned_grain(F_push, math.radians(theta_deg))
    b = sim.system.bodies
    m, inertia = b.mass[0], b.inertia[0]
    F_T = F_push * math.sin(math.radians(theta_deg))
    a_roll = F_T / (m + inertia / lever**2)
    # tangential transient: zeta ~ 0.6, omega_t ~ 1.3e4 rad/s, e-folding ~40 steps; fit after 200
    sel = slice(200, None)
    a_t = np.polyfit(times[sel], speeds[sel], 1)[0]
    alpha = np.polyfit(times[sel], spins[sel], 1)[0]
    print(f"\npinned stick {theta_deg} deg: a_t {a_t:.5g} vs {a_roll:.5g}")
    assert a_t == approx(a_roll, rel=0.01)
    assert alpha == approx(-a_roll / lever, rel=0.01)
    # rolling about the pinned grain: the contact point is at rest, omega = -v / c
    assert spins[-1] < 0.0
    assert spins[-1] == approx(-speeds[-1] / lever, rel=1e-4)
    assert sim.stats().sliding_contacts == 0


@pytest.mark.parametrize("theta_deg", [77.0, 85.0])  # tan(theta) > 3.6
def test_pinned_grain_oblique_slide(theta_deg):
    F_push = 0.004
    times, speeds, spins, lever, sim = _pressed_on_pinned_grain(F_push, math.radians(theta_deg))
    b, c = sim.system.bodies, sim.system.contacts
    m, inertia, mu = b.mass[0], b.inertia[0], c.pair_mu[0, 0]
    F_N = F_push * math.cos(math.radians(theta_deg))
    F_T = F_push * math.sin(math.radians(theta_deg))
    sel = slice(200, None)
    a_t = np.polyfit(times[sel], speeds[sel], 1)[0]
    alpha = np.polyfit(times[sel], spins[sel], 1)[0]
    a_slide, alpha_slide = (F_T - mu * F_N) / m, -mu * F_N * lever / inertia
    print(f"\npinned slide {theta_deg} deg: a_t {a_t:.5g} vs {a_slide:.5g}, alpha {alpha:.5g} vs "
          f"{alpha_slide:.5g}")  # fmt: skip
    assert a_t == approx(a_slide, rel=0.01)
    assert alpha == approx(alpha_slide, rel=0.01)
    assert spins[-1] < 0.0 and -spins[-1] * lever < 0.99 * speeds[-1]
    assert sim.stats().sliding_contacts == 1


# ------------------------------------------------------------------------------------------------
# Oblique two-disk collision: spin signs
# ------------------------------------------------------------------------------------------------


def _oblique(offset_y: float) -> dc.Simulation:
    sep = math.sqrt((2.0 * R) ** 2 - offset_y**2)  # just touching, line of centres tilted
    sim = dc.two_disks(no_basal(), separation=sep, velocity_1=(0.1, 0.0), offset_y=offset_y)
    return sim


def test_oblique_collision_spins_oppose_sliding():
    """Grain 1 (index 0, left) moving +x hits grain 2 (index 1) at rest, offset_y above the axis.

    Contact at grain 1's upper right, at angle a = asin(offset/2R) above +x. Grain 1's contact
    point slides relative to grain 2 down-right along the tangent ((+x) . (-sin a, cos a) < 0),
    so friction on grain 1 points up-left along the tangent, i.e. counterclockwise about its
    centre: omega_1 > 0. Grain 2 gets the opposite force at its lower left, down-right, which is
    also counterclockwise: omega_2 > 0. Both spins reduce the slip u_t = v.t - (c_1 w_1 + c_2 w_2)
    (frictional "anti-gear" coupling); equal disks get equal spins (equal torques c F_t).
    Mirroring offset_y mirrors everything: spins flip sign exactly.
    """
    up, down = _oblique(1e-3), _oblique(-1e-3)
    st = up.state
    n0 = np.array([st.x[0] - st.x[1], st.y[0] - st.y[1]]) / (2.0 * R)
    t0 = np.array([-n0[1], n0[0]])
    u_before = (st.vx[0] - st.vx[1]) * t0[0] + (st.vy[0] - st.vy[1]) * t0[1]
    b = up.system.bodies
    up.run(400)
    down.run(400)
    assert up.stats().contacts == 0  # separated
    assert st.omega[0] > 0.0 and st.omega[1] > 0.0
    assert st.omega[0] == approx(st.omega[1], rel=1e-12)
    np.testing.assert_array_equal(down.state.omega, -st.omega)
    np.testing.assert_array_equal(down.state.vy, -st.vy)
    # the spins took out most of the slip at the contact (same sign, much smaller)
    u_after = (st.vx[0] - st.vx[1]) * t0[0] + (st.vy[0] - st.vy[1]) * t0[1]
    u_after -= R * (st.omega[0] + st.omega[1])
    assert u_before > 0.0 and 0.0 < u_after < 0.1 * u_before
    # angular momentum about the origin (zero initially: grain 1 moves along its own line)
    terms = np.concatenate([b.mass * (st.x * st.vy - st.y * st.vx), b.inertia * st.omega])
    assert abs(terms.sum()) <= 1e-12 * np.abs(terms).sum()
    assert np.abs(b.inertia * st.omega).sum() > 0.01 * np.abs(terms).sum()
    E = up.energy()
    assert E.dissipated_tangential_damping > 0.0
    assert abs(E.relative_balance_error) < 1e-3
