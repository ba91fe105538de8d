"""A basal rule per body kind (``basal_friction.intruder_rule``), against analysis.

The grains run under ``basal_friction.rule`` and the intruder under ``intruder_rule`` (unset: the
same rule). A grain and the intruder far apart on the plate, each under a constant push F with
mu_s N < F < m v'/dt, released from rest, are then each the lone disk of its own rule
(tests/test_basal_stop.py, tests/test_basal_before_drive.py):

* ``stop``: a creep at (F - mu_s N) dt / m, stopped at every step;
* ``coulomb``: F > mu_s N breaks the hold; it slides, accelerating at (F - mu_d N) / m;
* ``coulomb_before_drive``: the hold tests the contact forces alone (none here), so it is held
  and moved by the push from rest each step: a creep at F dt / m.

The paper-consistent pairing is grains under ``stop`` (the paper's sentence, applied to grains)
and the intruder under ``coulomb`` or ``coulomb_before_drive``: Table II gives the
intruder-bottom contact a dynamic coefficient only.
"""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest

import dem_core as dc
from dem_core.configuration.config import config_to_dict, load_config
from dem_core.storage.snapshot import load_snapshot, save_snapshot

G = 9.81
V_THRESHOLD = 5e-4
DT = 3.2e-6
PAIRINGS = [
    ("stop", "coulomb"),
    ("stop", "coulomb_before_drive"),
    ("coulomb", "stop"),
    ("coulomb_before_drive", "stop_end_of_step"),
]


def _expected(rule: str, F: float, m: float, mu_s: float, mu_d: float) -> tuple[str, float]:
    """("creep", speed in m/s) or ("slide", acceleration in m/s^2) of a lone pushed disk."""
    N = m * G
    if rule == "stop":
        return "creep", (F - mu_s * N) * DT / m
    if rule == "stop_end_of_step":
        return "creep", 0.5 * (F - mu_s * N) * DT / m
    if rule == "coulomb_before_drive":
        return "creep", F * DT / m
    return "slide", (F - mu_d * N) / m


def _pair(rule: str, intruder_rule: str | None) -> dc.Simulation:
    cfg = dc.load_config(
        "paper", overrides={"basal_friction": {"rule": rule, "intruder_rule": intruder_rule}}
    )
    # body 0 a small grain, body 1 the intruder, 0.1 m apart: no contact, each alone on the plate
    return dc.two_disks(cfg, kinds=(dc.GRAIN, dc.INTRUDER), separation=0.1)


@pytest.mark.parametrize(("rule", "intruder_rule"), PAIRINGS)
def test_each_kind_moves_by_its_own_rule(rule, intruder_rule) -> None:
    sim = _pair(rule, intruder_rule)
    b = sim.system.bodies
    pushes = {0: 0.9 * b.mass[0] * V_THRESHOLD / DT, 1: 0.8}  # both below m v'/dt, above mu_s N
    for i, F in pushes.items():
        assert b.basal_static[i] * b.mass[i] * G < F < b.mass[i] * V_THRESHOLD / DT
        sim.set_external_force(i, F, 0.0)
    sim.run(2)  # from rest to the steady creep (tests/test_basal_stop.py)
    x2, v2 = sim.state.x.copy(), sim.state.vx.copy()
    n = 4000
    sim.run(n)
    for i, kind_rule in ((0, rule), (1, intruder_rule)):
        mode, value = _expected(kind_rule, pushes[i], b.mass[i], b.basal_static[i],
                                b.basal_dynamic[i])  # fmt: skip
        if mode == "creep":
            # the step's velocity to round-off; the distance (from x = -+0.05 m, where a step's
            # few nm carry ~1e-17 m of round-off each) to 1e-6
            assert sim.state.vx[i] == pytest.approx(value, rel=1e-9, abs=0.0), (i, kind_rule)
            speed = (sim.state.x[i] - x2[i]) / (n * DT)
            assert speed == pytest.approx(value, rel=1e-6, abs=0.0), (i, kind_rule)
            assert sim.state.held[i] == 1
        else:
            accel = (sim.state.vx[i] - v2[i]) / (n * DT)
            assert accel == pytest.approx(value, rel=1e-6), (i, kind_rule)
            assert sim.state.held[i] == 0 and sim.state.vx[i] > V_THRESHOLD
    # the ledger stays exact with two rules at once: work = kinetic energy + basal dissipation
    e = sim.energy()
    assert abs(e.drive_work - e.kinetic - e.dissipated_basal) <= 1e-9 * e.drive_work


def test_the_same_rule_named_for_the_intruder_changes_no_bit(make_packing) -> None:
    """Unset, the intruder's rule is the grains'; naming the same rule explicitly is that run."""
    runs = []
    for intruder_rule in (None, "stop"):
        sim = make_packing(0.8, seed=0)
        sim.set_basal_rule("stop", intruder_rule)
        sim.set_drive(F0=0.8, omega=125.0, phase=0.0)
        sim.run(3000)
        runs.append(sim)
    a, b = runs
    for name in ("x", "y", "vx", "vy", "omega", "held", "ledger"):
        assert getattr(a.state, name).tobytes() == getattr(b.state, name).tobytes(), name


