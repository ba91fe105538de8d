"""The task's ``time_step`` keyword: another DEM time step on the same packings and the same
control interval, in the single and the batched env; bad values are refused by name."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import undulate_env  # noqa: F401  (registration)
from dem_core.configuration.config import ConfigError
from undulate_env.packings import packing_template
from undulate_env.task import CONTROL_INTERVAL, TaskSpec

LARGER = 6.25e-6  # 320 steps per 2 ms


def test_default_time_step_and_frame_skip_are_the_presets() -> None:
    task = TaskSpec()
    assert task.time_step == task.config.time_step == 3.2e-6
    assert task.frame_skip == 625
    assert task.control_interval == pytest.approx(CONTROL_INTERVAL, rel=1e-12)


def test_a_time_step_keeps_the_control_interval_and_the_packings() -> None:
    base = gym.make("GranularIntruder-v1", max_episode_steps=3)
    other = gym.make("GranularIntruder-v1", max_episode_steps=3, time_step=LARGER)
    base.reset(seed=9, options={"packing": 1})
    other.reset(seed=9, options={"packing": 1})
    ub, uo = base.unwrapped, other.unwrapped
    assert uo.task.frame_skip == 320
    assert uo.dt == pytest.approx(ub.dt, rel=1e-12)  # the same 2 ms control interval
    assert uo.sim.system.dt == LARGER and ub.sim.system.dt == 3.2e-6
    # one packing for both (the warm-up then runs at each episode's own time step)
    assert uo.task.config == ub.task.config
    assert packing_template(uo.task, 1) is packing_template(ub.task, 1)
    assert packing_template(uo.task, 1).system.dt == 3.2e-6
    start = uo.sim.time
    other.step(np.array([0.0], dtype=np.float32))
    assert uo.sim.time - start == pytest.approx(CONTROL_INTERVAL, rel=1e-12)
    assert uo.sim.state.step * LARGER == pytest.approx(uo.sim.time, rel=1e-9)


def test_the_batched_env_steps_every_row_at_the_time_step() -> None:
    envs = gym.make_vec("GranularIntruder-v1", num_envs=2, time_step=LARGER)
    envs.reset(seed=[8, 9])
    inner = envs.unwrapped
    steps0 = inner.state.counters[:, 0].copy()
    t0 = [s.time for s in inner.sims]
    envs.step(np.zeros((2, 1), dtype=np.float32))
    assert np.all(inner.state.counters[:, 0] - steps0 == 320)
    for s, t in zip(inner.sims, t0, strict=True):
        assert s.system.dt == LARGER
        assert s.time - t == pytest.approx(CONTROL_INTERVAL, rel=1e-12)
    envs.close()


def test_bad_time_steps_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match="frame_skip: got None with time_step = 6.4e-06 s"):
        TaskSpec(time_step=6.4e-6)  # 312.5 steps per 2 ms
    assert TaskSpec(time_step=6.4e-6, frame_skip=312).frame_skip == 312
    with pytest.raises(ConfigError, match="time_step: got 0.001 s; must be <="):
        TaskSpec(time_step=1e-3)
    with pytest.raises(ValueError, match="time_step"):
        TaskSpec(time_step=-1e-6)
