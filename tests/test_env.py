"""GranularIntruder-v0 (undulate_env.granular_intruder): registration, checkers, reward, drive,
determinism, bad actions, episode ends, pickling."""

from __future__ import annotations

import math
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import undulate_env
from dem_core.preparation.cache import cached_packing
from undulate_env.granular_intruder import GranularIntruderEnv

KW = {"n_packings": 2}  # two cached packings keep first runs short


def _a(value: float) -> np.ndarray:
    return np.array([value], dtype=np.float32)


def test_registered_and_makeable_from_a_fresh_process() -> None:
    assert undulate_env.ENV_ID in gym.registry
    spec = gym.spec("GranularIntruder-v0")
    assert spec.max_episode_steps == 500
    assert spec.vector_entry_point == "undulate_env.vector:GranularIntruderVectorEnv"
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('undulate_env:GranularIntruder-v0', n_packings=1)\n"
        "obs, info = env.reset(seed=0)\n"
        "print(obs.shape, obs.dtype, env.spec.max_episode_steps)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["(15,)", "float32", "500"]


@pytest.mark.parametrize("mode", ["angle", "frequency", "amplitude"])
def test_gymnasium_and_sb3_check_env(mode: str) -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = GranularIntruderEnv(action_mode=mode, render_mode="rgb_array", **KW)
    with warnings.catch_warnings():
        # infinite Box bounds (as Swimmer-v5's) and "no spec" are the only expected warnings
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*infinity.*")
        warnings.filterwarnings("ignore", message=".*alternative render modes.*")
        check_env(env)
        sb3_check_env(env, warn=True)
    n = {"angle": 15}.get(mode, 16)
    assert env.observation_space.shape == (n,)
    assert sum(env.observation_structure.values()) == n


def test_reward_is_the_sum_of_its_terms_and_x_velocity_matches() -> None:
    env = GranularIntruderEnv(
        progress_per_energy_weight=0.7, forward_reward_weight=2.0, energy_cost_weight=0.3, **KW
    )
    _, info = env.reset(seed=0)
    x = info["x_position"]
    rng = np.random.default_rng(1)
    for _ in range(4):
        _, reward, _, _, info = env.step(_a(rng.uniform(-1, 1)))
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert len(terms) == 3
        assert reward == pytest.approx(sum(terms), rel=1e-12, abs=1e-15)
        assert info["x_velocity"] == pytest.approx((info["x_position"] - x) / env.dt, rel=1e-12)
        x = info["x_position"]
        d_int = 0.016
        dx = info["x_velocity"] * env.dt
        w = info["dissipated_energy"]
        assert info["reward_forward"] == pytest.approx(2.0 * dx / d_int)
        assert info["reward_energy"] == pytest.approx(-0.3 * w / (0.8 * d_int))
        floor = info["dissipation_floor"]
        assert floor == pytest.approx(1e-3 * 0.8 * d_int)
        assert info["reward_progress_per_energy"] == pytest.approx(0.7 * 0.8 * dx / (w + floor))
        parts = ("basal", "normal_damping", "tangential_damping", "coulomb_slip")
        assert w == pytest.approx(sum(info[f"dissipated_{p}"] for p in parts))


#: Keywords that make each reward mode valid (the ratio modes charge the drive's work).
MODE_KW = {
    "progress_per_energy": {},
    "lagrangian": {},
    "episode_ratio": {"energy_measure": "drive_work"},
    "dinkelbach": {"energy_measure": "drive_work", "dinkelbach_ratio": 0.4},
}


@pytest.mark.parametrize("mode", undulate_env.granular_intruder.REWARD_MODES)
def test_reward_is_the_sum_of_its_terms_in_every_mode(mode: str) -> None:
    env = GranularIntruderEnv(reward_mode=mode, **MODE_KW[mode], **KW)
    env.reset(seed=1)
    for a in (0.3, -0.8, 0.0):
        _, reward, _, _, info = env.step(_a(a))
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert len(terms) == 3
        assert reward == pytest.approx(sum(terms), rel=1e-12, abs=1e-15)


def test_reward_modes_and_finite_floor() -> None:
    env = GranularIntruderEnv(reward_mode="lagrangian", **KW)
    assert (env.task.progress_per_energy_weight, env.task.forward_reward_weight,
            env.task.energy_cost_weight) == (0.0, 1.0, 0.1)  # fmt: skip
    env = GranularIntruderEnv(**KW)
    assert (env.task.progress_per_energy_weight, env.task.forward_reward_weight) == (1.0, 0.0)
    env.reset(seed=0)
    env.unwrapped.sim.set_drive(F0=0.0)  # nothing pushes: (almost) nothing moves or dissipates
    env.unwrapped.episode.apply_action(env.sim, 0.0)
    env.sim.set_drive(F0=0.0)
    env.sim.run(env.task.frame_skip)
    _, reward, _, _, info = env.unwrapped.episode.finish(env.sim)
    assert math.isfinite(reward) and abs(reward) < 1.0
    with pytest.raises(ValueError, match="reward_mode"):
        GranularIntruderEnv(reward_mode="speed", **KW)


