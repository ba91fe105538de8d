"""The basal rule travels with every output: snapshots, cache keys, run files, sweeps, the env."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

import dem_core as dc
from agents.sweeps.run import RunSpec, execute, load_run
from agents.sweeps.sweep import SweepError, sweep_from_dict
from dem_core.preparation.cache import cache_path, cached_packing, packing_key
from dem_core.storage.snapshot import load_snapshot, save_snapshot


def test_snapshot_round_trip_keeps_the_rule(tmp_path: Path) -> None:
    cfg = dc.load_config("paper", overrides={"basal_friction": {"rule": "stop_end_of_step"}})
    sim = dc.disk_on_plate(cfg, velocity=(1e-3, 0.0))
    sim.run(10)
    save_snapshot(sim, tmp_path / "s.h5")
    back = load_snapshot(tmp_path / "s.h5")
    assert back.system.basal_rule == "stop_end_of_step"
    sim.run(50)
    back.run(50)
    np.testing.assert_array_equal(sim.state.x, back.state.x)  # restarts bit for bit


def test_old_snapshots_without_the_field_read_as_coulomb(tmp_path: Path) -> None:
    sim = dc.disk_on_plate("paper")
    save_snapshot(sim, tmp_path / "s.h5")
    with h5py.File(tmp_path / "s.h5", "r+") as f:  # as written before the field existed
        for group in f.values():
            if isinstance(group, h5py.Group) and "basal_rule" in group.attrs:
                del group.attrs["basal_rule"]
    back = load_snapshot(tmp_path / "s.h5")
    assert back.system.basal_rule == "coulomb"


def test_cache_key_and_file_differ_by_rule(tmp_path: Path, quick_protocol) -> None:
    protocol = quick_protocol
    keys = {
        rule: packing_key(
            dc.load_config("small", overrides={"basal_friction": {"rule": rule}}), 0.807, 0,
            protocol,
        )
        for rule in dc.BASAL_RULES
    }
    assert len(set(keys.values())) == 3
    cfg = dc.load_config("small", overrides={"basal_friction": {"rule": "stop"}})
    sim = cached_packing(cfg, 0.807, 0, protocol, cache_dir=tmp_path)
    assert sim.system.basal_rule == "stop"
    assert cache_path(cfg, 0.807, 0, protocol, tmp_path).exists()


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> str:
    return str(tmp_path_factory.mktemp("packings"))


def test_run_file_says_which_rule_made_it(
    tmp_path: Path, cache: str, quick_protocol_overrides
) -> None:
    base = dict(packing_fraction=0.807, omega=125.0, F0=0.8, time_cap=0.004,
                packing_protocol=quick_protocol_overrides, cache_dir=cache)  # fmt: skip
    coulomb = RunSpec(**base)
    stop = RunSpec(**base, basal_rule="stop", packing_basal_rule="coulomb")
    # a default-rule spec keeps the key it had before the field existed: old files still match
    assert "basal_rule" not in coulomb.identity()
    assert stop.identity()["basal_rule"] == "stop"
    assert coulomb.key != stop.key and "_stop_" in stop.run_id
    row = execute(stop, tmp_path / stop.filename)
    assert row["basal_rule"] == "stop" and row["packing_basal_rule"] == "coulomb"
    run = load_run(tmp_path / stop.filename)
    assert run["attrs"]["basal_rule"] == "stop"
    assert "basal rule stop (dt-dependent)" in run["attrs"]["label"]
    # the packing was the coulomb one: same cache file as the coulomb run's
    assert run["attrs"]["packing_cache_file"] == cache_path(
        coulomb.packing_config(), 0.807, 0, coulomb.protocol(), cache
    ).name
    assert np.isfinite(run["metrics"]["mean_velocity"])
    with pytest.raises(dc.ConfigError, match="basal_rule"):
        RunSpec(**base, basal_rule="glue")


def test_sweep_puts_rules_side_by_side() -> None:
    raw = {
        "name": "rules", "preset": "small", "packing_fractions": [0.807], "omegas": [125],
        "F0": [0.8], "time_cap": 0.01, "basal_rules": ["coulomb", "stop"],
        "packing_basal_rule": "coulomb",
    }  # fmt: skip
    sweep = sweep_from_dict(raw)
    specs = sweep.specs()
    assert [s.basal_rule for s in specs] == ["coulomb", "stop"]
    assert all(s.packing_basal_rule == "coulomb" for s in specs)
    assert sweep_from_dict(sweep.as_dict()).specs() == specs  # sweep.yaml round trip
    with pytest.raises(SweepError, match="basal_rules"):
        sweep_from_dict({**raw, "basal_rules": ["coulomb", "sticky"]})


def test_env_takes_the_rule(tmp_path: Path) -> None:
    from undulate_env import GranularIntruderEnv

    env = GranularIntruderEnv(basal_rule="stop", n_packings=1, cache_dir=str(tmp_path),
                              frame_skip=50)  # fmt: skip
    env.reset(seed=0)
    assert env.unwrapped.sim.system.basal_rule == "stop"
    env.step(np.zeros(1, dtype=np.float32))
    assert env.unwrapped.episode_summary()["basal_rule"] == "stop"
    with pytest.raises(dc.ConfigError, match="basal_rule"):
        GranularIntruderEnv(basal_rule="sticky")
