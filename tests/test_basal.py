"""Basal (plate) friction, docs/model.md §4: sliding, stopping, static hold, breaking loose, spin.

Single disks on the plate (no walls, no neighbours), N = m g with g = 9.81. The references are
the Coulomb-friction kinematics, and where the time discretisation matters, the exact sum of the
semi-implicit Euler steps (v_{k+1} = v_k - a dt, x_{k+1} = x_k + v_{k+1} dt), both computed here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import dem_core as dc

G = 9.81
V_THRESHOLD = 5e-4  # v'
DT = 3.2e-6


def approx(expected, rel=1e-12, abs=0.0):
    """pytest.approx without its default abs = 1e-12 (distances here are ~1e-4 m, energies
    ~1e-7 J: the default would hide relative errors of 1e-8 and more)."""
    return pytest.approx(expected, rel=rel, abs=abs)


KINDS = [pytest.param(dc.GRAIN, 0.4, id="grain"), pytest.param(dc.INTRUDER, 0.7, id="intruder")]


def _discrete_stop(v0: float, a: float, dt: float) -> tuple[int, float]:
    """Steps K of sliding and distance of the scheme: v_k = v0 - k a dt, sliding while
    v_k > v'; distance = sum_{k=1..K} v_k dt = dt (K v0 - a dt K (K+1)/2)."""
    K = math.ceil((v0 - V_THRESHOLD) / (a * dt))
    # guard: the hold decision at step K must not hinge on round-off
    assert abs(v0 - K * a * dt - V_THRESHOLD) > 1e-9 * v0
    return K, dt * (K * v0 - a * dt * K * (K + 1) / 2.0)


@pytest.mark.parametrize(("kind", "mu_d"), KINDS)
@pytest.mark.parametrize(("v0", "angle_deg"), [(0.1, 0.0), (0.05, 30.0)])
def test_sliding_disk_stops(kind, mu_d, v0, angle_deg):
    """A disk launched at v0 decelerates at mu_d g along -v and stops after ~v0^2 / (2 mu_d g).

    It is held once |v| <= v' (v' = 5e-4 m/s), so the continuous-time stop distance lies in
    [(v0^2 - v'^2) / (2 mu_d g), v0^2 / (2 mu_d g)]. The scheme moves each step with the
    post-step velocity, which lags the mean velocity by a dt / 2: the distance is short by
    dt (v0 - v_stop) / 2 <= v0 dt / 2 (1.6e-7 m at 0.1 m/s, ~1e-4 relative), so the lower bound
    gets that allowance. Measured relative errors d / (v0^2 / 2 mu_d g) - 1: grain -1.5e-4
    (0.1 m/s), -3.4e-4 (0.05 m/s); intruder -2.4e-4, -5.3e-4. The exact discrete sum is checked
    to 1e-9.
    """
    cfg = dc.load_config("paper")
    a = math.radians(angle_deg)
    sim = dc.disk_on_plate(cfg, kind=kind, velocity=(v0 * math.cos(a), v0 * math.sin(a)))
    b, st = sim.system.bodies, sim.state
    assert b.basal_dynamic[0] == mu_d
    E0 = sim.energy().kinetic
    decel = mu_d * G
    K, d_discrete = _discrete_stop(v0, decel, DT)

    sim.run(K - 1)  # still sliding after K - 1 steps: speed v0 - (K-1) a dt > v'
    assert st.held[0] == 0
    assert math.hypot(st.vx[0], st.vy[0]) == approx(v0 - (K - 1) * decel * DT, rel=1e-9)
    sim.run(2)  # step K still moves (v_K <= v' is reached by it), step K + 1 holds
    assert st.held[0] == 1 and st.vx[0] == 0.0 and st.vy[0] == 0.0

    d = math.hypot(st.x[0], st.y[0])
    d_max = v0**2 / (2.0 * decel)
    d_min = (v0**2 - V_THRESHOLD**2) / (2.0 * decel) - 0.5 * v0 * DT
    print(f"\nkind {kind} v0 {v0} at {angle_deg} deg: d = {d:.7e} m, continuous "
          f"{d_max:.7e} m, rel {d / d_max - 1:+.2e}")  # fmt: skip
    assert d_min <= d <= d_max
    assert d == approx(d_discrete, rel=1e-9)
    assert math.atan2(st.y[0], st.x[0]) == approx(a, abs=1e-12)  # straight line along v0

    # held for good: positions bitwise frozen, flag set
    x_stop, y_stop = st.x.copy(), st.y.copy()
    sim.run(20_000)
    assert st.held[0] == 1
    np.testing.assert_array_equal(st.x, x_stop)
    np.testing.assert_array_equal(st.y, y_stop)
    # all the kinetic energy went to basal friction
    E = sim.energy()
    assert E.dissipated_basal == approx(E0, rel=1e-9)
    assert E.kinetic == 0.0
    assert abs(E.relative_balance_error) < 1e-9


