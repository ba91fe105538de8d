"""Each setting an entrance hands on is checked once on its way, and a bad one is still refused
at the entrance, by name, with the accepted range, before any work.

The checks are counted as ``benchmarks/entrance_hops.py`` counts them (its :class:`Trace`, the
same attribution), here on the parts of the entrances that need no kernel: the env's task, a
run's scenario, the read of a scenario's cached packing and a simulation's time-step setter. The
whole entrances are the benchmark's (docs/benchmarks.md, "Entrance hops").
"""

from __future__ import annotations

import sys

import h5py
import pytest

from agents.sweeps.run import RunSpec
from benchmarks.entrance_hops import FROM_PRESET, KNOBS, RUN_ARGS, Trace
from dem_core import ConfigError, load_config, two_disks
from dem_core.preparation.cache import cached_packing, resolve_scenario
from dem_core.preparation.packing import PackingProtocol
from dem_core.storage.hdf5 import SnapshotError
from dem_core.storage.snapshot import read_snapshot, save_snapshot
from undulate_env.task import TaskSpec

TINY = PackingProtocol(growth_stages=4, steps_per_stage=50, relax_steps=0)


def checks(call, from_preset: frozenset[str] = frozenset()) -> dict[str, int]:
    """The checks of each of the benchmark's settings that ``call()`` makes."""
    trace = Trace(KNOBS, from_preset)
    sys.setprofile(trace)
    try:
        call()
    finally:
        sys.setprofile(None)
    return {name: k["checks"] for name, k in trace.summary()["knobs"].items()}


def test_the_env_task_checks_each_setting_once(tmp_path) -> None:
    # the range of the packing fraction and of the time step is part of the one resolution that
    # needs the preset (the table's match, the contact times); the rule is the keyword's check
    task = lambda: TaskSpec(basal_rule="stop", packing_fraction=0.79,  # noqa: E731
                            time_step=3.2e-6, n_packings=1, cache_dir=str(tmp_path))  # fmt: skip
    assert checks(task, FROM_PRESET["gym.make"]) == {
        "basal_rule": 1, "packing_fraction": 1, "time_step": 1,
    }  # fmt: skip
    spec = task()
    assert (spec.packing_fraction, spec.time_step, spec.basal_rule) == (0.79, 3.2e-6, "stop")
    assert type(spec.time_step) is float and type(spec.packing_fraction) is float


def test_a_run_checks_its_time_step_once_and_its_fraction_at_the_spec_and_the_table() -> None:
    # the run's time step is the preset's: one check (a number > 0, then the contact times). A
    # RunSpec checks its fraction's range when it is built (it is named and keyed without its
    # preset); the table's match, when the scenario is resolved, is the second, of its own
    run = lambda: RunSpec(**RUN_ARGS).scenario  # noqa: E731
    assert checks(run, FROM_PRESET["execute"]) == {
        "basal_rule": 1, "packing_fraction": 2, "time_step": 1,
    }  # fmt: skip


def test_a_scenarios_cached_packing_is_read_without_checking_its_rule_again(tmp_path) -> None:
    sc = resolve_scenario("small", packing_fraction=0.79, seed=1, protocol=TINY,
                          rules={"rule": KNOBS["basal_rule"]}, cache_dir=tmp_path)  # fmt: skip
    assert sc.rule_indices == {"stop": 1}
    built = cached_packing(sc)  # prepared and saved
    counted = checks(lambda: cached_packing(sc))  # read from the file
    assert counted["basal_rule"] == 0
    read = cached_packing(sc)
    assert (read.system.basal_rule, read.system.rule_indices) == ("stop", (1, 1))
    assert read.system.rule_indices == built.system.rule_indices


def _snapshot(tmp_path, rule: str = "stop"):
    sim = two_disks("small")
    sim.set_basal_rule(rule)
    path = tmp_path / "s.h5"
    save_snapshot(sim, path)
    return path


