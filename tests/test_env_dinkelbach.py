"""``reward_mode="dinkelbach"``: the return is [F0 (x_T - x_0) - lambda (W+ + P0 T)] / (F0 d_int)
from the episode summary, lambda = 0 is pure progress, its sign says whether the episode's ratio
beats lambda, the summary still reports the v1 ratio, and its keywords are checked by name."""

from __future__ import annotations

import math

import numpy as np
import pytest

from undulate_env import V1_DEFAULTS, GranularIntruderEnv, Schedule
from undulate_env.task import TaskSpec
from undulate_env.unknown_medium import UnknownMediumEnv

STEPS = 12
FAST = {**V1_DEFAULTS, "warmup_time": 0.0, "max_episode_steps": STEPS, "n_packings": 2}
SWING = Schedule(omega=300.0, amplitude=math.radians(30), waveform="triangle")
BASE = Schedule(omega=300.0, amplitude=math.radians(30), bias=math.radians(5), waveform="triangle")


def _episode(env, seed: int = 1, options=None):
    env.reset(seed=seed, options=options)
    rewards, infos = [], []
    for k in range(STEPS):
        a = np.array([SWING.action_at_step(k, env.dt)], dtype=np.float32)
        if env.task.action_size == 3:
            a = np.array([0.4 * math.sin(k), 0.3, -0.2], dtype=np.float32)
        _, r, term, trunc, info = env.step(a)
        rewards.append(r)
        infos.append(info)
        if term or trunc:
            break
    return np.array(rewards), infos


def _expected(task, summary, lam: float) -> float:
    """The Dinkelbach return from the summary alone."""
    energy = summary["total_positive_work"] + task.resting_power * summary["episode_time"]
    return (task.F0 * summary["net_progress"] - lam * energy) / (task.F0 * task.intruder_diameter)


@pytest.mark.parametrize("lam", [0.0, 0.35, 2.0])
def test_the_return_is_the_ratios_lagrangian_from_the_summary(lam) -> None:
    env = GranularIntruderEnv(**{**FAST, "reward_mode": "dinkelbach"}, dinkelbach_ratio=lam)
    rewards, infos = _episode(env)
    summary = infos[-1]["episode_summary"]
    assert len(rewards) == STEPS
    assert rewards.sum() == pytest.approx(_expected(env.task, summary, lam), rel=1e-9, abs=1e-12)
    for r, info in zip(rewards, infos, strict=True):  # the reward is the sum of its terms
        assert r == info["reward_progress_per_energy"] + info["reward_forward"] + info[
            "reward_energy"]
        assert info["reward_progress_per_energy"] == 0.0
    if lam == 0.0:  # pure progress
        assert all(i["reward_energy"] == 0.0 for i in infos)
        d = env.task.intruder_diameter
        assert rewards.sum() == pytest.approx(summary["net_progress"] / d, rel=1e-9)


def test_the_summary_keeps_the_v1_ratio_and_the_sign_tells_who_beats_lambda() -> None:
    ratio_env = GranularIntruderEnv(**FAST)  # v1's reward: the return is the ratio
    returns_v1, infos_v1 = _episode(ratio_env)
    ratio = infos_v1[-1]["episode_summary"]["progress_per_energy"]
    assert ratio > 0 and returns_v1.sum() == pytest.approx(ratio, rel=1e-9)
    for lam, sign in ((0.99 * ratio, 1.0), (1.01 * ratio, -1.0)):
        env = GranularIntruderEnv(**{**FAST, "reward_mode": "dinkelbach"}, dinkelbach_ratio=lam)
        rewards, infos = _episode(env)
        summary = infos[-1]["episode_summary"]
        # the same episode (the reward does not act on the dynamics), the same score
        assert summary == infos_v1[-1]["episode_summary"]
        assert np.sign(rewards.sum()) == sign  # positive exactly when the ratio beats lambda


def test_the_recipe_env_takes_the_mode() -> None:
    env = UnknownMediumEnv(**{**FAST, "reward_mode": "dinkelbach"}, dinkelbach_ratio=0.3,
                           action_mode="schedule_residual",
                           residual_schedule=BASE.as_dict(), omega_min=40.0,
                           omega_max=500.0)  # fmt: skip
    rewards, infos = _episode(env, seed=4)
    summary = infos[-1]["episode_summary"]
    assert rewards.sum() == pytest.approx(_expected(env.task, summary, 0.3), rel=1e-9, abs=1e-12)
    assert summary["progress_per_energy"] == pytest.approx(
        env.task.F0 * summary["net_progress"] / summary["total_charged_energy"], rel=1e-12)


@pytest.mark.parametrize(
    ("kw", "message"),
    [({}, "^dinkelbach_ratio: got None; required with reward_mode 'dinkelbach'"),
     ({"dinkelbach_ratio": -0.1}, "^dinkelbach_ratio: got -0.1"),
     ({"dinkelbach_ratio": math.nan}, "^dinkelbach_ratio: got nan"),
     ({"dinkelbach_ratio": math.inf}, "^dinkelbach_ratio: got inf"),
     ({"dinkelbach_ratio": "abc"}, "^dinkelbach_ratio: got 'abc'"),
     ({"dinkelbach_ratio": 0.3, "energy_measure": "dissipated"}, "^energy_measure: got"),
     ({"dinkelbach_ratio": 0.3, "resting_power": 0.0}, "^resting_power: got 0.0; must be > 0"),
     ({"dinkelbach_ratio": 0.3, "energy_cost_weight": 0.1}, "^energy_cost_weight: got 0.1"),
     ({"dinkelbach_ratio": 0.3, "forward_reward_weight": 2.0}, "^forward_reward_weight: got 2.0")],
)  # fmt: skip
def test_bad_dinkelbach_keywords_name_the_field(kw, message) -> None:
    with pytest.raises(ValueError, match=message):
        TaskSpec(**{**V1_DEFAULTS, "reward_mode": "dinkelbach", **kw})


def test_the_ratio_is_refused_with_another_mode_and_resolving_is_idempotent() -> None:
    with pytest.raises(ValueError, match="^dinkelbach_ratio: got 0.3; only used with"):
        TaskSpec(**V1_DEFAULTS, dinkelbach_ratio=0.3)
    spec = TaskSpec(**{**V1_DEFAULTS, "reward_mode": "dinkelbach"}, dinkelbach_ratio=0.3)
    assert (spec.progress_per_energy_weight, spec.forward_reward_weight,
            spec.energy_cost_weight) == (0.0, 1.0, 0.3)  # fmt: skip
    assert TaskSpec(**{n: getattr(spec, n) for n in TaskSpec.argument_names()}) == spec
