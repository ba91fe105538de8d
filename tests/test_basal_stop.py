"""The paper's basal rule as written (``basal_friction.rule: stop``), against analysis.

docs/model.md, "Basal friction": under ``stop`` a body slower than v' is stopped at every step
whatever its load (its kinetic energy is basal dissipation), the static force -mu_s N u/|u| acts
along its pre-stop velocity u, and the usual update follows. A lone disk under a constant push
F > mu_s N released from rest therefore moves, from its second step on, with

    v = (F - mu_s N) dt / m            (``stop``: the half-step velocity is zeroed)
    v = (F - mu_s N) dt / (2 m)        (``stop_end_of_step``: the full-step velocity is zeroed)

each step: a creep whose speed is proportional to dt, as long as the stop's test velocity
(F - mu_s N) dt / m stays <= v'. It breaks loose above F = m v'/dt (+ mu_s N once creeping).
Under ``coulomb`` none of this depends on dt.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import dem_core as dc

G = 9.81
V_THRESHOLD = 5e-4
DT = 3.2e-6
STOPS = [pytest.param("stop", 1.0, id="stop"), pytest.param("stop_end_of_step", 0.5, id="end")]


def _disk(rule: str, kind: int = dc.INTRUDER, dt: float = DT, velocity=(0.0, 0.0)):
    cfg = dc.load_config(
        "paper", overrides={"basal_friction": {"rule": rule}, "time_step": dt}
    )
    return dc.disk_on_plate(cfg, kind=kind, velocity=velocity)


def _push(sim, F: float, angle: float) -> None:
    sim.set_external_force(0, F * math.cos(angle), F * math.sin(angle))


@pytest.mark.parametrize(("rule", "factor"), STOPS)
@pytest.mark.parametrize("kind", [dc.INTRUDER, dc.GRAIN], ids=["intruder", "grain"])
def test_creep_speed_is_the_step_kick(rule, factor, kind):
    """Below the break-loose force the disk creeps at factor (F - mu_s N) dt / m, to round-off.

    The intruder at the paper's F0 = 0.8 N: (0.8 - 0.0388) x 3.2e-6 / 5.646e-3 = 4.31e-4 m/s
    under ``stop`` (below v' = 5e-4 m/s), half that under ``stop_end_of_step``.
    """
    sim = _disk(rule, kind)
    m, mu_s = sim.system.bodies.mass[0], sim.system.bodies.basal_static[0]
    N = m * G
    F = 0.8 if kind == dc.INTRUDER else 0.9 * (m * V_THRESHOLD / DT)
    angle = math.radians(25.0)
    _push(sim, F, angle)
    creep = factor * (F - mu_s * N) * DT / m
    assert (F - mu_s * N) * DT / m < V_THRESHOLD  # the stop's test velocity stays below v'
    sim.run(2)  # step 1 from rest (no friction: u = 0), step 2 reaches the steady creep
    x2, y2 = sim.state.x[0], sim.state.y[0]
    n = 5000
    sim.run(n)
    st = sim.state
    speed = math.hypot(st.x[0] - x2, st.y[0] - y2) / (n * DT)
    print(f"\n{rule} kind {kind}: F = {F:.4g} N, creep {speed:.6e} m/s, predicted {creep:.6e}")
    assert speed == pytest.approx(creep, rel=1e-9, abs=0.0)
    assert math.atan2(st.y[0] - y2, st.x[0] - x2) == pytest.approx(angle, abs=1e-9)
    assert math.hypot(st.vx[0], st.vy[0]) == pytest.approx(creep, rel=1e-9, abs=0.0)
    assert st.held[0] == 1  # stopped at every step
    # the ledger stays exact: the push's work = kinetic energy + basal dissipation (incl. stops)
    E = sim.energy()
    assert E.drive_work > 0.0
    assert abs(E.drive_work - E.kinetic - E.dissipated_basal) <= 1e-9 * E.drive_work


@pytest.mark.parametrize(("rule", "factor"), STOPS)
def test_halving_dt_halves_the_creep(rule, factor):
    """The creep is a numerical effect: at dt/2 the same push gives exactly half the speed."""
    speeds = []
    for dt in (DT, 0.5 * DT):
        sim = _disk(rule, dt=dt)
        _push(sim, 0.8, 0.0)
        sim.run(2)
        x2 = sim.state.x[0]
        n = int(round(0.01 / dt))  # 10 ms of physical time at either step
        sim.run(n)
        speeds.append((sim.state.x[0] - x2) / (n * dt))
    print(f"\n{rule}: creep {speeds[0]:.6e} m/s at dt, {speeds[1]:.6e} at dt/2")
    assert speeds[1] / speeds[0] == pytest.approx(0.5, rel=1e-9)


@pytest.mark.parametrize(("rule", "factor"), STOPS)
def test_breaks_loose_above_m_vprime_over_dt(rule, factor):
    """Released from rest, the intruder creeps at F < m v'/dt and slides at F > m v'/dt.

    m v'/dt = 5.646e-3 x 5e-4 / 3.2e-6 = 0.882 N for the paper's intruder (between the paper's
    two forces 0.8 and 1.5 N). Sliding, it accelerates at (F - mu_d N)/m (dynamic friction).
    """
    sim0 = _disk(rule)
    m, mu_d = sim0.system.bodies.mass[0], sim0.system.bodies.basal_dynamic[0]
    F_star = m * V_THRESHOLD / DT
    assert F_star == pytest.approx(0.882, rel=2e-3)
    n = 2000
    slow = _disk(rule)
    _push(slow, 0.97 * F_star, 0.0)
    slow.run(n)
    assert slow.state.vx[0] < V_THRESHOLD
    assert slow.state.held[0] == 1
    fast = _disk(rule)
    _push(fast, 1.03 * F_star, 0.0)
    fast.run(1)
    v1 = fast.state.vx[0]
    fast.run(n - 1)
    assert fast.state.held[0] == 0
    a = (1.03 * F_star - mu_d * m * G) / m
    assert fast.state.vx[0] - v1 == pytest.approx((n - 1) * a * DT, rel=1e-6)


@pytest.mark.parametrize(("rule", "factor"), STOPS)
def test_moving_body_under_the_threshold_force_keeps_sliding(rule, factor):
    """The initial state decides: a body already faster than v' feels only mu_d N and never
    returns to the creep while F > mu_d N, although the same push creeps from rest."""
    sim = _disk(rule, velocity=(2.0 * V_THRESHOLD, 0.0))
    m, mu_d = sim.system.bodies.mass[0], sim.system.bodies.basal_dynamic[0]
    F = 0.8
    _push(sim, F, 0.0)
    n = 2000
    sim.run(n)
    assert sim.state.held[0] == 0
    a = (F - mu_d * m * G) / m
    assert sim.state.vx[0] == pytest.approx(2.0 * V_THRESHOLD + n * a * DT, rel=1e-6)


@pytest.mark.parametrize(("rule", "factor"), STOPS)
def test_sliding_disk_is_stopped_below_vprime(rule, factor):
    """An unloaded disk decelerates at mu_d g and is stopped once slower than v'.

    As written, the static force -mu_s N u/|u| acts after the stop too: it kicks the stopped disk
    back by mu_s g dt (x factor), the next step stops it and kicks it forward again. The disk
    then jitters in place by at most mu_s g dt^2 with no net motion; each stop's kinetic energy
    is basal dissipation, so the ledger still closes.
    """
    v0 = 0.02
    sim = _disk(rule, kind=dc.GRAIN, velocity=(v0, 0.0))
    mu_s = sim.system.bodies.basal_static[0]
    E0 = sim.energy().kinetic
    sim.run(int(v0 / (0.4 * G * DT)) + 10)
    st = sim.state
    x_stop = st.x[0]
    assert x_stop == pytest.approx(v0**2 / (2 * 0.4 * G), rel=2e-3)
    xs = []
    for _ in range(500):
        sim.run(1)
        xs.append(st.x[0])
        assert st.held[0] == 1
        assert abs(st.vx[0]) <= factor * mu_s * G * DT * (1 + 1e-9)
    assert max(abs(x - x_stop) for x in xs) <= mu_s * G * DT**2 * (1 + 1e-9)
    assert xs[-1] == pytest.approx(x_stop, rel=0.0, abs=1e-15)  # no net motion
    E = sim.energy()
    assert abs(E.drive_work) == 0.0
    assert E.dissipated_basal == pytest.approx(E0 - E.kinetic, rel=1e-9)


def test_coulomb_does_not_depend_on_dt():
    """Under ``coulomb`` the stopping distance and the hold threshold are the same at dt, dt/2."""
    v0 = 0.05
    distances = []
    for dt in (DT, 0.5 * DT):
        sim = _disk("coulomb", kind=dc.GRAIN, dt=dt, velocity=(v0, 0.0))
        sim.run(int(v0 / (0.4 * G * dt)) + 10)
        distances.append(sim.state.x[0])
        for frac, held in ((0.999, True), (1.001, False)):
            push = _disk("coulomb", kind=dc.GRAIN, dt=dt)
            m, mu_s = push.system.bodies.mass[0], push.system.bodies.basal_static[0]
            _push(push, frac * mu_s * m * G, 0.4)
            push.run(1000)
            assert bool(push.state.held[0]) is held
            assert bool(push.state.x[0] == 0.0) is held
    d_cont = v0**2 / (2 * 0.4 * G)
    print(f"\ncoulomb stop distance {distances[0]:.8e} (dt), {distances[1]:.8e} (dt/2) m")
    # both within the scheme's O(v0 dt) lag of the continuous v0^2/(2 mu_d g); they differ by it
    for d in distances:
        assert abs(d / d_cont - 1.0) < 5e-4
    assert abs(distances[1] - distances[0]) < v0 * DT


def test_rule_is_validated_and_stored():
    with pytest.raises(dc.ConfigError, match=r"basal_friction\.rule.*'coulomb', 'stop'"):
        dc.load_config("paper", overrides={"basal_friction": {"rule": "sticky"}})
    cfg = dc.load_config("paper")
    assert cfg.basal_friction.rule == "coulomb"  # the default does not depend on dt
    sim = _disk("stop")
    assert sim.system.basal_rule == "stop"
    sim.system.basal_rule = "nope"
    with pytest.raises(dc.ConfigError, match=r"system\.basal_rule"):
        sim.run(1)


@pytest.mark.parametrize("bad", ["bogus", "Stop", 1, ["stop"]])
def test_a_bad_rule_is_named_by_the_setter_and_by_a_run(bad):
    """The setter checks its input; a run maps the System's rule names to the kernel's indices
    (checked where they were set), and one written by hand since then gets the same error."""
    sim = _disk("stop")
    accepted = r".*'coulomb', 'stop', 'stop_end_of_step', 'coulomb_before_drive'"
    with pytest.raises(dc.ConfigError, match=r"^basal_rule" + accepted):
        sim.set_basal_rule(bad)
    with pytest.raises(dc.ConfigError, match=r"^intruder_basal_rule" + accepted):
        sim.set_basal_rule("stop", bad)
    assert sim.system.basal_rule == "stop"  # a refused rule is not set
    sim.system.intruder_basal_rule = bad
    with pytest.raises(dc.ConfigError, match=r"^system\.intruder_basal_rule" + accepted):
        sim.run(1)


@pytest.mark.parametrize("rule", ["coulomb", "stop", "stop_end_of_step", "coulomb_before_drive"])
def test_energy_ledger_closes_under_stop_in_a_driven_packing(make_packing, rule):
    """Drive work = delta(kinetic + elastic) + all dissipation, with the stops booked as basal.

    Under ``stop`` the packing's stored elastic energy creeps away (nothing holds it) while the
    intruder barely moves, so the residual is compared with the energy turned over (dissipation),
    not the small drive work. A stop booked with the mean instead of the displacement velocity
    leaves a residual of ~1e-2 of it (measured 1.1e-6 J of 6.9e-5 J); booked as F . dx, <= 7e-4.
    """
    sim = make_packing(0.807, seed=5, protocol="settled")
    sim.system.basal_rule = rule
    sim.set_drive(F0=0.8, omega=125.0, phase=0.0)
    sim.reset_ledger()
    m0 = sim.mechanical_energy()
    sim.run(6000)
    e = sim.energy()
    dissipated = (
        e.dissipated_basal + e.dissipated_normal_damping + e.dissipated_tangential_damping
        + e.dissipated_coulomb_slip
    )  # fmt: skip
    residual = e.drive_work - (sim.mechanical_energy() - m0) - dissipated
    print(f"\n{rule}: drive work {e.drive_work:.4e} J, dissipated {dissipated:.4e} J, "
          f"residual {residual:.2e} J, held {sim.stats().held_bodies}")  # fmt: skip
    assert e.drive_work > 1e-7
    assert dissipated > 1e-6
    if rule in ("stop", "stop_end_of_step"):
        assert sim.stats().held_bodies > 0.9 * sim.system.n  # nearly every body is stopped
    assert abs(residual) < 2e-3 * dissipated
    assert np.isfinite(sim.state.x).all()
