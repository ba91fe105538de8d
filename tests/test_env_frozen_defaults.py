"""The registered envs are frozen: with their default keywords, a short rollout's observations,
rewards, info and episode summary are bit for bit those recorded in
``tests/data/frozen_defaults.npz``, which was written by :func:`record` from the code *before*
the opt-in observation extras (``observe_interval``) and the ``"dinkelbach"`` reward were added.

An opt-in keyword must leave the defaults' path alone; a failure here means a default changed.
Re-record only for a deliberate change of the physics or of a registered task (and say so in the
commit): ``UNDULATE_CACHE_DIR=$(mktemp -d) python -c "import sys; sys.path.insert(0, 'tests');
import test_env_frozen_defaults as t; t.record()"`` (a fresh cache, as the tests use).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import undulate_env
from undulate_env import UNKNOWN_MEDIUM_ENV_ID

DATA = Path(__file__).resolve().parent / "data" / "frozen_defaults.npz"
STEPS = 6
#: The base of the residual recipe (the tuned best schedule of docs/leaderboard.md).
RESIDUAL = {
    "action_mode": "schedule_residual",
    "residual_schedule": {"omega": 371.9511362438406, "amplitude": 0.7373674289094443,
                          "bias": -0.031027082633191816, "waveform": "triangle"},
    "residual_scale": 0.1, "omega_min": 40.0, "omega_max": 500.0,
}  # fmt: skip
#: Per-step actions: zero, inside the box, clipped, and back.
ANGLE_ACTIONS = [[0.0], [0.4], [-0.7], [1.5], [-2.0], [0.1]]
RESIDUAL_ACTIONS = [[0.0, 0.0, 0.0], [0.5, -0.3, 0.2], [2.0, 0.0, -2.0], [-1.0, 1.0, 0.1],
                    [0.0, 0.0, 0.0], [0.3, 0.3, -0.3]]  # fmt: skip
#: name: (env id, keywords, actions, seed)
CASES: dict[str, tuple[str, dict[str, Any], list[list[float]], int]] = {
    "v0": ("GranularIntruder-v0", {}, ANGLE_ACTIONS, 0),
    "v1": ("GranularIntruder-v1", {}, ANGLE_ACTIONS, 0),
    "unknown_medium_residual": (UNKNOWN_MEDIUM_ENV_ID, RESIDUAL, RESIDUAL_ACTIONS, 1),
}


def _numbers(prefix: str, mapping: dict[str, Any], out: dict[str, list]) -> None:
    for key, value in mapping.items():
        if isinstance(value, (bool, int, float, str, np.floating, np.integer)):
            out.setdefault(f"{prefix}.{key}", []).append(value)


def rollout(name: str, **extra: Any) -> dict[str, np.ndarray]:
    """The recorded quantities of case ``name`` (``extra``: keywords added to the case's)."""
    env_id, kwargs, actions, seed = CASES[name]
    env = gym.make(env_id, **kwargs, **extra)
    obs, info = env.reset(seed=seed)
    out: dict[str, list] = {"obs": [obs], "reward": []}
    _numbers("reset_info", info, out)
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(np.array(action, dtype=np.float32))
        out["obs"].append(obs)
        out["reward"].append(reward)
        _numbers("info", info, out)
        assert not (terminated or truncated)
    _numbers("summary", env.unwrapped.episode_summary(), out)
    return {key: np.array(values) for key, values in out.items()}


def record() -> None:  # pragma: no cover - run by hand, see the module docstring
    arrays = {f"{name}/{key}": value for name in CASES for key, value in rollout(name).items()}
    np.savez_compressed(DATA, **arrays)


@pytest.fixture(scope="module")
def recorded() -> dict[str, np.ndarray]:
    with np.load(DATA) as data:
        return {key: data[key] for key in data.files}


@pytest.mark.parametrize("name", list(CASES))
def test_default_rollouts_are_bitwise_the_recorded_ones(name, recorded) -> None:
    assert undulate_env.V1_DEFAULTS == {"reward_mode": "episode_ratio",
                                        "energy_measure": "drive_work", "warmup_time": 0.2}
    now = rollout(name)
    before = {key.split("/", 1)[1]: v for key, v in recorded.items() if key.startswith(name + "/")}
    assert sorted(now) == sorted(before)  # no info or summary key added or dropped
    for key, value in before.items():
        assert now[key].dtype == value.dtype, key
        np.testing.assert_array_equal(now[key], value, err_msg=key)
    assert math.isfinite(float(now["reward"].sum()))
