"""A stable-baselines3 ``VecEnv`` over the batched GranularIntruder vector env.

SB3 expects its own conventions, which differ from Gymnasium's vector API: ``step_wait`` returns
``(obs, rewards, dones, infos)`` with ``infos`` a list of dicts; an env that finishes is reset at
once, ``obs`` holding its *first* new observation, and the last one of the finished episode is in
``infos[i]["terminal_observation"]``; ``infos[i]["TimeLimit.truncated"]`` tells a truncation
(time limit, or jam with ``truncate_on_jam``) from a termination (x_f reached), so that PPO
bootstraps correctly. Seeds come from :meth:`VecEnv.seed` (env i gets seed + i at the next
reset), as for SB3's own vector envs.

    from undulate_env.sb3 import make_sb3_vec_env
    venv = make_sb3_vec_env(num_envs=8, action_mode="frequency")
    model = stable_baselines3.PPO("MlpPolicy", venv)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from .vector import GranularIntruderVectorEnv


def _unbatch_info(infos: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Gymnasium's dict of arrays with ``_key`` masks -> one dict per env."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get(f"_{key}")
        if isinstance(value, dict):
            sub = _unbatch_info(value, n)
            for i in range(n):
                if mask is None or mask[i]:
                    out[i][key] = sub[i]
            continue
        for i in range(n):
            if mask is None or mask[i]:
                v = value[i]
                out[i][key] = v.item() if isinstance(v, np.generic) else v
    return out


class GranularIntruderSB3VecEnv(VecEnv):
    """SB3 adapter over a :class:`~undulate_env.vector.GranularIntruderVectorEnv`.

    The wrapped vector env must use ``autoreset_mode="disabled"``: the adapter resets finished
    envs itself in the same ``step_wait``, as SB3 requires. Attribute access (``get_attr``,
    ``set_attr``, ``env_method``) reaches the shared vector env (one value per env index).
    """

    def __init__(self, venv: GranularIntruderVectorEnv):
        if not isinstance(venv.unwrapped, GranularIntruderVectorEnv):
            raise TypeError(f"venv: expected a GranularIntruderVectorEnv, got {type(venv)}")
        if venv.unwrapped.autoreset_mode != AutoresetMode.DISABLED:
            raise ValueError(
                "venv: must be built with autoreset_mode='disabled' (the adapter resets "
                "finished envs itself); use make_sb3_vec_env()"
            )
        self.venv = venv
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def seed_each(self, seeds: list[int | None]) -> None:
        """Seeds for the next reset, one per env (SB3's ``seed(s)`` gives s, s + 1, ...): env i
        is reset with ``seeds[i]``, e.g. a held-out packing each."""
        if len(seeds) != self.num_envs:
            raise ValueError(f"seeds: got {len(seeds)}, need one per env ({self.num_envs})")
        self._seeds = [None if s is None else int(s) for s in seeds]

    # -------------------------------------------------------------- core API
    def _seed_arg(self) -> list[int | None] | None:
        seeds = list(self._seeds)
        return None if all(s is None for s in seeds) else seeds

    def reset(self) -> VecEnvObs:
        options = self._options[0] if self._options and self._options[0] else None
        obs, infos = self.venv.reset(seed=self._seed_arg(), options=options)
        self.reset_infos = _unbatch_info(infos, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        info_list = _unbatch_info(infos, self.num_envs)
        if dones.any():
            for i in np.flatnonzero(dones):
                info_list[i]["terminal_observation"] = obs[i].copy()
                info_list[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            obs = obs.copy()
            seeds = [self._seeds[i] if dones[i] else None for i in range(self.num_envs)]
            new_obs, reset_infos = self.venv.reset(
                seed=seeds, options={"reset_mask": np.asarray(dones, dtype=np.bool_)}
            )
            reset_list = _unbatch_info(reset_infos, self.num_envs)
            for i in np.flatnonzero(dones):
                obs[i] = new_obs[i]
                self.reset_infos[i] = reset_list[i]
                self._seeds[i] = None
        return obs, rewards.astype(np.float32), dones, info_list

    def close(self) -> None:
        self.venv.close()

    # -------------------------------------------------------------- attributes
    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        return self._get_indices(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        target = self.venv.unwrapped
        return [getattr(target, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv.unwrapped, attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        method = getattr(self.venv.unwrapped, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.venv.render_mode != "rgb_array":
            return [None for _ in range(self.num_envs)]
        return list(self.venv.render())


def make_sb3_vec_env(num_envs: int = 1, env_id: str = "GranularIntruder-v0",
                     **env_kwargs: Any) -> GranularIntruderSB3VecEnv:  # fmt: skip
    """``gym.make_vec(env_id, num_envs, ...)`` (episode limit and keyword defaults from the
    registration; ``"GranularIntruder-v1"`` for the v1 task) wrapped for SB3."""
    import undulate_env  # noqa: F401  (registration)

    venv = gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode="disabled",
        **env_kwargs,
    )
    return GranularIntruderSB3VecEnv(venv)


__all__ = ["GranularIntruderSB3VecEnv", "make_sb3_vec_env"]