def test_frequency_mode_reproduces_the_papers_sinusoid() -> None:
    """omega held constant: the env's trajectory is the core's, driven directly, bit for bit."""
    env = GranularIntruderEnv(action_mode="frequency", **KW)
    env.reset(seed=1)
    a = 2.0 * math.log(100.0) / math.log(1000.0) - 1.0  # omega ~= 100 rad/s
    for _ in range(3):
        _, _, _, _, info = env.step(_a(a))
    omega = info["drive_omega"]
    assert omega == pytest.approx(100.0, rel=1e-6)
    direct = cached_packing("small", None, 1).copy()
    direct.set_drive(F0=0.8, omega=omega, phase=0.0)
    direct.run(3 * 625)
    for name in ("x", "y", "vx", "vy", "omega", "ledger"):
        np.testing.assert_array_equal(getattr(env.sim.state, name), getattr(direct.state, name))
    assert info["drive_phase"] == pytest.approx(omega * 3 * 625 * 3.2e-6, rel=1e-12)


def test_frequency_changes_keep_the_phase_continuous() -> None:
    env = GranularIntruderEnv(action_mode="frequency", **KW)
    env.reset(seed=0)
    _, _, _, _, info = env.step(_a(0.5))
    phase = info["drive_phase"]
    env.unwrapped.episode.apply_action(env.sim, -0.9)
    assert env.sim.drive_phase() == pytest.approx(phase, rel=1e-12)  # no jump
    assert env.sim.drive_omega == pytest.approx(1000.0 ** (0.05))


def test_angle_and_amplitude_modes_set_the_force() -> None:
    env = GranularIntruderEnv(action_mode="angle", **KW)
    env.reset(seed=0)
    _, _, _, _, info = env.step(_a(0.5))
    assert (info["drive_fx"], info["drive_fy"]) == pytest.approx(
        (0.8 * math.cos(math.pi / 4), 0.8 * math.sin(math.pi / 4))
    )
    env = GranularIntruderEnv(action_mode="amplitude", F0=1.5, **KW)
    env.reset(seed=0)
    _, _, _, _, info = env.step(_a(0.0))
    assert info["drive_amplitude"] == pytest.approx(0.75) and info["drive_omega"] == 100.0


def test_determinism_per_seed() -> None:
    env1, env2 = (
        GranularIntruderEnv(reset_noise_scale=1e-4, **KW),
        GranularIntruderEnv(reset_noise_scale=1e-4, **KW),
    )
    o1, i1 = env1.reset(seed=3)
    o2, i2 = env2.reset(seed=3)
    np.testing.assert_array_equal(o1, o2)
    assert i1["packing_seed"] == i2["packing_seed"] == 1
    for a in (-0.3, 0.9):
        r1 = env1.step(_a(a))
        r2 = env2.step(_a(a))
        np.testing.assert_array_equal(r1[0], r2[0])
        assert r1[1] == r2[1]
    o3, _ = env1.reset(seed=4)
    assert not np.array_equal(o3, o1)
    o4, _ = env1.reset(seed=3)
    np.testing.assert_array_equal(o4, o1)
    _, info = env1.reset(seed=3, options={"packing": 0})
    assert info["packing_seed"] == 0


def test_bad_actions() -> None:
    env = GranularIntruderEnv(**KW)
    env.reset(seed=0)
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(ValueError, match="action") as err:
            env.step(_a(bad))
        assert str(bad).lstrip("-") in str(err.value)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2, dtype=np.float32))
    _, _, _, _, info = env.step(_a(3.0))
    assert info["action_clipped"] and info["n_clipped_actions"] == 1
    assert info["drive_phase"] == pytest.approx(math.pi / 2)
    _, _, _, _, info = env.step(_a(-0.2))
    assert not info["action_clipped"] and info["n_clipped_actions"] == 1