def test_in_a_packing_the_intruder_follows_its_own_rule(make_packing) -> None:
    """Driven at the paper's 0.8 N from rest in a loose packing (phi = 0.76): with every body
    under ``stop`` the intruder creeps, stopped at every step and never above v'; with the
    intruder under ``coulomb`` (the grains still under ``stop``) it breaks loose at once."""
    logs = {}
    for intruder_rule in (None, "coulomb"):
        sim = make_packing(0.76, seed=0, protocol="settled")
        sim.set_basal_rule("stop", intruder_rule)
        sim.set_drive(F0=0.8, omega=20.0, phase=0.0)
        sim.reset_driven_log()
        sim.run(3000)
        logs[intruder_rule] = sim.driven_log()
    creep, slide = logs[None], logs["coulomb"]
    assert creep.held_steps == creep.steps and creep.first_fast_step == -1
    assert creep.max_speed < V_THRESHOLD
    assert slide.held_steps == 0 and 0 <= slide.first_fast_step <= 2
    assert slide.max_speed > 100 * V_THRESHOLD


def test_snapshots_keep_both_rules_and_one_rule_files_are_unchanged(make_packing, tmp_path):
    sim = make_packing(0.8, seed=0)
    save_snapshot(sim, tmp_path / "one.h5")
    with h5py.File(tmp_path / "one.h5") as f:
        assert "intruder_basal_rule" not in f["system"].attrs  # as before the per-kind rule
    sim.set_basal_rule("stop", "coulomb")
    save_snapshot(sim, tmp_path / "two.h5")
    back = load_snapshot(tmp_path / "two.h5")
    assert (back.system.basal_rule, back.system.intruder_basal_rule) == ("stop", "coulomb")
    sim.set_drive(F0=0.8, omega=20.0, phase=0.0)
    back.set_drive(F0=0.8, omega=20.0, phase=0.0)
    sim.run(500)
    back.run(500)
    assert sim.state.x.tobytes() == back.state.x.tobytes()


def test_config_and_setter_check_the_intruder_rule() -> None:
    with pytest.raises(dc.ConfigError, match="intruder_rule"):
        dc.load_config("paper", overrides={"basal_friction": {"intruder_rule": "glue"}})
    sim = _pair("stop", None)
    with pytest.raises(ValueError, match="intruder_basal_rule"):
        sim.set_basal_rule("stop", "glue")
    cfg = dc.load_config("paper", overrides={"basal_friction": {"intruder_rule": "coulomb"}})
    assert load_config(config_to_dict(cfg)) == cfg  # round trip


def test_runs_sweeps_and_the_env_carry_it(quick_protocol_overrides, tmp_path) -> None:
    from agents.cli import main
    from agents.sweeps.run import RunSpec, load_run
    from agents.sweeps.sweep import SweepError, sweep_from_dict

    out = tmp_path / "pair.h5"
    argv = ["run", "--phi", "0.8", "--omega", "20", "--time-cap", "0.01", "--basal-rule", "stop",
            "--intruder-basal-rule", "coulomb", "--packing-protocol",
            json.dumps(quick_protocol_overrides), "--out", str(out),
            "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    run = load_run(out)
    assert run["attrs"]["basal_rule"] == "stop"
    assert run["attrs"]["intruder_basal_rule"] == "coulomb"
    assert "stop (grains), coulomb (intruder)" in run["attrs"]["label"]
    assert run["metrics"]["unheld_fraction"] > 0.5  # the intruder is not stopped: coulomb
    assert not math.isnan(run["metrics"]["first_breakout_time"])
    spec = RunSpec(packing_fraction=0.8, omega=20.0, F0=0.8, basal_rule="stop",
                   intruder_basal_rule="coulomb")  # fmt: skip
    assert spec.config().basal_friction.intruder_rule == "coulomb"
    assert "_stop_int-coulomb_" in spec.run_id
    assert "intruder_basal_rule" not in RunSpec(packing_fraction=0.8, omega=20.0, F0=0.8).identity()
    with pytest.raises(dc.ConfigError, match="intruder_basal_rule"):
        RunSpec(packing_fraction=0.8, omega=20.0, F0=0.8, intruder_basal_rule="glue")

    raw = {"preset": "small", "packing_fractions": [0.8], "omegas": [20], "F0": [0.8],
           "time_cap": 0.01, "basal_rules": ["stop"],
           "intruder_basal_rules": ["coulomb", "coulomb_before_drive"]}  # fmt: skip
    specs = sweep_from_dict(raw).specs()
    assert [s.intruder_basal_rule for s in specs] == ["coulomb", "coulomb_before_drive"]
    assert len({s.run_id for s in specs}) == 2
    raw.pop("intruder_basal_rules")
    (plain,) = sweep_from_dict(raw).specs()
    assert plain.intruder_basal_rule is None  # none given: one rule for every body
    with pytest.raises(SweepError, match="intruder_basal_rules"):
        sweep_from_dict({**raw, "intruder_basal_rules": ["sticky"]})
    with pytest.raises(SweepError, match="intruder_basal_rules"):
        sweep_from_dict({**raw, "intruder_basal_rules": []})

    from undulate_env.task import TaskSpec

    task = TaskSpec(basal_rule="stop", intruder_basal_rule="coulomb")
    assert task.config.basal_friction.intruder_rule == "coulomb"
    with pytest.raises(dc.ConfigError, match="intruder_basal_rule"):
        TaskSpec(intruder_basal_rule="glue")


def test_env_runs_the_intruder_under_its_rule() -> None:
    from undulate_env.granular_intruder import GranularIntruderEnv

    env = GranularIntruderEnv(n_packings=1, basal_rule="stop", intruder_basal_rule="coulomb")
    env.reset(seed=0)
    system = env.unwrapped.sim.system
    assert (system.basal_rule, system.basal_rule_of_intruder) == ("stop", "coulomb")
    _, _, _, _, info = env.step(np.array([0.0], dtype=np.float32))
    assert np.isfinite(info["x_position"])
    env.close()
