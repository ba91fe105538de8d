"""The wrapper that puts the episode summary into the last step's info under ``gym.make``.

``gym.make("GranularIntruder-v0", max_episode_steps=N)`` truncates with Gymnasium's
``TimeLimit(N)``, which the env cannot see (the env's spec carries no limit), so the env alone
could not know that step N is the last. The registration adds :class:`EpisodeSummary` outside the
``TimeLimit``: when an episode ends (terminated or truncated, by the env or by the time limit) and
the env gave no ``episode_summary``, it adds the env's :meth:`episode_summary` (outcome
"jammed" or "truncated") and ``is_success``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.utils import RecordConstructorArgs


class EpisodeSummary(gym.Wrapper, RecordConstructorArgs):
    """Adds ``info["episode_summary"]`` at the end of every episode (see the module docstring)."""

    def __init__(self, env: gym.Env) -> None:
        RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if (terminated or truncated) and "episode_summary" not in info:
            info = dict(info)
            info["episode_summary"] = self.env.unwrapped.episode_summary()
            info["is_success"] = bool(info["episode_summary"]["outcome"] == "reached")
        return obs, reward, terminated, truncated, info


__all__ = ["EpisodeSummary"]