def test_episode_ends_and_summary() -> None:
    made = gym.make("GranularIntruder-v0", **KW)
    made.reset(seed=0)
    assert made.spec.max_episode_steps == 500  # the registered limit: gym.make's TimeLimit
    assert made.unwrapped.episode.max_episode_steps is None  # the env has none of its own
    env = GranularIntruderEnv(max_episode_steps=3, **KW)
    env.reset(seed=0)
    for _ in range(3):
        _, _, terminated, truncated, info = env.step(_a(0.0))
    assert truncated and not terminated
    s = info["episode_summary"]
    assert s["outcome"] in ("time_cap", "jammed") and s["elapsed_steps"] == 3
    assert s["transit_time"] == pytest.approx(3 * env.dt)
    assert env.episode_summary() == s
    assert info["is_success"] is False
    for key in ("net_progress", "total_dissipated_energy", "progress_per_energy", "path_length"):
        assert math.isfinite(s[key])

    env = GranularIntruderEnv(truncate_on_jam=True, jam_window=0.004, jam_distance=10.0, **KW)
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(_a(0.0))
    assert not truncated and not info["jammed"]
    _, _, terminated, truncated, info = env.step(_a(0.0))
    assert truncated and info["jammed"] and info["episode_summary"]["outcome"] == "jammed"

    env = GranularIntruderEnv(target_x=-0.04 + 1e-5, F0=1.5, **KW)
    _, info = env.reset(seed=0)
    for _ in range(20):
        _, _, terminated, truncated, info = env.step(_a(0.0))
        if terminated:
            break
    assert terminated and info["is_success"]
    assert info["episode_summary"]["outcome"] == "reached_target"
    assert info["episode_summary"]["net_progress"] >= 1e-5 - 1e-9


def test_pickle_roundtrip() -> None:
    env = gym.make("GranularIntruder-v0", action_mode="frequency", **KW)
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    o1, _ = env.reset(seed=0)
    o2, _ = clone.reset(seed=0)
    np.testing.assert_array_equal(o1, o2)
    assert clone.task == env.unwrapped.task


def test_observation_layout() -> None:
    env = GranularIntruderEnv(
        action_mode="frequency", exclude_current_positions_from_observation=False, **KW
    )
    obs, info = env.reset(seed=0)
    assert obs.shape == (17,) and obs.dtype == np.float32
    assert obs[0] == pytest.approx(0.0, abs=0.05)  # x progress at the start
    assert obs[1] == pytest.approx(info["y_position"] / 0.04, rel=1e-5)
    assert (obs[4], obs[5]) == (1.0, 0.0)  # phase 0
    assert obs[6] == pytest.approx(2 * math.log(100) / math.log(1000) - 1, rel=1e-6)
    assert obs[7] == pytest.approx((info["local_packing_fraction"] - 0.80) / 0.02, rel=1e-5)
    assert obs[8] == pytest.approx(info["coordination_number"] / 6, rel=1e-6)
    assert np.all(obs[9:] >= 0)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="action_mode"):
        GranularIntruderEnv(action_mode="torque")
    with pytest.raises(ValueError, match="omega_max"):
        GranularIntruderEnv(omega_min=10.0, omega_max=5.0)
    with pytest.raises(ValueError, match="packing_fraction"):
        GranularIntruderEnv(packing_fraction=0.5)
    with pytest.raises(RuntimeError, match="reset"):
        GranularIntruderEnv(**KW).step(_a(0.0))


def test_a_target_the_intruder_never_reaches_is_refused_as_in_a_config_file() -> None:
    """The env's target_x takes the range of a config file's intruder.target_x: ahead of the
    start and no further than the centre of an intruder touching the wall (box.length_x/2 -
    radius = 0.052 m on the small preset); beyond it, every episode ran to its step limit."""
    from dem_core.configuration.config import ConfigError, load_config
    from undulate_env.task import TaskSpec

    for target in (0.055, 0.06, -0.04):
        with pytest.raises(ValueError, match=r"^target_x: got .*; must be in \(start x, "
                           r"box\.length_x/2 - radius\] = \(-0\.04, 0\.052\] m"):  # fmt: skip
            TaskSpec(target_x=target, **KW)
        with pytest.raises(ConfigError, match=r"^intruder\.target_x: got "):
            load_config("small", {"intruder": {"target_x": target}})
    assert TaskSpec(target_x=0.052, **KW).target_x == 0.052
    load_config("small", {"intruder": {"target_x": 0.052}})


def test_task_keywords_are_spelled_out_once() -> None:
    """TaskSpec's fields are the env's task keywords: the constructor takes a TaskSpec (or its
    keywords), the vector env and the trainer take them from there, and the docstring's table
    documents each one."""
    import inspect
    import re

    from undulate_env.task import TaskSpec

    names = TaskSpec.argument_names()
    params = inspect.signature(GranularIntruderEnv.__init__).parameters
    assert list(params)[:2] == ["self", "task"] and "task_kwargs" in params
    documented = set(re.findall(r"^\s*\| `(\w+)`", GranularIntruderEnv.__doc__, flags=re.M))
    documented |= {"omega_max", "height"}  # rows listing two keywords: `omega_min`, `omega_max`
    assert set(names) <= documented
    spec = TaskSpec(**KW)
    assert spec.F0 == 0.8 and spec.target_x == spec.config.intruder.target_x
    assert TaskSpec(**{n: getattr(spec, n) for n in names}) == spec  # resolving is idempotent
    with pytest.raises(TypeError):
        GranularIntruderEnv(n_packing=2)