@pytest.mark.parametrize(("kind", "mu_d"), KINDS)
def test_static_friction_holds_a_pushed_disk(kind, mu_d):
    """|F| <= mu_s m g: static friction cancels the push exactly; nothing moves for 1e4 steps.

    For grains mu_s = 0.7 > mu_d = 0.4: a push between mu_d m g and mu_s m g must not start it.
    """
    cfg = dc.load_config("paper")
    sim = dc.disk_on_plate(cfg, kind=kind)
    b, st = sim.system.bodies, sim.state
    mu_s, m = b.basal_static[0], b.mass[0]
    assert mu_s == 0.7
    fractions = [0.999] if kind == dc.INTRUDER else [0.62, 0.999]  # 0.62 * 0.7 = 0.434 > 0.4
    for k, frac in enumerate(fractions):
        ang = 0.3 + 1.7 * k
        F = frac * mu_s * m * G
        sim.set_external_force(0, F * math.cos(ang), F * math.sin(ang))
        sim.run(10_000)
        assert st.held[0] == 1
        assert st.x[0] == 0.0 and st.y[0] == 0.0  # bitwise: never moved from the origin
        assert st.vx[0] == 0.0 and st.vy[0] == 0.0
    E = sim.energy()
    assert E.drive_work == 0.0 and E.dissipated_basal == 0.0


@pytest.mark.parametrize(("kind", "mu_d"), KINDS)
@pytest.mark.parametrize("excess", [1.05, 2.0])
def test_breaking_loose_accelerates_at_F_minus_dynamic_friction(kind, mu_d, excess):
    """|F| > mu_s m g: the disk breaks loose and accelerates at (|F| - mu_d m g)/m along F.

    Friction first acts along -F (at rest, the break-loose branch) and then along -v (sliding),
    which is the same direction: the acceleration is constant, v_N = N a dt exactly up to
    round-off (rel 1e-6 allows ~1e-10 per step). For grains, just above the threshold
    (excess 1.05) a = (0.735 - 0.4) g: the static-dynamic jump is visible.
    """
    cfg = dc.load_config("paper")
    sim = dc.disk_on_plate(cfg, kind=kind)
    b, st = sim.system.bodies, sim.state
    m, mu_s = b.mass[0], b.basal_static[0]
    F = excess * mu_s * m * G
    ang = math.radians(-35.0)
    sim.set_external_force(0, F * math.cos(ang), F * math.sin(ang))
    n = 2000
    sim.run(n)
    a = (F - mu_d * m * G) / m
    assert math.hypot(st.vx[0], st.vy[0]) == approx(n * a * DT, rel=1e-6)
    assert math.atan2(st.vy[0], st.vx[0]) == approx(ang, abs=1e-9)
    assert st.held[0] == 0
    # the work of F goes into kinetic energy plus basal friction: F d = 1/2 m v^2 + mu_d m g d
    E = sim.energy()
    assert E.drive_work == approx(E.kinetic + E.dissipated_basal, rel=1e-9)
    # friction work mu_d m g x (path length): the ledger books it with the mid-step speeds
    # (v_k + v_{k+1})/2, whose sum is d - v_N dt / 2 (d = sum v_{k+1} dt is how far it moved);
    # the continuous-time mu_d m g d differs by 1/(2N) = 2.5e-4 here.
    d = math.hypot(st.x[0], st.y[0])
    v_n = math.hypot(st.vx[0], st.vy[0])
    assert E.dissipated_basal == approx(mu_d * m * G * (d - 0.5 * v_n * DT), rel=1e-9)
    assert E.dissipated_basal == approx(mu_d * m * G * d, rel=1e-3)


