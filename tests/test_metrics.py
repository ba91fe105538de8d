"""Sweep metrics on synthetic trajectories with known answers, the policies, and omega_0."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.sweeps import metrics as M
from agents.sweeps.policies import (
    AfterJamPolicy,
    ConstantAnglePolicy,
    SinusoidPolicy,
    drive_angle,
    make_policy,
)
from dem_core.configuration.system import INTRUDER
from dem_core.engine.builders import disk_on_plate
from dem_core.measurement.minimum_model import herman_contact_stiffness, natural_frequency, omega_0
from tests.oracles import resultant_force, stop_index


# ------------------------------------------------------------------------------ displacement
def test_straight_line_net_equals_path() -> None:
    t = np.linspace(0.0, 2.0, 201)
    x, y = -0.1 + 0.03 * t, 0.04 * t  # 0.05 m/s along (3, 4)/5
    net, path = M.displacement(x, y)
    assert net == pytest.approx(0.1)
    assert path == pytest.approx(0.1)
    assert M.mean_velocity(net, t[-1] - t[0]) == pytest.approx(0.05)


def test_closed_square_has_zero_net_and_known_path() -> None:
    x = np.array([0.0, 1.0, 1.0, 0.0, 0.0])
    y = np.array([0.0, 0.0, 1.0, 1.0, 0.0])
    assert M.displacement(x, y) == pytest.approx((0.0, 4.0))


def test_zigzag_path_exceeds_net() -> None:
    # Sideways oscillation +-a while advancing L in n half-periods: path = n * hypot(L/n, 2a).
    n, L, a = 10, 0.08, 0.002
    x = np.linspace(0.0, L, n + 1)
    y = a * (-1.0) ** np.arange(n + 1)
    net, path = M.displacement(x, y)
    assert net == pytest.approx(L)
    assert path == pytest.approx(n * math.hypot(L / n, 2 * a))


def test_mean_velocity_without_duration_is_nan() -> None:
    assert math.isnan(M.mean_velocity(0.1, 0.0))


# ------------------------------------------------------------------------------ averages, powers
def test_time_average_linear_and_periodic() -> None:
    t = np.linspace(1.0, 3.0, 101)
    assert M.time_average(t, 2.0 * t) == pytest.approx(4.0)
    w = 2 * np.pi * 5.0
    t = np.linspace(0.0, 1.0, 10_001)  # five whole periods
    assert M.time_average(t, np.sin(w * t)) == pytest.approx(0.0, abs=1e-9)
    assert M.time_average(t, np.abs(np.cos(w * t))) == pytest.approx(2 / np.pi, rel=1e-6)
    assert M.time_average([0.0], [7.0]) == 7.0


def test_powers_of_the_paper_drive_at_constant_velocity() -> None:
    # u = (v0, 0) under F_h = |F0 cos wt| i + F0 sin wt j: <F_h . u> = F0 v0 <|cos|> = 2 F0 v0 / pi.
    F0, w, v0 = 0.8, 125.0, 0.01
    t = np.linspace(0.0, 2 * np.pi / w * 20, 40_001)
    fhx, fhy = np.abs(F0 * np.cos(w * t)), F0 * np.sin(w * t)
    vx, vy = np.full_like(t, v0), np.zeros_like(t)
    # Steady motion: the resisting forces balance the drive, F_res = 0.
    p = M.powers(t, vx, vy, fhx, fhy, np.zeros_like(t), np.zeros_like(t))
    assert p["W_applied"] == pytest.approx(2 * F0 * v0 / np.pi, rel=1e-6)
    assert p["W_res"] == 0.0
    assert p["W_diss"] == pytest.approx(-p["W_applied"])


def test_powers_accelerating_body() -> None:
    # A free body (no resistance) under a constant force: W_res = W_applied = F v, W_diss = 0;
    # <W_res> over [0, T] is the kinetic energy gained / T.
    m, F, T = 0.005, 0.2, 0.1
    t = np.linspace(0.0, T, 1001)
    v = F / m * t
    f = np.full_like(t, F)
    z = np.zeros_like(t)
    p = M.powers(t, v, z, f, z, f, z)
    assert p["W_res"] == pytest.approx(0.5 * m * v[-1] ** 2 / T, rel=1e-9)
    assert p["W_diss"] == pytest.approx(0.0, abs=1e-12)


def test_drag_is_the_time_average_of_the_longitudinal_contact_force() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    fcx = -0.5 + 0.1 * np.sin(2 * np.pi * 3 * t)
    assert M.drag(t, fcx) == pytest.approx(-0.5, abs=1e-6)


# ------------------------------------------------------------------------------ basal friction
BASAL = dict(mass=0.005, gravity=9.81, mu_s=0.7, mu_d=0.7, speed_threshold=5e-4)


def test_basal_force_sliding_opposes_velocity() -> None:
    bx, by, held = M.basal_force(0.3, 0.0, 0.0, 0.01, **BASAL)
    N = BASAL["mass"] * BASAL["gravity"]
    assert (bx, by) == pytest.approx((0.0, -0.7 * N))
    assert not held


def test_basal_force_holds_a_slow_body_under_a_small_load() -> None:
    bx, by, held = M.basal_force(0.01, -0.02, 0.0, 1e-4, **BASAL)
    assert held
    assert (bx, by) == pytest.approx((-0.01, 0.02))
    fx, fy = resultant_force(0.01, 0.0, 0.0, -0.02, 0.0, 0.0, **BASAL)
    assert (fx, fy) == pytest.approx((0.0, 0.0))


def test_basal_force_breaking_loose_opposes_the_load() -> None:
    N = BASAL["mass"] * BASAL["gravity"]
    bx, by, held = M.basal_force(0.0, 0.8, 0.0, 0.0, **BASAL)
    assert not held
    assert (bx, by) == pytest.approx((0.0, -0.7 * N))
    fx, fy = resultant_force(0.0, 0.8, 0.0, 0.0, 0.0, 0.0, **BASAL)
    assert (fx, fy) == pytest.approx((0.0, 0.8 - 0.7 * N))


# ------------------------------------------------------------------------------ histogram
def test_speed_histogram_counts_every_sample() -> None:
    v = np.array([0.0, 0.1, 0.1, 0.2, 0.35, 0.4])
    counts, edges = M.speed_histogram(v, bins=4)
    assert edges == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert counts.tolist() == [1, 2, 1, 2]
    assert counts.sum() == v.size
    assert M.speed(np.array([3.0]), np.array([4.0])) == pytest.approx([5.0])


# ------------------------------------------------------------------------------ stop rule
def test_jam_declared_one_window_after_the_last_progress() -> None:
    t = np.arange(0.0, 2.0, 0.001)
    x = np.where(t < 0.5, 0.01 * t, 0.005)  # moves, then stops at t = 0.5
    k, outcome = stop_index(t, x, target_x=1.0, window=0.2, min_progress=1e-4)
    assert outcome == M.JAMMED
    # the last anchor is the last sample that advanced 1e-4 m past the previous one (t <= 0.5)
    assert 0.69 <= t[k] <= 0.70 + 1e-9


def test_slow_steady_progress_is_not_a_jam() -> None:
    t = np.arange(0.0, 5.0, 0.01)
    x = 1e-4 * t  # 1e-4 m/s: 1e-4 m per second
    k, outcome = stop_index(t, x, target_x=1.0, window=1.5, min_progress=1e-4, time_cap=4.0)
    assert outcome == M.TIME_CAP
    assert t[k] == pytest.approx(4.0)


def test_target_reached_at_the_first_crossing() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    x = -0.04 + 0.1 * t
    k, outcome = stop_index(t, x, target_x=0.04, window=0.1, min_progress=1e-5)
    assert outcome == M.REACHED
    assert t[k] == pytest.approx(0.8)
    assert M.reached_target(0.0, -0.2, -0.1) and not M.reached_target(0.0, -0.05, -0.1)


def test_backward_motion_is_no_progress() -> None:
    t = np.arange(0.0, 1.0, 0.01)
    x = -0.001 * t  # moving away from the target
    _, outcome = stop_index(t, x, target_x=0.04, window=0.3, min_progress=1e-5)
    assert outcome == M.JAMMED


def test_run_metrics_on_a_synthetic_run() -> None:
    t = np.linspace(0.0, 0.5, 501)
    x, y = -0.04 + 0.02 * t, 0.001 * np.sin(40 * t)
    vx, vy = np.full_like(t, 0.02), 0.04 * np.cos(40 * t)
    fhx, fhy = np.full_like(t, 0.8), np.zeros_like(t)
    fcx, fcy = np.full_like(t, -0.75), np.zeros_like(t)
    frx, fry = fhx + fcx - 0.05, fhy + fcy
    m = M.run_metrics(t, x, y, vx, vy, fhx, fhy, fcx, fcy, frx, fry)
    assert m["delta_t"] == pytest.approx(0.5)
    assert m["delta_x"] == pytest.approx(0.01)
    assert m["mean_velocity"] == pytest.approx(m["delta_s"] / 0.5)
    assert m["delta_s_path"] > m["delta_s"]
    assert m["drag_x"] == pytest.approx(-0.75)
    assert m["W_applied"] == pytest.approx(0.8 * 0.02)
    assert m["W_res"] == pytest.approx(0.0, abs=1e-12)
    assert m["W_diss"] == pytest.approx(-0.8 * 0.02)


# ------------------------------------------------------------------------------ policies
def _intruder():
    return disk_on_plate("small", kind=INTRUDER)


def test_sinusoid_policy_is_the_papers_eq3() -> None:
    sim = _intruder()
    F0, w = 0.8, 125.0
    pol = SinusoidPolicy(w, F0)
    pol.reset(sim)
    for _ in range(5):
        t = sim.time
        fx, fy = sim.drive_force()
        assert fx == pytest.approx(abs(F0 * math.cos(w * t)), abs=1e-12)
        assert fy == pytest.approx(F0 * math.sin(w * t), abs=1e-12)
        assert pol.angle_at(t) == pytest.approx(drive_angle(w * t))
        sim.run(1234)


def test_constant_angle_policy() -> None:
    sim = _intruder()
    ConstantAnglePolicy(0.8, angle=0.3).reset(sim)
    sim.run(1000)
    assert sim.drive_force() == pytest.approx((0.8 * math.cos(0.3), 0.8 * math.sin(0.3)))
    assert make_policy("constant", 50.0, 0.8).omega_at(1.0) == 0.0
    with pytest.raises(ValueError):
        ConstantAnglePolicy(0.8, angle=2.0)


def test_after_jam_policy_switches_once_and_continuously() -> None:
    sim = _intruder()
    pol = AfterJamPolicy(100.0, 0.8)
    pol.reset(sim)
    sim.run(500)
    assert sim.drive_force() == pytest.approx((0.8, 0.0))
    assert not pol.stop_on_jam
    assert pol.on_jam(sim)  # first jam: switch, keep going
    ts = pol.switch_time
    assert ts == pytest.approx(500 * sim.system.dt)
    assert sim.drive_force() == pytest.approx((0.8, 0.0))  # no jump at the switch
    sim.run(1000)
    theta = 100.0 * 1000 * sim.system.dt
    assert sim.drive_force() == pytest.approx((abs(0.8 * math.cos(theta)), 0.8 * math.sin(theta)))
    assert pol.omega_at(ts + 0.1) == 100.0 and pol.omega_at(0.5 * ts) == 0.0
    assert pol.stop_on_jam and not pol.on_jam(sim)


def test_env_action_mapping() -> None:
    class Box:
        low = np.array([-1.0], dtype=np.float32)
        high = np.array([1.0], dtype=np.float32)
        shape = (1,)
        dtype = np.float32

    pol = SinusoidPolicy(10.0, 0.8)
    t = 0.25 * math.pi / 10.0  # theta = pi/4
    assert pol.env_action(Box(), "angle", t)[0] == pytest.approx(0.5, rel=1e-6)
    a = pol.env_action(Box(), "frequency", 0.0, omega_min=1.0, omega_max=100.0)
    assert a[0] == pytest.approx(0.0, abs=1e-7)  # log-midpoint of [1, 100] is 10


# ------------------------------------------------------------------------------ minimum model
def test_minimum_model_omega_0() -> None:
    m = natural_frequency("paper")
    assert m.k_contact == pytest.approx(2920.0, rel=1e-3)  # docs/model.md §2.2: k_n(0)
    assert m.k_eff == pytest.approx(2 * m.k_contact / 50)
    assert m.m_int == pytest.approx(7800 * math.pi * 0.008**2 * 0.0036)
    assert m.omega_0 == pytest.approx(143.8, abs=0.1)
    assert 144.0 - 0.5 <= m.omega_0 <= 150.0
    loaded = omega_0("paper", overlap=53.7e-6)
    assert loaded == pytest.approx(150.0, abs=0.5)  # the paper's "about 150 rad/s"
    assert natural_frequency("small").omega_0 == pytest.approx(m.omega_0)  # same materials
    assert herman_contact_stiffness(2.76e6, 0.0032, 0.002 * 0.0025 / 0.0045, 53.7e-6) == (
        pytest.approx(3176.0, abs=1.0)
    )


def test_policies_drive_the_env() -> None:
    gym = pytest.importorskip("gymnasium")
    pytest.importorskip("undulate_env")
    for mode in ("angle", "frequency"):
        env = gym.make("GranularIntruder-v0", action_mode=mode, packing_fraction=0.807)
        _, info = env.reset(seed=0)
        pol = SinusoidPolicy(125.0, 0.8)
        for _ in range(3):
            t_mid = info["time"] + 0.5 * env.unwrapped.task.control_interval
            _, _, _, _, info = env.step(pol.act(env, info))
            if mode == "angle":  # the direction of the sinusoid at the interval's midpoint
                angle = math.atan2(info["drive_fy"], info["drive_fx"])
                assert angle == pytest.approx(drive_angle(125.0 * t_mid), abs=1e-6)
            else:  # the env integrates the phase: Eq. 3 itself
                assert info["drive_omega"] == pytest.approx(125.0, rel=1e-6)
                assert info["drive_phase"] == pytest.approx(125.0 * info["time"], rel=1e-6)
        env.close()
    after = AfterJamPolicy(125.0, 0.8)
    env = gym.make("GranularIntruder-v0", action_mode="angle", packing_fraction=0.807)
    _, info = env.reset(seed=0)
    assert after.act(env, info)[0] == 0.0  # constant along +x until a jam is reported
    info = {**info, "elapsed_steps": 3, "time": 0.006, "jammed": True}
    assert after.act(env, info)[0] == pytest.approx(drive_angle(125.0 * 0.001) / (0.5 * math.pi))
    env.close()
