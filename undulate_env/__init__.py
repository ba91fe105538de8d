"""undulate_env: the GranularIntruder Gymnasium environments, their batched vector env and an
SB3 VecEnv adapter, on the :mod:`dem_core` DEM engine.

``import undulate_env`` registers ``GranularIntruder-v1`` (the task to use) and
``GranularIntruder-v0`` (kept unchanged for reproducibility; also reachable without the import as
``gym.make("undulate_env:GranularIntruder-v1")``), ``GranularIntruderUnknownMedium-v0``
(v1 in a packing fraction drawn per episode and not observed) and
``GranularIntruderUnknownForce-v0`` (v1 with its drive force F0 drawn per episode and not
observed), both :mod:`undulate_env.unknown_medium`:

    env = gym.make("GranularIntruder-v1")                       # single env, TimeLimit 250 steps
    envs = gym.make_vec("GranularIntruder-v1", num_envs=8)      # one Numba call steps all 8

v1 differs from v0 only in its keyword defaults (:data:`V1_DEFAULTS`): the reward is the
increment of the running progress per energy, whose episode return is the episode's
F0 (x_T - x_0) / (W+ + P0 T), with W+ the drive's work and P0 the resting cost; episodes start
from a driven state (a cached warm-up under the paper's sinusoid). See the env's docstring.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .granular_intruder import DEFAULT_MAX_EPISODE_STEPS, EpisodeSummary, GranularIntruderEnv
from .schedules import WAVEFORMS, Schedule, schedule_from_vector
from .unknown_medium import DRIVE_FORCES as UNKNOWN_FORCE_DRIVE_FORCES
from .unknown_medium import FORCE_REFERENCE as UNKNOWN_FORCE_REFERENCE
from .unknown_medium import FORCE_TASK_PACKING_FRACTIONS as UNKNOWN_FORCE_PACKING_FRACTIONS
from .unknown_medium import PACKING_FRACTIONS as UNKNOWN_MEDIUM_PACKING_FRACTIONS
from .unknown_medium import UnknownMediumEnv

ENV_ID_V0 = "GranularIntruder-v0"
ENV_ID = "GranularIntruder-v1"
#: v1 in a medium drawn per episode and not observed (undulate_env.unknown_medium).
UNKNOWN_MEDIUM_ENV_ID = "GranularIntruderUnknownMedium-v0"
#: v1 with the drive force F0 drawn per episode and not observed (undulate_env.unknown_medium).
UNKNOWN_FORCE_ENV_ID = "GranularIntruderUnknownForce-v0"
#: Episode length of GranularIntruder-v1 (control intervals; 250 x 2 ms = 0.5 s after the
#: 0.2 s warm-up: >= 3 periods of any omega >= 40 rad/s).
V1_MAX_EPISODE_STEPS = 250
#: The keyword defaults of GranularIntruder-v1 (the rest are GranularIntruderEnv's).
V1_DEFAULTS = {
    "reward_mode": "episode_ratio",
    "energy_measure": "drive_work",
    "warmup_time": 0.2,
}

for _id, _kwargs, _steps in (
    (ENV_ID_V0, {}, DEFAULT_MAX_EPISODE_STEPS),
    (ENV_ID, V1_DEFAULTS, V1_MAX_EPISODE_STEPS),
):
    if _id not in registry:
        register(
            id=_id,
            entry_point="undulate_env.granular_intruder:GranularIntruderEnv",
            vector_entry_point="undulate_env.vector:GranularIntruderVectorEnv",
            max_episode_steps=_steps,
            kwargs=dict(_kwargs),
        )
#: The keyword defaults of GranularIntruderUnknownForce-v0: v1's, at phi = 0.80, F0 drawn from
#: UNKNOWN_FORCE_DRIVE_FORCES and the observed forces in units of UNKNOWN_FORCE_REFERENCE.
UNKNOWN_FORCE_DEFAULTS = {
    **V1_DEFAULTS,
    "packing_fractions": UNKNOWN_FORCE_PACKING_FRACTIONS,
    "drive_forces": UNKNOWN_FORCE_DRIVE_FORCES,
    "observation_force_reference": UNKNOWN_FORCE_REFERENCE,
}
for _id, _kwargs in ((UNKNOWN_MEDIUM_ENV_ID, V1_DEFAULTS),
                     (UNKNOWN_FORCE_ENV_ID, UNKNOWN_FORCE_DEFAULTS)):  # fmt: skip
    if _id not in registry:
        # no vector entry point: the media's grain counts may differ (and each medium is its
        # own env), so make_vec builds a sync env of single envs
        register(
            id=_id,
            entry_point="undulate_env.unknown_medium:UnknownMediumEnv",
            max_episode_steps=V1_MAX_EPISODE_STEPS,
            kwargs=dict(_kwargs),
        )

__all__ = [
    "DEFAULT_MAX_EPISODE_STEPS",
    "ENV_ID",
    "ENV_ID_V0",
    "V1_DEFAULTS",
    "UNKNOWN_FORCE_DEFAULTS",
    "UNKNOWN_FORCE_DRIVE_FORCES",
    "UNKNOWN_FORCE_ENV_ID",
    "UNKNOWN_FORCE_PACKING_FRACTIONS",
    "UNKNOWN_FORCE_REFERENCE",
    "UNKNOWN_MEDIUM_ENV_ID",
    "UNKNOWN_MEDIUM_PACKING_FRACTIONS",
    "V1_MAX_EPISODE_STEPS",
    "WAVEFORMS",
    "EpisodeSummary",
    "GranularIntruderEnv",
    "Schedule",
    "UnknownMediumEnv",
    "schedule_from_vector",
]