def test_a_snapshot_is_read_checked_unless_its_names_are_the_checked_ones(tmp_path) -> None:
    path = _snapshot(tmp_path)
    # a file read on its own: its names are checked where they are read
    assert checks(lambda: read_snapshot(path))["basal_rule"] == 1
    # another rule checked than the file holds: the file's name is checked
    assert checks(lambda: read_snapshot(path, rules={"coulomb": 0}))["basal_rule"] == 1
    # the checked name itself: its index, not matched again
    assert checks(lambda: read_snapshot(path, rules={"stop": 1}))["basal_rule"] == 0
    sim, _ = read_snapshot(path, rules={"stop": 1})
    assert sim.system.rule_indices == (1, 1)


def test_a_snapshot_edited_to_hold_a_bad_rule_is_refused_by_name(tmp_path) -> None:
    path = _snapshot(tmp_path)
    with h5py.File(path, "r+") as f:
        f["system"].attrs["basal_rule"] = "glue"
    # read on its own, or for a scenario whose checked names are others: the file's is checked
    for rules in (None, {"stop": 1}, {"stop": 1, "coulomb": 0}):
        with pytest.raises(SnapshotError, match=r"system\.basal_rule: got 'glue'; must be one of"):
            read_snapshot(path, rules=rules)


def test_a_new_time_step_keeps_the_systems_rules_without_matching_them_again() -> None:
    sim = two_disks("small")
    sim.set_basal_rule("stop", "coulomb")
    assert checks(lambda: sim.set_time_step(1.6e-6))["basal_rule"] == 0
    assert sim.system.rule_indices == (1, 0) and sim.system.dt == 1.6e-6
    with pytest.raises(ConfigError, match=r"^system\.basal_rule: got 'glue'; must be one of"):
        sim.system.with_(basal_rule="glue")  # a changed name is checked
    stop = sim.system.with_()
    stop.basal_rule = "glue"  # by hand: the copy of it checks its names
    with pytest.raises(ConfigError, match=r"^system\.basal_rule: got 'glue'"):
        stop.with_(dt=3.2e-6)


@pytest.mark.parametrize(
    ("keywords", "message"),
    [
        ({"packing_fraction": 1.5}, r"^packing_fraction: got 1\.5; must be in \(0, 1\)$"),
        ({"packing_fraction": "abc"},
         r"^packing_fraction: got 'abc'; expected a number \(float\); must be in \(0, 1\)$"),
        ({"packing_fraction": 0.5}, r"^packing_fraction: got 0\.5; must be one of \[0\.76, "),
        ({"time_step": -1e-6}, r"^time_step: got -1e-06; must be > 0$"),
        ({"time_step": [3.2e-6]}, r"^time_step: got \[3\.2e-06\]; expected a number \(float\)"),
        ({"time_step": 1e-3}, r"^time_step: got 0\.001 s; must be <= 1\.5e-05 s"),
    ],
)  # fmt: skip
def test_the_env_task_refuses_a_bad_value_by_name_before_any_work(tmp_path, keywords, message):
    cache = tmp_path / "cache"
    with pytest.raises(ConfigError, match=message):
        TaskSpec(n_packings=1, cache_dir=str(cache), **keywords)
    assert not cache.exists()  # no packing prepared, no folder made


def test_a_configs_time_step_is_checked_once_in_the_schemas_words() -> None:
    # declared by the schema (the JSON Schema keeps its range), checked by check_time_step
    from agents.cli import schemas

    prop = schemas()["config"]()["properties"]["time_step"]
    assert (prop["type"], prop["exclusiveMinimum"]) == ("number", 0.0)
    env = schemas()["env"]()["properties"]
    assert {"type": "number", "exclusiveMinimum": 0.0} in env["time_step"]["anyOf"]
    fraction = {"type": "number", "exclusiveMinimum": 0.0, "exclusiveMaximum": 1.0}
    assert fraction in env["packing_fraction"]["anyOf"]
    assert type(load_config("small", {"time_step": "1.6e-6"}).time_step) is float
    for bad, words in ((0, "must be > 0"), ("abc", "expected a number"), (None, "expected")):
        with pytest.raises(ConfigError, match=f"^time_step: got .*; {words}"):
            load_config("small", {"time_step": bad})
