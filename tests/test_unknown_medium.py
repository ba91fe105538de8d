"""GranularIntruderUnknownMedium-v0: each episode is v1's at the drawn packing fraction (same
state, rewards, summary), the observation does not give the medium away, the draw is seeded and
covers every medium, and bad arguments are refused by name."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import undulate_env
from undulate_env import UNKNOWN_MEDIUM_ENV_ID, Schedule
from undulate_env.task import TaskSpec
from undulate_env.unknown_medium import UnknownMediumEnv

STEPS = 12
#: Short episodes from rest keep the test fast; the warm start is v1's and tested there.
FAST = {"warmup_time": 0.0, "max_episode_steps": STEPS}
SWING = Schedule(omega=300.0, amplitude=math.radians(30), waveform="triangle")


def rollout(env, seed, options=None, steps: int = STEPS):
    """Observations, rewards and infos of ``steps`` steps of :data:`SWING` from
    ``env.reset(seed=seed, options=options)`` (fewer if the episode ends)."""
    obs, info = env.reset(seed=seed, options=options)
    observations, rewards, infos = [obs], [], [info]
    for k in range(steps):
        action = np.array([SWING.action_at_step(k, env.unwrapped.dt)], dtype=np.float32)
        obs, r, term, trunc, info = env.step(action)
        observations.append(obs)
        rewards.append(r)
        infos.append(info)
        if term or trunc:
            break
    return np.array(observations), np.array(rewards), infos


@pytest.mark.parametrize("phi", [0.79, 0.805])
def test_an_episode_is_v1s_episode_at_the_drawn_packing_fraction(phi):
    medium = gym.make(UNKNOWN_MEDIUM_ENV_ID, **FAST)
    v1 = gym.make("GranularIntruder-v1", packing_fraction=phi, **FAST)
    obs_m, rew_m, info_m = rollout(medium, 1, {"packing_fraction": phi})
    obs_1, rew_1, info_1 = rollout(v1, 1)
    np.testing.assert_array_equal(rew_m, rew_1)  # the same state, bit for bit
    summary_m, summary_1 = medium.unwrapped.episode_summary(), v1.unwrapped.episode_summary()
    assert summary_m.pop("packing_fraction") == phi
    assert summary_m == summary_1
    # the observations differ only in the local packing fraction, by the reference's shift
    k = 5  # angle mode: y, vx, vy, cos, sin, phi_loc, ...
    others = [i for i in range(obs_m.shape[1]) if i != k]
    np.testing.assert_array_equal(obs_m[:, others], obs_1[:, others])
    scale = medium.unwrapped.task.packing_fraction_scale
    np.testing.assert_allclose(obs_m[:, k] - obs_1[:, k], (phi - 0.80) / scale, atol=2e-5)
    assert all(i["packing_fraction"] == phi for i in info_m)


def test_the_observation_is_relative_to_a_fixed_reference_for_every_medium():
    env = gym.make(UNKNOWN_MEDIUM_ENV_ID, **FAST)
    for phi in undulate_env.UNKNOWN_MEDIUM_PACKING_FRACTIONS:
        obs, info = env.reset(seed=1, options={"packing_fraction": phi})
        task = env.unwrapped.task
        assert task.packing_fraction == phi and task.packing_fraction_reference == 0.80
        expected = (info["local_packing_fraction"] - 0.80) / task.packing_fraction_scale
        assert obs[5] == pytest.approx(expected, abs=1e-5)


def test_the_medium_is_drawn_from_the_seed_and_covers_every_medium():
    env = gym.make(UNKNOWN_MEDIUM_ENV_ID, **FAST)
    seeds = [1 + 8 * i for i in range(12)]  # all packing 1 (seed % 8): a cheap test
    drawn = [env.reset(seed=s)[1]["packing_fraction"] for s in seeds]
    again = [env.reset(seed=s)[1]["packing_fraction"] for s in seeds]
    assert drawn == again
    assert set(drawn) == set(undulate_env.UNKNOWN_MEDIUM_PACKING_FRACTIONS)
    # the packing is seed % n_packings, as in v1
    one = UnknownMediumEnv(packing_fractions=(0.80,), n_packings=3, **FAST)
    assert one.reset(seed=4)[1]["packing_seed"] == 1


def test_v1_keeps_its_observation_reference():
    assert TaskSpec(packing_fraction=0.79).packing_fraction_reference == 0.79
    with pytest.raises(ValueError, match="packing_fraction_reference"):
        TaskSpec(packing_fraction_reference=1.5)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"packing_fraction": 0.8}, "packing_fraction: not a keyword"),
    ({"packing_fractions": []}, "packing_fractions: got"),
    ({"packing_fractions": [0.79, 0.79]}, "distinct"),
    ({"packing_fractions": [0.79, "x"]}, "packing_fractions: got 'x'"),
    ({"packing_fractions": [0.777]}, "0.777"),
])  # fmt: skip
def test_bad_arguments_are_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        UnknownMediumEnv(**{**FAST, **kwargs})


def test_a_medium_outside_the_set_is_refused_at_reset():
    env = UnknownMediumEnv(packing_fractions=(0.80,), **FAST)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    with pytest.raises(ValueError, match="options: got"):
        env.reset(seed=0, options=[("packing", 0)])
    with pytest.raises(ValueError, match=r"options\['packing_fraction'\]: got 0.79"):
        env.reset(seed=0, options={"packing_fraction": 0.79})


def test_make_vec_steps_a_sync_vector_env_of_mixed_media():
    envs = gym.make_vec(UNKNOWN_MEDIUM_ENV_ID, num_envs=2, **FAST)
    obs, info = envs.reset(seed=[1, 9])
    assert obs.shape == (2, 15)
    obs, rew, term, trunc, info = envs.step(np.zeros((2, 1), dtype=np.float32))
    assert np.isfinite(rew).all()
    envs.close()


def test_sb3_trains_on_the_task_through_a_vec_env_of_single_envs(tmp_path):
    """Real SB3 training on the unknown-medium id: the envs are stepped in turn (DummyVecEnv),
    every episode's summary reaches the training's episode log, and a resume continues."""
    import csv

    import yaml
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents import cli
    from undulate_env.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(2, UNKNOWN_MEDIUM_ENV_ID, max_episode_steps=3, n_packings=2)
    assert isinstance(venv, DummyVecEnv)
    venv.seed(0)
    venv.reset()
    for _ in range(3):
        _, _, dones, infos = venv.step(np.zeros((2, 1), dtype=np.float32))
    assert dones.all() and all("episode_summary" in i for i in infos)  # TimeLimit's last step
    venv.close()
    cfg = {"seed": 0, "env_id": UNKNOWN_MEDIUM_ENV_ID, "n_envs": 2, "n_timesteps": 64,
           "checkpoint_freq": 32, "hyperparameters": {"n_steps": 32, "batch_size": 32,
                                                      "n_epochs": 1},
           "policy_kwargs": {"net_arch": [8]},
           "env_kwargs": {"action_mode": "angle", "n_packings": 2, "max_episode_steps": 8}}
    path = tmp_path / "um.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "out"
    assert cli.main(["train", str(path), "--out", str(out), "--quiet"]) == 0
    with open(out / "episodes.csv") as f:
        eps = list(csv.DictReader(f))
    assert len(eps) == 64 // 8 and {int(e["packing_seed"]) for e in eps} <= {0, 1}
    cfg["n_timesteps"] = 128
    path.write_text(yaml.safe_dump(cfg))
    assert cli.main(["train", str(path), "--out", str(out), "--quiet", "--resume"]) == 0
    assert yaml.safe_load((out / "config.yaml").read_text())["env_id"] == UNKNOWN_MEDIUM_ENV_ID
