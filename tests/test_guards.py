"""Input validation, run-time guards (SimulationError) and bitwise determinism."""

from __future__ import annotations

import copy
import math
import re

import numpy as np
import pytest

import dem_core as dc
from dem_core.configuration.system import GRAIN, INTRUDER, system_from_config

R = 2.0e-3
DT = 3.2e-6


# ------------------------------------------------------------------------------------------------
# Input validation
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("field", ["x", "y", "vx", "vy", "omega"])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_initial_state_names_the_field(field, bad):
    cfg = dc.load_config("paper")
    system = system_from_config(cfg, np.array([R, R]), np.array([GRAIN, GRAIN]), walls=False)
    values = {
        "x": [-R, R],
        "y": [0.0, 0.0],
        "vx": [0.0, 0.0],
        "vy": [0.0, 0.0],
        "omega": [0.0, 0.0],
    }
    values[field][1] = bad
    with pytest.raises(ValueError, match=rf"state\.{field}\[1\]"):
        dc.Simulation(system, **values)


def test_nan_velocity_through_builder():
    with pytest.raises(ValueError, match=r"state\.vx\[0\]"):
        dc.two_disks("paper", velocity_1=(math.nan, 0.0))


@pytest.mark.parametrize(
    ("x", "y"),
    [(0.25, 0.0), (0.0, -0.3), (0.2 - R / 2, 0.0)],  # last: centre in, rim 1 mm (r/2) out
)
def test_body_outside_box_is_rejected(x, y):
    cfg = dc.load_config("paper")  # box [-0.2, 0.2]^2
    system = system_from_config(cfg, np.array([R, R]), np.array([GRAIN, GRAIN]), walls=True)
    with pytest.raises(ValueError, match=r"body 1 .*outside the box"):
        dc.Simulation(system, [0.0, x], [0.0, y])


def test_disk_against_wall_with_precompression():
    """disk_against_wall(overlap > 0) pre-compresses the contact, as documented.

    At HEAD cba6846 this raised ValueError ('lies outside the box') for any overlap, even 1e-9 m:
    the box check required x + r <= x_hi. The working tree now allows a wall overlap up to
    max_overlap_ratio * r; this test guards that fix.
    """
    cfg = dc.load_config("paper", overrides={"basal_friction": {"gravity": 0.0}})
    sim = dc.disk_against_wall(cfg, overlap=1e-6)
    sim.run(1)
    # pushed back off the wall (inward normal -x) by F = k_n(1 um) * 1 um ~ 5.8 mN
    assert sim.state.vx[0] < 0.0
    assert sim.stats().contacts == 1


def test_restart_from_state_with_wall_contact():
    """A running state with a grain pressed into the wall (overlap 1.7 um) can be re-wrapped in a
    new Simulation (checkpoint/restart, reloading a packing with wall contacts) and continues
    bit for bit like the original. Rejected at HEAD cba6846 by the same box check."""
    cfg = dc.load_config("paper", overrides={"basal_friction": {"gravity": 0.0}})
    sim = dc.disk_against_wall(cfg)
    sim.set_external_force(0, 0.01, 0.0)
    sim.run(2000)
    st = sim.state
    assert st.x[0] + sim.system.bodies.radius[0] > sim.system.box[1]  # in contact
    again = dc.Simulation(sim.system, st.x, st.y, state=copy.deepcopy(st))
    sim.run(500)
    again.run(500)
    for name in ("x", "y", "vx", "vy", "omega", "wall_xi", "ledger"):
        assert np.array_equal(getattr(again.state, name), getattr(sim.state, name)), name
    assert again.state.x[0] + sim.system.bodies.radius[0] > sim.system.box[1]  # still pressed


# ------------------------------------------------------------------------------------------------
# Run-time guards
# ------------------------------------------------------------------------------------------------


def test_initial_overlap_beyond_bound_raises_at_step_0():
    """Overlap 60 % of the radius > max_overlap_ratio (0.4): refused before anything moves."""
    sim = dc.two_disks("paper", separation=2.0 * R - 0.6 * R)
    x0 = sim.state.x.copy()
    with pytest.raises(dc.SimulationError) as info:
        sim.run(10)
    err = info.value
    assert err.bodies == (0, 1) and err.step == 0
    assert err.value == pytest.approx(0.6 * R, rel=1e-9)
    message = str(err)
    assert "bodies 0 and 1" in message and "step 0 " in message
    np.testing.assert_array_equal(sim.state.x, x0)