def test_held_disk_keeps_its_spin():
    """spin_torque off (the paper): the plate exerts no torque, a disk held at rest keeps spinning
    (documented choice, docs/model.md §4): omega bitwise unchanged, translation frozen."""
    cfg = dc.load_config("paper")
    assert cfg.basal_friction.spin_torque is False
    sim = dc.disk_on_plate(cfg)
    st = sim.state
    st.omega[0] = 37.5
    sim.run(5000)
    assert st.held[0] == 1 and st.x[0] == 0.0 and st.y[0] == 0.0
    assert st.omega[0] == 37.5
    E = sim.energy()
    assert E.kinetic_rotational == approx(0.5 * sim.system.bodies.inertia[0] * 37.5**2)
    assert E.dissipated_basal == 0.0


@pytest.mark.parametrize(("kind", "mu_d"), KINDS)
def test_spin_torque_decelerates_and_stops_the_spin(kind, mu_d):
    """spin_torque on: the Coulomb torque of a uniformly loaded flat disk, (2/3) mu_d N r, gives
    alpha = (2/3) mu_d m g r / I = (4/3) mu_d g / r; the spin is held once the rim speed |w| r
    drops to v'. Energy: all of I w0^2 / 2 goes to basal friction.
    """
    cfg = dc.load_config("paper", overrides={"basal_friction": {"spin_torque": True}})
    sim = dc.disk_on_plate(cfg, kind=kind)
    b, st = sim.system.bodies, sim.state
    r, m, inertia = b.radius[0], b.mass[0], b.inertia[0]
    w0 = 0.1 / r  # rim speed 0.1 m/s
    st.omega[0] = -w0  # clockwise: the torque must act counterclockwise
    sim.reset_ledger()
    alpha = (2.0 / 3.0) * mu_d * m * G * r / inertia
    assert alpha == approx(4.0 / 3.0 * mu_d * G / r, rel=1e-12)
    n = 1000
    sim.run(n)
    assert st.omega[0] == approx(-w0 + n * alpha * DT, rel=1e-9)
    # stop: first step at which |w| r <= v' -> held on the next step
    K = math.ceil((w0 * r - V_THRESHOLD) / (alpha * r * DT))
    sim.run(K - n)
    assert st.omega[0] < 0.0 and abs(st.omega[0]) * r <= V_THRESHOLD
    sim.run(1)
    assert st.omega[0] == 0.0
    sim.run(5000)
    assert st.omega[0] == 0.0 and st.x[0] == 0.0  # stays stopped; never translated
    E = sim.energy()
    assert E.dissipated_basal == approx(0.5 * inertia * w0**2, rel=1e-9)


def test_zero_gravity_still_stops_slow_free_bodies():
    """Characterisation (questionable, see report): gravity = 0 makes N = 0, so every basal
    *force* vanishes, but the hold rule (|v| <= v' and |F| <= mu_s N = 0) still fires for a body
    with zero net force: a free disk coasting at 1e-4 m/s is stopped dead in one step and its
    kinetic energy booked as basal dissipation. Faster bodies coast freely."""
    cfg = dc.load_config("paper", overrides={"basal_friction": {"gravity": 0.0}})
    slow = dc.disk_on_plate(cfg, velocity=(1e-4, 0.0))
    fast = dc.disk_on_plate(cfg, velocity=(1e-3, 0.0))
    slow.run(1)
    fast.run(1000)
    assert slow.state.vx[0] == 0.0 and slow.state.held[0] == 1
    assert slow.energy().dissipated_basal > 0.0
    assert fast.state.vx[0] == 1e-3 and fast.state.x[0] == approx(1000 * 1e-3 * DT, rel=1e-12)
