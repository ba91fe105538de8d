"""The schedule action modes: every schedule of the family is one constant action.

``action_mode="schedule"``: the action is a point of the schedule family's box (log omega, swing A,
bias; the waveform a keyword) and the env integrates the phase. A constant action must reproduce
the open-loop ``"angle"``-mode rollout of the same schedule bit for bit; ``"schedule_residual"``
starts from a base schedule (action 0 is the base itself) and moves it by ``residual_scale`` x a
in the box.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import undulate_env  # noqa: F401  (registers the ids)
from undulate_env import Schedule
from undulate_env.schedules import schedule_from_vector, vector_from_schedule

STEPS = 20
BASE = Schedule(omega=300.0, amplitude=math.radians(30), bias=math.radians(5), waveform="triangle")


def _rollout(env, actions) -> tuple[np.ndarray, np.ndarray, float]:
    _, info = env.reset(seed=3)
    xs, angles, ret = [], [], 0.0
    for a in actions:
        _, r, te, tr, info = env.step(np.asarray(a, dtype=np.float64))
        xs.append(info["x_position"])
        angles.append(math.atan2(info["drive_fy"], info["drive_fx"]))
        ret += r
        if te or tr:
            break
    return np.array(xs), np.array(angles), ret


def _bounds(env) -> dict:
    return env.unwrapped.task.schedule_bounds


@pytest.mark.parametrize("schedule", [BASE, Schedule.paper_sinusoid(125.0),
                                      Schedule.constant_push()], ids=lambda s: s.label())
def test_constant_schedule_action_is_the_open_loop_schedule(schedule: Schedule) -> None:
    """One constant action reproduces the angle-mode rollout of its schedule exactly."""
    sched_env = gym.make("GranularIntruder-v1", warmup_time=0.0, action_mode="schedule",
                         schedule_waveform=schedule.waveform, max_episode_steps=STEPS)
    a = 2.0 * vector_from_schedule(schedule, _bounds(sched_env)) - 1.0
    # the action selects the schedule to round-off (float64 actions here: the env takes either)
    chosen = schedule_from_vector(0.5 * (a + 1.0), schedule.waveform, _bounds(sched_env))
    if schedule.amplitude > 0:
        assert chosen.omega == pytest.approx(schedule.omega, rel=1e-6)
    assert chosen.amplitude == pytest.approx(schedule.amplitude, abs=1e-6)
    angle_env = gym.make("GranularIntruder-v1", warmup_time=0.0, max_episode_steps=STEPS)
    dt = angle_env.unwrapped.dt
    x_s, th_s, ret_s = _rollout(sched_env, [a] * STEPS)
    x_a, th_a, ret_a = _rollout(angle_env, [[chosen.action_at_step(k, dt)] for k in range(STEPS)])
    # the same angle at each interval's midpoint, so the same trajectory, bit for bit (the
    # medium is chaotic: a float32 round-off of the angle moves x by ~1e-4 m within 40 ms)
    assert np.array_equal(th_s, th_a)
    assert np.array_equal(x_s, x_a)
    assert ret_s == ret_a


def test_residual_zero_action_is_the_base_schedule() -> None:
    env = gym.make("GranularIntruder-v1", warmup_time=0.0, action_mode="schedule_residual",
                   residual_schedule=BASE.as_dict(), max_episode_steps=STEPS)
    angle_env = gym.make("GranularIntruder-v1", warmup_time=0.0, max_episode_steps=STEPS)
    dt = angle_env.unwrapped.dt
    x_r, th_r, ret_r = _rollout(env, [np.zeros(3)] * STEPS)
    x_a, th_a, ret_a = _rollout(angle_env, [[BASE.action_at_step(k, dt)] for k in range(STEPS)])
    # the residual policy that outputs 0 scores the base schedule's return exactly
    assert np.array_equal(th_r, th_a) and np.array_equal(x_r, x_a) and ret_r == ret_a
    # a correction moves the schedule by residual_scale x a in the box
    ep = env.unwrapped.episode
    moved = ep.schedule_of_action(np.array([0.0, 1.0, 0.0]))
    span = _bounds(env)["amplitude"][1] - _bounds(env)["amplitude"][0]
    assert moved.amplitude == pytest.approx(BASE.amplitude + 0.25 * span, rel=1e-12)
    assert moved.omega == pytest.approx(BASE.omega, rel=1e-12)


def test_phase_is_continuous_when_omega_changes() -> None:
    """Switching omega mid-episode keeps theta's argument continuous at the switch."""
    env = gym.make("GranularIntruder-v1", warmup_time=0.0, action_mode="schedule",
                   max_episode_steps=STEPS)
    env.reset(seed=0)
    ep = env.unwrapped.episode
    a1, a2 = np.array([0.2, 0.5, 0.0]), np.array([0.6, 0.5, 0.0])
    for _ in range(7):
        env.step(a1.astype(np.float32))
    s1 = ep.schedule
    env.step(a2.astype(np.float32))
    s2 = ep.schedule
    t = 7 * env.unwrapped.task.control_interval
    assert s2.omega != s1.omega
    assert s2.omega * t + s2.phase == pytest.approx(s1.omega * t + s1.phase, rel=1e-12)


