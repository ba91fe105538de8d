"""``basal_friction.rule: coulomb_before_drive`` against analysis (docs/model.md, "Basal friction").

The Coulomb hold of ``coulomb``, tested on the contact and wall forces F_c alone; the external
forces F_e (the drive, constant external forces) are added after it, as when a LIGGGHTS basal fix
runs its ``post_force`` before the drive's ``fix addforce``. So:

* a lone intruder (F_c = 0) is held at every step and moved from rest by the push alone: it
  creeps at |F_e| dt / m (0.8 N x 3.2e-6 s / 5.646e-3 kg = 4.53e-4 m/s, below v' = 5e-4 m/s),
  exactly half that at dt/2;
* a slow body pressed by a contact force above mu_s N breaks loose, below it is held;
* a body without an external force (every grain) is treated bit for bit as under ``coulomb``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import dem_core as dc
from dem_core.preparation.cache import DEFAULT_PROTOCOL, cached_packing, packing_key
from dem_core.preparation.packing import PackingProtocol

G = 9.81
V_THRESHOLD = 5e-4
DT = 3.2e-6
RULE = "coulomb_before_drive"


def _config(rule: str = RULE, dt: float = DT) -> dc.SimulationConfig:
    return dc.load_config("paper", overrides={"basal_friction": {"rule": rule}, "time_step": dt})


def _intruder(rule: str = RULE, dt: float = DT) -> dc.Simulation:
    return dc.disk_on_plate(_config(rule, dt), kind=dc.INTRUDER)


@pytest.mark.parametrize("how", ["drive", "external_force"])
def test_lone_intruder_creeps_at_the_push_kick(how):
    """Held at every step, the intruder moves F dt / m per step along the push, to 1e-9."""
    sim = _intruder()
    m = sim.system.bodies.mass[0]
    F, angle = 0.8, math.radians(20.0)
    if how == "drive":
        sim.set_drive(F0=F, omega=0.0, phase=angle)
    else:
        sim.set_external_force(0, F * math.cos(angle), F * math.sin(angle))
    creep = F * DT / m
    assert creep == pytest.approx(4.53e-4, rel=2e-3)
    assert creep < V_THRESHOLD  # a held intruder stays below v': held again at the next step
    sim.reset_driven_log()
    x0, y0 = sim.state.x[0], sim.state.y[0]
    n = 5000
    sim.run(n)
    st = sim.state
    speed = math.hypot(st.x[0] - x0, st.y[0] - y0) / (n * DT)
    print(f"\n{how}: creep {speed:.9e} m/s, F0 dt/m = {creep:.9e} m/s")
    assert speed == pytest.approx(creep, rel=1e-9, abs=0.0)
    assert math.atan2(st.y[0] - y0, st.x[0] - x0) == pytest.approx(angle, abs=1e-9)
    assert st.held[0] == 1
    log = sim.driven_log()
    assert (log.steps, log.held_steps, log.first_fast_step) == (n, n, -1)
    assert log.unheld_fraction == 0.0
    assert log.max_speed == pytest.approx(creep, rel=1e-12)
    # the ledger closes: the push's work = kinetic energy + basal dissipation (half of it)
    E = sim.energy()
    assert E.drive_work == pytest.approx(n * F * creep * DT, rel=1e-9)
    assert abs(E.drive_work - E.kinetic - E.dissipated_basal) <= 1e-9 * E.drive_work


def test_coulomb_breaks_the_same_lone_intruder_loose():
    """The contrast with ``coulomb``: there the push (0.8 N >> mu_s m g = 0.039 N) is part of the
    load the hold tests, so the intruder slides, accelerating at (F0 - mu_d m g) / m."""
    sim = _intruder("coulomb")
    m, mu_d = sim.system.bodies.mass[0], sim.system.bodies.basal_dynamic[0]
    sim.set_drive(F0=0.8, omega=0.0, phase=0.0)
    sim.reset_driven_log()
    sim.run(1)
    v1 = sim.state.vx[0]
    sim.run(999)
    assert sim.state.held[0] == 0
    assert sim.state.vx[0] - v1 == pytest.approx(999 * (0.8 - mu_d * m * G) / m * DT, rel=1e-6)
    log = sim.driven_log()
    assert log.first_fast_step >= 0 and log.held_steps == 0


def test_halving_dt_halves_the_creep():
    speeds = []
    for dt in (DT, 0.5 * DT):
        sim = _intruder(dt=dt)
        sim.set_drive(F0=0.8, omega=0.0, phase=0.0)
        n = int(round(0.01 / dt))  # 10 ms of physical time at either step
        sim.run(n)
        speeds.append(sim.state.x[0] / (n * dt))
    print(f"\ncreep {speeds[0]:.9e} m/s at dt, {speeds[1]:.9e} m/s at dt/2")
    assert speeds[1] / speeds[0] == pytest.approx(0.5, rel=1e-9)


def _pressed(rule: str, overlap: float, push: float = 0.0) -> dc.Simulation:
    """The intruder pre-pressed into the right wall (contact force along -x) and one step run,
    with an optional push ``push`` (N) along +y, perpendicular to the contact force."""
    sim = dc.disk_against_wall(_config(rule), kind=dc.INTRUDER, overlap=overlap)
    if push:
        sim.set_external_force(0, 0.0, push)
    sim.run(1)
    return sim


def test_contact_force_above_mu_s_N_breaks_loose_below_it_holds():
    """Held iff the wall's force on the slow intruder is at most mu_s N, with or without a push
    (the push is not part of the test); held with a push, it moves by the push's kick alone."""
    probe = _pressed(RULE, 1e-9)
    m, mu_s = probe.system.bodies.mass[0], probe.system.bodies.basal_static[0]
    hold = mu_s * m * G
    outcomes = set()
    for overlap in np.geomspace(1e-9, 1e-5, 13):
        for push in (0.0, 0.8):
            sim = _pressed(RULE, overlap, push)
            fc = -sim.last_contact_forces()[0][0]
            held = bool(sim.state.held[0])
            assert held == bool(fc <= hold), (overlap, push, fc / hold)
            outcomes.add(held)
            if held:
                assert sim.state.vx[0] == 0.0
                assert sim.state.vy[0] == pytest.approx(push * DT / m, rel=1e-12)
            else:
                assert sim.state.vx[0] < 0.0  # pushed off the wall
            # ``coulomb`` tests the whole load: with the push it always breaks loose here
            if push:
                assert _pressed("coulomb", overlap, push).state.held[0] == 0
    assert outcomes == {True, False}  # the scan straddles mu_s N


