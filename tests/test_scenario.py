"""The scenario: a preset, its overrides, the rules and the packing resolved once.

Each entrance resolves one :class:`~dem_core.configuration.scenario.Scenario` and passes it
down: the preset is loaded once per run, the packing fraction matched in one place, and a
change of basal rule or time step gives the simulation a new System instead of writing into it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.sweeps.run import RunSpec
from dem_core import ConfigError, load_config, two_disks
from dem_core.configuration import scenario as scenario_module
from dem_core.configuration.config import match_packing_fraction
from dem_core.configuration.scenario import Scenario, is_reduced_domain, run_configs
from dem_core.preparation.cache import (
    cache_path,
    cached_packing,
    packing_key,
    resolve_scenario,
    state_checksum,
)
from dem_core.preparation.packing import PackingProtocol


def test_the_one_matcher_finds_a_key_within_its_tolerance() -> None:
    packings = load_config("small").packings
    assert match_packing_fraction(packings, 0.807 + 1e-12) == 0.807
    assert match_packing_fraction(packings, 0.5, missing=None) is None
    with pytest.raises(ConfigError, match=r"packing_fraction: got 0\.5; must be one of"):
        match_packing_fraction(packings, 0.5)


def test_a_scenario_holds_the_run_and_the_packing_resolved() -> None:
    sc = resolve_scenario(
        "small", {"time_step": 1.6e-6}, packing_fraction=0.79, seed=3,
        rules={"rule": "stop", "intruder_rule": "coulomb"}, packing_basal_rule="coulomb",
        packing_time_step=3.2e-6,
    )  # fmt: skip
    assert isinstance(sc, Scenario)
    assert (sc.basal_rule, sc.intruder_basal_rule, sc.basal_rule_index) == ("stop", "coulomb", 1)
    assert (sc.time_step, sc.packing_time_step, sc.packing_basal_rule) == (1.6e-6, 3.2e-6,
                                                                           "coulomb")
    assert sc.packing_config.basal_friction.intruder_rule is None
    assert sc.counts == {"small": 294, "large": 188}
    assert sc.reduced_domain is True
    # the derived values are those the cache computes from the packing's configuration
    assert sc.packing_key == packing_key(sc.packing_config, 0.79, 3)
    assert sc.cache_path == cache_path(sc.packing_config, 0.79, 3)


def test_the_paper_preset_is_the_paper_domain() -> None:
    paper = load_config("paper")
    assert not is_reduced_domain(paper, 0.807)
    assert is_reduced_domain(paper, 0.5)  # not a Table III row
    assert is_reduced_domain(load_config("small"), 0.807)


def test_a_run_spec_loads_its_preset_once(monkeypatch) -> None:
    is_reduced_domain(load_config("small"), 0.807)  # the paper's table, cached beforehand
    loads = []
    real = scenario_module.load_config
    monkeypatch.setattr(scenario_module, "load_config", lambda *a, **k: loads.append(a) or
                        real(*a, **k))  # fmt: skip
    spec = RunSpec(packing_fraction=0.79, omega=100.0, F0=0.8, basal_rule="stop")
    spec.config(), spec.packing_config(), spec.scenario, spec.scenario.cache_path
    assert len(loads) == 1
    assert spec.config().basal_friction.rule == "stop"


def test_run_configs_match_load_config_with_the_rules() -> None:
    cfg, packing = run_configs("small", {"drive": {"F0": 1.0}},
                               rules={"rule": "stop", "intruder_rule": None})  # fmt: skip
    assert cfg == load_config("small", {"drive": {"F0": 1.0}, "basal_friction": {"rule": "stop"}})
    assert packing is cfg
    with pytest.raises(ConfigError, match="packing_time_step"):
        run_configs("small", packing_time_step=1e-3)


def test_cached_packing_of_a_scenario_is_the_same_packing(tmp_path) -> None:
    protocol = PackingProtocol(growth_stages=4, steps_per_stage=50, relax_steps=0)
    sc = resolve_scenario("small", packing_fraction=0.76, seed=1, protocol=protocol,
                          cache_dir=tmp_path)  # fmt: skip
    built = cached_packing(sc)
    assert sc.cache_path.exists()
    again = cached_packing(load_config("small"), 0.76, 1, protocol, tmp_path)
    assert state_checksum(built) == state_checksum(again)


def test_setters_give_a_new_system_and_leave_the_old_one() -> None:
    sim = two_disks("small")
    before = sim.system
    sim.set_basal_rule("stop", "coulomb")
    sim.set_time_step(1.6e-6)
    assert (before.basal_rule, before.intruder_basal_rule, before.dt) == ("coulomb", None, 3.2e-6)
    assert (sim.system.basal_rule, sim.system.intruder_basal_rule) == ("stop", "coulomb")
    assert sim.system.dt == 1.6e-6 and sim.system is not before
    assert sim.system.bodies is before.bodies  # the constants are shared, not copied


@pytest.mark.parametrize("dt", [-3.2e-6, 0.0, math.nan, math.inf, 1e-3, "3.2e-6", True])
def test_set_time_step_refuses_a_step_outside_its_range(dt) -> None:
    sim = two_disks("small")
    with pytest.raises(ValueError, match=r"set_time_step: dt: got .*; must be a finite time step "
                                         r"in \(0, 2\.95e-05\] s"):  # fmt: skip
        sim.set_time_step(dt)
    assert sim.system.dt == 3.2e-6


def test_a_run_at_a_new_time_step_is_the_same_as_one_built_at_it() -> None:
    slow = two_disks("small", separation=0.0039, velocity_1=(0.05, 0.0))
    slow.set_time_step(1.6e-6)
    built = two_disks({**_small_dict(), "time_step": 1.6e-6}, separation=0.0039,
                      velocity_1=(0.05, 0.0))  # fmt: skip
    slow.run(200)
    built.run(200)
    assert np.array_equal(slow.state.x, built.state.x)
    assert np.array_equal(slow.state.vx, built.state.vx)


def _small_dict() -> dict:
    from dem_core.configuration.config import config_to_dict

    return config_to_dict(load_config("small"))


def test_another_seed_changes_the_packing_key_and_file_only(tmp_path) -> None:
    from dem_core.preparation.cache import scenario_with_seed

    first = resolve_scenario("small", packing_fraction=0.79, seed=0, cache_dir=tmp_path,
                             rules={"rule": "stop"})  # fmt: skip
    for seed in (0, 1, 5):
        again = resolve_scenario("small", packing_fraction=0.79, seed=seed, cache_dir=tmp_path,
                                 rules={"rule": "stop"})  # fmt: skip
        derived = scenario_with_seed(first, seed)
        assert derived == again
        assert (derived.packing_key, derived.cache_path) == (again.packing_key, again.cache_path)


def test_a_system_resolves_its_rules_once_where_it_is_built() -> None:
    """The kernel's rule indices are resolved when a System is built (a bad name is refused
    there); the kernel parameters read them, and a rule written by hand is resolved again."""
    from dem_core.engine.kernel import Parameters

    system = two_disks().system
    stop = system.with_(basal_rule="stop", intruder_basal_rule="coulomb_before_drive")
    assert stop.rule_indices == (1, 3) and system.rule_indices == (0, 0)
    params = Parameters.of(stop)
    assert (params.basal_rule, params.intruder_basal_rule) == (1, 3)
    with pytest.raises(ConfigError, match=r"^system\.basal_rule: got 'glue'; must be one of"):
        system.with_(basal_rule="glue")
    stop.intruder_basal_rule = None  # by hand: resolved at the next read
    assert Parameters.of(stop).intruder_basal_rule == 1
    stop.basal_rule = "glue"
    with pytest.raises(ConfigError, match=r"^system\.basal_rule: got 'glue'"):
        Parameters.of(stop)


def test_the_basal_force_takes_a_resolved_index() -> None:
    from dem_core.physics.basal import BASAL_RULES, basal_force

    args = (np.array([0.3, 0.01]), np.array([0.0, -0.02]), np.array([0.0, 1e-4]),
            np.array([0.01, 0.0]), 0.01, 9.81, 0.5, 0.4, 5e-4)  # fmt: skip
    for index, name in enumerate(BASAL_RULES):
        by_name, by_index = basal_force(*args, name), basal_force(*args, index)
        for a, b in zip(by_name, by_index, strict=True):
            assert np.array_equal(a, b)
    for bad in (7, -1, True, "glue"):
        with pytest.raises(ConfigError, match=r"^basal_rule: got"):
            basal_force(*args, bad)