def test_violent_collision_raises_with_bodies_and_step():
    """Grains closing at 50 m/s: the overlap grows by v dt = 1.6e-4 m (8 % of r) per step and the
    contact force (k_n delta ~ 2 N, changing v by ~0.3 m/s per step) cannot stop them before the
    0.4 r = 0.8 mm bound: detected at step ~ceil(0.8e-3 / 1.6e-4) = 5 (one more if the
    repulsion delays it)."""
    v = 50.0
    sim = dc.two_disks("paper", velocity_1=(0.5 * v, 0.0), velocity_2=(-0.5 * v, 0.0))
    with pytest.raises(dc.SimulationError) as info:
        sim.run(1000)
    err = info.value
    k_est = math.ceil(0.4 * R / (v * DT))
    assert err.bodies == (0, 1)
    assert err.step in (k_est, k_est + 1)
    assert err.value > 0.4 * R
    assert sim.state.step == err.step  # the failing step was not completed
    assert re.search(rf"bodies 0 and 1 at step {err.step}\b", str(err))


def test_wall_overlap_guard_names_body():
    cfg = dc.load_config("paper", overrides={"basal_friction": {"gravity": 0.0}})
    sim = dc.disk_against_wall(cfg, velocity=(30.0, 0.0))  # into the right wall
    with pytest.raises(dc.SimulationError) as info:
        sim.run(1000)
    assert info.value.bodies == (0,)
    assert "x_hi" in str(info.value) and f"step {info.value.step}" in str(info.value)


@pytest.mark.parametrize(
    ("kind", "field", "bad"),
    [(INTRUDER, "vx", math.nan), (GRAIN, "omega", math.inf), (GRAIN, "y", -math.inf)],
)
def test_a_blow_up_names_the_body_its_kind_field_value_and_step(kind, field, bad):
    """A non-finite value that appears in a running state (as a blow-up would make one) stops
    the run with the body's index and kind, the field and its value, and the step and time."""
    from tests.test_benchmark_inputs import tiny_sim

    sim = tiny_sim()  # body 0 is the intruder, 1..19 grains
    sim.run(50)
    kinds = sim.system.bodies.kind
    body = int(np.flatnonzero(kinds == kind)[-1])  # the last: a lower body would be named first
    getattr(sim.state, field)[body] = bad
    step = sim.state.step
    with pytest.raises(dc.SimulationError) as info:
        sim.run(20)
    err = info.value
    name = "intruder" if kind == INTRUDER else "grain"
    message = str(err)
    assert err.bodies == (body,) and err.step == step
    assert err.field == ("x" if field == "vx" else field)  # x += dt vx: x is named first
    assert f"at step {step} (t = {step * sim.system.dt:.6g} s)" in message
    assert f"body {body} ({name}) has " in message
    assert f"{field} = {bad!r}" in message
    assert math.isnan(err.value) if math.isnan(bad) else err.value == bad


# ------------------------------------------------------------------------------------------------
# Determinism
# ------------------------------------------------------------------------------------------------


def _dense_cluster(seed: int = 3) -> dc.Simulation:
    """A confined, compressed crystal of 4 mm grains (spacing 3.99 mm: every pair in contact with
    a 10 um overlap) in a 40 mm box with walls, around a driven intruder (F0 = 0.8 N,
    125 rad/s), full basal friction, a third of the grains launched at ~0.05 m/s with spins.
    Contacts stick and slide, grains are held and break loose, walls are touched, and the
    neighbour list is rebuilt as the intruder ploughs in."""
    rng = np.random.default_rng(seed)
    cfg = dc.load_config("paper")
    half, a = 0.02, 3.99e-3
    sites = [
        (i * a + (j % 2) * a / 2, j * a * math.sqrt(3) / 2)
        for j in range(-6, 7)
        for i in range(-6, 7)
    ]
    sites = [
        p for p in sites if max(abs(p[0]), abs(p[1])) + R <= half and math.hypot(*p) >= 8e-3 + R
    ]
    n = len(sites) + 1
    radius = np.array([8e-3] + [R] * len(sites))
    kind = np.array([INTRUDER] + [GRAIN] * len(sites))
    x = np.array([0.0] + [p[0] for p in sites])
    y = np.array([0.0] + [p[1] for p in sites])
    system = system_from_config(cfg, radius, kind, walls=True).with_(box=(-half, half, -half, half))
    moving = rng.random(n) < 1.0 / 3.0
    vx = np.where(moving, rng.normal(0, 0.05, n), 0.0)
    vy = np.where(moving, rng.normal(0, 0.05, n), 0.0)
    w = np.where(moving, rng.normal(0, 50.0, n), 0.0)
    sim = dc.Simulation(system, x, y, vx, vy, w)
    sim.set_drive(F0=0.8, omega=125.0)
    return sim