@pytest.mark.parametrize("strips", [1, 2])
def test_grains_are_bitwise_coulomb(make_packing, strips):
    """No external force, no difference: an undriven packing, set moving by a launched grain,
    runs bit for bit the same under both rules (on 1 and 2 strips)."""
    runs = []
    for rule in ("coulomb", RULE):
        sim = make_packing(0.807, seed=3)
        sim.system.basal_rule = rule
        sim.strips = strips
        sim.set_drive(F0=0.0)
        sim.state.vx[5] = 0.05  # a collision cascade: sliding, breaking loose and holds
        sim.state.vy[5] = -0.02
        sim.run(3000)
        assert sim.stats().held_bodies > 0
        runs.append(sim)
    a, b = runs
    for name in ("x", "y", "vx", "vy", "omega", "nbr_xi", "wall_xi", "ledger"):
        assert np.array_equal(getattr(a.state, name), getattr(b.state, name)), name


def test_packings_are_shared_with_coulomb():
    """A preparation applies no external force, so the two rules prepare the same packing: one
    cache key, and a loaded packing takes the rule of the config that asked for it."""
    key = {r: packing_key(_config(r), 0.807, 0, DEFAULT_PROTOCOL) for r in ("coulomb", RULE)}
    assert key["coulomb"] == key[RULE]
    assert packing_key(_config("stop"), 0.807, 0, DEFAULT_PROTOCOL) != key["coulomb"]


def test_cached_packing_takes_the_asking_rule(make_packing, tmp_path):


    small = dc.load_config("small")
    cfgs = {
        r: dc.load_config("small", overrides={"basal_friction": {"rule": r}})
        for r in ("coulomb", RULE)
    }
    protocol = PackingProtocol(growth_stages=3, steps_per_stage=300, relax_steps=600)
    first = cached_packing(cfgs["coulomb"], small.packing_fraction, 0, protocol, tmp_path)
    second = cached_packing(cfgs[RULE], small.packing_fraction, 0, protocol, tmp_path)
    assert len(list(tmp_path.glob("*.h5"))) == 1
    assert first.system.basal_rule == "coulomb" and second.system.basal_rule == RULE
    assert np.array_equal(first.state.x, second.state.x)
