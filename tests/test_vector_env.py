"""Batched GranularIntruder-v0 (undulate_env.vector) and its SB3 adapter (undulate_env.sb3):
the same trajectories as N single envs, Gymnasium autoreset semantics, errors per env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import undulate_env  # noqa: F401
from dem_core.engine.simulation import SimulationError
from undulate_env.granular_intruder import GranularIntruderEnv
from undulate_env.sb3 import GranularIntruderSB3VecEnv, make_sb3_vec_env
from undulate_env.vector import GranularIntruderVectorEnv

KW = {"n_packings": 2, "action_mode": "frequency", "reset_noise_scale": 1e-4}


def test_make_vec_uses_the_vector_entry_point() -> None:
    envs = gym.make_vec("GranularIntruder-v0", num_envs=2, n_packings=2)
    assert isinstance(envs.unwrapped, GranularIntruderVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.unwrapped.task.max_episode_steps == 500  # from the registration
    assert envs.observation_space.shape == (2, 15) and envs.action_space.shape == (2, 1)
    obs, info = envs.reset(seed=0)
    assert obs.shape == (2, 15) and obs.dtype == np.float32
    assert info["packing_seed"].tolist() == [0, 1] and info["_packing_seed"].all()


def test_same_trajectories_as_single_envs_with_autoreset() -> None:
    """N = 3, episodes of 2 steps: steps, next-step autoresets and unseeded resets all match."""
    n, seed = 3, 7
    venv = GranularIntruderVectorEnv(num_envs=n, max_episode_steps=2, **KW)
    singles = [GranularIntruderEnv(max_episode_steps=2, **KW) for _ in range(n)]
    obs, _ = venv.reset(seed=seed)
    ref = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(obs, ref)
    rng = np.random.default_rng(0)
    pending = [False] * n
    resets = 0
    for step in range(5):
        actions = rng.uniform(-1.2, 1.2, (n, 1)).astype(np.float32)
        obs, rew, term, trunc, info = venv.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:
                o, _ = env.reset()
                r, te, tr = 0.0, False, False
                resets += 1
            else:
                o, r, te, tr, _ = env.step(actions[i])
            np.testing.assert_array_equal(obs[i], o, err_msg=f"step {step} env {i}")
            assert (rew[i], term[i], trunc[i]) == (r, te, tr)
            pending[i] = te or tr
        np.testing.assert_array_equal(
            np.stack([e.sim.state.x for e in singles]), venv.unwrapped.state.x
        )
    assert resets == 3  # every env was autoreset once (after its step 2), unseeded


def test_same_step_autoreset() -> None:
    venv = GranularIntruderVectorEnv(num_envs=2, max_episode_steps=1,
                                     autoreset_mode="same_step", **KW)  # fmt: skip
    obs0, _ = venv.reset(seed=0)
    obs, _, _, trunc, info = venv.step(np.zeros((2, 1), dtype=np.float32))
    assert trunc.all() and info["_final_obs"].all()
    assert info["final_info"]["episode_summary"]["outcome"].shape == (2,)
    assert not np.array_equal(info["final_obs"][0], obs[0])  # obs is the new episode's first
    assert info["elapsed_steps"].tolist() == [0, 0]


def test_bad_actions_and_errors_name_the_env() -> None:
    venv = GranularIntruderVectorEnv(num_envs=2, **KW)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions\[1\].*nan"):
        venv.step(np.array([[0.0], [np.nan]], dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 1), dtype=np.float32))
    _, _, _, _, info = venv.step(np.array([[5.0], [0.0]], dtype=np.float32))
    assert info["action_clipped"].tolist() == [True, False]
    with pytest.raises(SimulationError, match="env 0: .*capacity"):
        GranularIntruderVectorEnv(num_envs=1, capacity_factor=1, n_packings=1)
    boom = GranularIntruderVectorEnv(num_envs=2, F0=1e5, n_packings=2)
    boom.reset(seed=0)
    with pytest.raises(SimulationError, match=r"^env \d: ") as err:
        for _ in range(20):
            boom.step(np.zeros((2, 1), dtype=np.float32))
    assert err.value.env_index in (0, 1)


def test_sb3_adapter() -> None:
    venv = make_sb3_vec_env(num_envs=2, max_episode_steps=2, **KW)
    assert isinstance(venv, GranularIntruderSB3VecEnv)
    venv.seed(3)
    obs = venv.reset()
    single = GranularIntruderEnv(max_episode_steps=2, **KW)
    np.testing.assert_array_equal(obs[1], single.reset(seed=4)[0])
    zeros = np.zeros((2, 1), dtype=np.float32)
    venv.step_async(zeros)
    obs, rewards, dones, infos = venv.step_wait()
    assert not dones.any() and isinstance(infos, list) and len(infos) == 2
    assert rewards.dtype == np.float32 and "reward_progress_per_energy" in infos[0]
    obs, rewards, dones, infos = venv.step(zeros)
    assert dones.all()
    for i in range(2):
        assert infos[i]["TimeLimit.truncated"] is True
        assert infos[i]["episode_summary"]["outcome"] in ("time_cap", "jammed")
        assert infos[i]["terminal_observation"].shape == (16,)
        assert not np.array_equal(infos[i]["terminal_observation"], obs[i])
    assert venv.get_attr("render_mode") == [None, None]
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]


def test_ppo_runs_on_the_adapter() -> None:
    from stable_baselines3 import PPO

    venv = make_sb3_vec_env(num_envs=2, n_packings=2)
    model = PPO("MlpPolicy", venv, n_steps=4, batch_size=8, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=8)
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (2, 1)