def test_schedule_action_shape_and_values_are_checked() -> None:
    env = gym.make("GranularIntruder-v1", warmup_time=0.0, action_mode="schedule")
    assert env.action_space.shape == (3,)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected shape \(3,\)"):
        env.step(np.zeros(1, dtype=np.float32))
    with pytest.raises(ValueError, match="must be finite"):
        env.step(np.array([0.0, np.nan, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="residual_schedule: required"):
        gym.make("GranularIntruder-v1", warmup_time=0.0, action_mode="schedule_residual")
    with pytest.raises(ValueError, match="schedule_waveform"):
        gym.make("GranularIntruder-v1", warmup_time=0.0, action_mode="schedule",
                 schedule_waveform="saw")


def test_vector_env_takes_schedule_actions() -> None:
    envs = gym.make_vec("GranularIntruder-v1", num_envs=2, warmup_time=0.0, action_mode="schedule")
    envs.reset(seed=0)
    obs, r, *_ = envs.step(np.zeros((2, 3), dtype=np.float32))
    assert obs.shape[0] == 2 and np.isfinite(r).all()
    with pytest.raises(ValueError, match=r"expected shape \(2, 3\)"):
        envs.step(np.zeros((2, 1), dtype=np.float32))
    envs.close()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"only_omega": True}, r"residual_schedule\.amplitude: missing required key"),
        ({"amplitud": 0.3}, r"residual_schedule\.amplitud: unknown key; accepted keys: omega"),
        ({"bias": 1.0}, r"residual_schedule\.bias: got 1\.0; must be in the search box"),
        ({"phase": 0.5}, r"residual_schedule\.phase: got 0\.5; must be 0"),
        ({"waveform": "saw"}, r"residual_schedule\.waveform = 'saw'"),
    ],
)
def test_a_residual_base_is_checked_key_by_key(change, message) -> None:
    from undulate_env.task import TaskSpec

    base = {"omega": 300.0} if change.pop("only_omega", False) else {**BASE.as_dict(), **change}
    with pytest.raises(ValueError, match=message):
        TaskSpec(action_mode="schedule_residual", residual_schedule=base)


def test_a_misspelt_residual_key_in_a_training_file_is_named() -> None:
    from agents.rl.train import ConfigError, load_train_config, set_entry

    raw = {"env_id": "GranularIntruder-v1",
           "env_kwargs": {"action_mode": "schedule_residual", "residual_schedule": BASE.as_dict()}}
    load_train_config(raw)
    set_entry(raw, "env_kwargs.residual_schedule.amplitud=0.3")
    with pytest.raises(ConfigError, match=r"env_kwargs\.residual_schedule\.amplitud: unknown key"):
        load_train_config(raw)


@pytest.mark.parametrize(
    ("keyword", "value", "message"),
    [
        ("frame_skip", 10**9, r"frame_skip: got 1000000000; must be an integer in \[1, 100000\]"),
        ("warmup_time", 1e6, r"warmup_time: got 1000000\.0; must be"),
    ],
)
def test_hours_of_work_by_arithmetic_are_refused(keyword, value, message) -> None:
    from undulate_env.task import TaskSpec

    with pytest.raises(ValueError, match=message):
        TaskSpec(**{keyword: value})


def test_a_warm_up_at_a_small_time_step_is_bounded_in_steps_too() -> None:
    """warmup_time is at most 5 s, but with frame_skip given the time step can be tiny: 0.2 s
    at 1e-12 s would be 2e11 DEM steps before the first episode. The warm-up's steps are
    bounded too; the longest warm-up at the presets' time step stays accepted."""
    from undulate_env.task import MAX_WARMUP_DEM_STEPS, MAX_WARMUP_TIME, TaskSpec

    with pytest.raises(ValueError, match=r"^warmup_time: got 0\.2 s at time_step = 1e-12 s, "
                       r"2e\+11 DEM steps; must be at most 5e\+06 steps"):  # fmt: skip
        TaskSpec(time_step=1e-12, frame_skip=1, warmup_time=0.2)
    longest = TaskSpec(warmup_time=MAX_WARMUP_TIME)
    assert longest.warmup_steps * longest.frame_skip <= MAX_WARMUP_DEM_STEPS
