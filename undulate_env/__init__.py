"""undulate_env: the GranularIntruder-v0 Gymnasium environment, its batched vector env and an
SB3 VecEnv adapter, on the :mod:`dem_core` DEM engine.

``import undulate_env`` registers ``GranularIntruder-v0`` (also reachable without the import as
``gym.make("undulate_env:GranularIntruder-v0")``):

    env = gym.make("GranularIntruder-v0")                       # single env, TimeLimit 500 steps
    envs = gym.make_vec("GranularIntruder-v0", num_envs=8)      # one Numba call steps all 8
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .granular_intruder import DEFAULT_MAX_EPISODE_STEPS, EpisodeSummary, GranularIntruderEnv

ENV_ID = "GranularIntruder-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="undulate_env.granular_intruder:GranularIntruderEnv",
        vector_entry_point="undulate_env.vector:GranularIntruderVectorEnv",
        max_episode_steps=DEFAULT_MAX_EPISODE_STEPS,
    )

__all__ = ["DEFAULT_MAX_EPISODE_STEPS", "ENV_ID", "EpisodeSummary", "GranularIntruderEnv"]
