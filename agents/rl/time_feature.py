"""The remaining time of a fixed-horizon episode as one more observation (``time_feature: true``).

sb3-contrib's :class:`~sb3_contrib.common.wrappers.TimeFeatureWrapper` appends 1 - t / T to a
single env's observation (t: the env steps of the episode so far, T: the episode limit), so that
the critic of a time-capped episode can tell how much return is left. :class:`VecTimeFeature` is
the same for every env of an SB3 vector env, the batched one included (whose envs cannot be
wrapped one by one): the same numbers in the same dtype, also in the ``terminal_observation`` of
a finished episode. A model trained with the feature is replayed with it: :func:`wrap_env` (one
env), :func:`time_feature` (a batch stepped together from its reset) or :class:`VecTimeFeature`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper


def time_feature(step: int, max_steps: int, dtype: Any = np.float32) -> np.ndarray:
    """1 - step / max_steps as TimeFeatureWrapper computes it (a 0-d array of ``dtype``)."""
    return np.array(1 - (int(step) / int(max_steps)), dtype=dtype)


def with_time(space: spaces.Box) -> spaces.Box:
    """``space`` with the feature's [0, 1] appended (TimeFeatureWrapper's bounds)."""
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise TypeError(f"time_feature: needs a 1-D Box observation space, got {space}")
    low = np.concatenate((space.low, [0.0])).astype(space.dtype)
    high = np.concatenate((space.high, [1.0])).astype(space.dtype)
    return spaces.Box(low=low, high=high, dtype=space.dtype)


class VecTimeFeature(VecEnvWrapper):
    """TimeFeatureWrapper(env, max_steps) for each env of ``venv`` (1 - t / max_steps appended)."""

    def __init__(self, venv: Any, max_steps: int):
        if int(max_steps) < 1:
            raise ValueError(f"max_steps: got {max_steps!r}; must be an integer >= 1")
        super().__init__(venv, observation_space=with_time(venv.observation_space))
        self.max_steps = int(max_steps)
        self.dtype = venv.observation_space.dtype
        self.steps = np.zeros(venv.num_envs, dtype=np.int64)

    def _append(self, obs: np.ndarray) -> np.ndarray:
        feature = np.array([time_feature(s, self.max_steps, self.dtype) for s in self.steps])
        return np.concatenate((obs, feature[:, None]), axis=1).astype(self.dtype, copy=False)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.steps[:] = 0
        return self._append(obs)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self.steps += 1
        for i in np.flatnonzero(dones):
            last = infos[i].get("terminal_observation")
            if last is not None:
                feature = time_feature(self.steps[i], self.max_steps, self.dtype)
                infos[i]["terminal_observation"] = np.append(last, feature)
        self.steps[np.asarray(dones, dtype=bool)] = 0  # the new episode's first observation
        return self._append(obs), rewards, dones, infos


def wrap_env(env: Any, max_steps: int) -> Any:
    """One env with the feature: sb3-contrib's TimeFeatureWrapper with T = ``max_steps`` (an
    env made by ``gym.make`` gets its TimeLimit's, the same limit)."""
    from sb3_contrib.common.wrappers import TimeFeatureWrapper

    return TimeFeatureWrapper(env, max_steps=int(max_steps))


__all__ = ["VecTimeFeature", "time_feature", "with_time", "wrap_env"]