def _snapshot(sim: dc.Simulation) -> list[np.ndarray]:
    st = sim.state
    return [st.x.copy(), st.y.copy(), st.vx.copy(), st.vy.copy(), st.omega.copy()]


def test_dense_cluster_is_busy():
    """The determinism fixture really exercises the kernel (so bitwise equality means something)."""
    sim = _dense_cluster()
    seen = {"contacts": 0, "sliding": 0, "held": 0}
    for _ in range(20):
        s = sim.run(100)
        seen["contacts"] = max(seen["contacts"], s.contacts)
        seen["sliding"] = max(seen["sliding"], s.sliding_contacts)
        seen["held"] = max(seen["held"], s.held_bodies)
    assert seen["contacts"] >= 30 and seen["sliding"] >= 1 and seen["held"] >= 1
    assert sim.stats().neighbour_rebuilds >= 2


def test_identical_simulations_are_bitwise_identical():
    a, b = _dense_cluster(), _dense_cluster()
    a.run(2000)
    b.run(2000)
    for u, v in zip(_snapshot(a), _snapshot(b), strict=True):
        assert np.array_equal(u, v)
    assert np.array_equal(a.state.ledger, b.state.ledger)


def test_split_run_is_bitwise_identical():
    """2000 steps as 1000 + 1000 (with an energy report in between, which may rebuild the
    neighbour list) equals one 2000-step call, bit for bit."""
    whole, split = _dense_cluster(), _dense_cluster()
    whole.run(2000)
    split.run(1000)
    split.energy()
    split.run(1000)
    for u, v in zip(_snapshot(whole), _snapshot(split), strict=True):
        assert np.array_equal(u, v)
    assert np.array_equal(whole.state.ledger, split.state.ledger)
    # the comparison is sharp: one ulp in one coordinate spreads through the contact network
    # (measured: ~80 of 87 bodies differ in their last bits after 2000 steps)
    nudged = _dense_cluster()
    nudged.state.x[10] = np.nextafter(nudged.state.x[10], np.inf)
    nudged.run(2000)
    assert np.count_nonzero(nudged.state.x != whole.state.x) > 10


@pytest.mark.parametrize(
    ("name", "bad", "requirement"),
    [
        ("dt", -1e-6, "must be > 0"),
        ("dt", float("nan"), "must be"),
        ("skin", 0.0, "must be > 0"),
        ("max_overlap_ratio", 2.0, "must be"),
        ("gravity", -9.81, "must be >= 0"),
    ],
)
def test_a_system_constant_written_out_of_range_is_refused(name, bad, requirement):
    """A System is plain data: a value written into it after it was built is checked by the
    next run, before any step (a negative dt would run backwards)."""
    from tests.test_benchmark_inputs import tiny_sim

    sim = tiny_sim()
    x0 = sim.state.x.copy()
    setattr(sim.system, name, bad)
    with pytest.raises(ValueError, match=rf"system\.{name}: got .*; {requirement}"):
        sim.run(5)
    assert sim.state.step == 0 and np.array_equal(sim.state.x, x0)


def test_set_drive_takes_the_ranges_of_the_config():
    from tests.test_benchmark_inputs import tiny_sim

    sim = tiny_sim()
    with pytest.raises(ValueError, match=r"set_drive: omega: got -100\.0; must be >= 0"):
        sim.set_drive(omega=-100.0)
    with pytest.raises(ValueError, match=r"set_drive: F0: got -0\.8; must be >= 0"):
        sim.set_drive(F0=-0.8)
    with pytest.raises(ValueError, match=r"set_drive: phase: got inf; must be finite"):
        sim.set_drive(phase=math.inf)  # the phase has no range, but a number it must be
    with pytest.raises(ValueError, match=r"set_drive: omega: got 'fast'"):
        sim.set_drive(omega="fast")
    assert sim.drive_omega == 100.0 and sim.drive_amplitude == 0.8
