"""A stable-baselines3 ``VecEnv`` over the batched GranularIntruder vector env.

SB3 expects its own conventions, which differ from Gymnasium's vector API: ``step_wait`` returns
``(obs, rewards, dones, infos)`` with ``infos`` a list of dicts; an env that finishes is reset at
once, ``obs`` holding its *first* new observation, and the last one of the finished episode is in
``infos[i]["terminal_observation"]``; ``infos[i]["TimeLimit.truncated"]`` tells a truncation
(time limit, or jam with ``truncate_on_jam``) from a termination (x_f reached), so that PPO
bootstraps correctly. Seeds come from :meth:`VecEnv.seed` (env i gets seed + i at the next
reset) and reset options from :meth:`VecEnv.set_options` (one dict for all envs, or one per env),
as for SB3's own vector envs.

The envs of the batch share one task and one vector env, so an attribute is either shared (the
same value for every index: ``task``, ``render_mode``, ...) or per env (``sim``: env i's
simulation, ``episode``: its episode bookkeeping); ``get_attr``, ``set_attr`` and ``env_method``
honour ``indices`` for both, and refuse to set a shared attribute for only some of the envs.

    from undulate_env.sb3 import make_sb3_vec_env
    venv = make_sb3_vec_env(num_envs=8, action_mode="frequency")
    model = stable_baselines3.PPO("MlpPolicy", venv)
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial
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

from .granular_intruder import EpisodeSummary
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
        n = venv.num_envs
        # the seed and the options of each env's next reset (SB3's seed() / set_options())
        self._next_seeds: list[int | None] = [None] * n
        self._next_options: list[dict[str, Any]] = [{} for _ in range(n)]
        self._started = False
        super().__init__(n, venv.single_observation_space, venv.single_action_space)

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds for the next reset: env i gets ``seed + i`` (a random base if None), as SB3."""
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
        self._next_seeds = [int(seed) + i for i in range(self.num_envs)]
        return list(self._next_seeds)

    def seed_each(self, seeds: list[int | None]) -> None:
        """Seeds for the next reset, one per env (SB3's ``seed(s)`` gives s, s + 1, ...): env i
        is reset with ``seeds[i]``, e.g. a held-out packing each."""
        if len(seeds) != self.num_envs:
            raise ValueError(f"seeds: got {len(seeds)}, need one per env ({self.num_envs})")
        self._next_seeds = [None if s is None else int(s) for s in seeds]

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Options for the next reset: one dict for every env, or a list of one per env."""
        if options is None:
            options = {}
        if isinstance(options, dict):
            options = [options] * self.num_envs
        if len(options) != self.num_envs:
            raise ValueError(f"options: got {len(options)}, need one per env ({self.num_envs})")
        self._next_options = [dict(o) if o else {} for o in options]

    # -------------------------------------------------------------- core API
    def reset(self) -> VecEnvObs:
        """Reset every env with its own seed and options. Envs with the same options are reset
        together; the first reset of the batch resets all of them with the first env's options,
        then every env whose options differ again with its own."""
        n = self.num_envs
        seeds, options = self._next_seeds, self._next_options
        groups: list[tuple[dict[str, Any], list[int]]] = []
        for i, opt in enumerate(options):
            for group_options, members in groups:
                if group_options == opt:
                    members.append(i)
                    break
            else:
                groups.append((opt, [i]))
        self.reset_infos = [{} for _ in range(n)]
        obs = None
        for k, (opt, members) in enumerate(groups):
            mask = np.zeros(n, dtype=np.bool_)
            if k == 0 and not self._started:
                mask[:] = True  # the batch's first reset must reset every env
            mask[members] = True
            group_seeds = [seeds[i] if mask[i] else None for i in range(n)]
            new_obs, infos = self.venv.reset(
                seed=None if all(s is None for s in group_seeds) else group_seeds,
                options={**opt, "reset_mask": mask},
            )
            self._started = True
            info_list = _unbatch_info(infos, n)
            obs = new_obs if obs is None else obs
            for i in np.flatnonzero(mask):
                obs[i] = new_obs[i]
                self.reset_infos[i] = info_list[i]
        self._next_seeds = [None] * n
        self._next_options = [{} for _ in range(n)]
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
            seeds = [self._next_seeds[i] if dones[i] else None for i in range(self.num_envs)]
            new_obs, reset_infos = self.venv.reset(
                seed=seeds, options={"reset_mask": np.asarray(dones, dtype=np.bool_)}
            )
            reset_list = _unbatch_info(reset_infos, self.num_envs)
            for i in np.flatnonzero(dones):
                obs[i] = new_obs[i]
                self.reset_infos[i] = reset_list[i]
                self._next_seeds[i] = None
        return obs, rewards.astype(np.float32), dones, info_list

    def close(self) -> None:
        self.venv.close()

    # -------------------------------------------------------------- attributes
    #: Per-env attributes: the vector env's list holding env i's one.
    PER_ENV = {"sim": "sims", "episode": "episodes"}

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, (int, np.integer)):
            indices = [int(indices)]
        out = [int(i) for i in indices]
        bad = [i for i in out if not 0 <= i < self.num_envs]
        if bad:
            raise IndexError(f"indices: {bad} outside [0, {self.num_envs})")
        return out

    def _owners(self, name: str, indices: VecEnvIndices) -> list[Any]:
        """The object holding ``name`` for each selected env: env i's own for a per-env
        attribute, the shared vector env otherwise."""
        target = self.venv.unwrapped
        if name in self.PER_ENV:
            rows = getattr(target, self.PER_ENV[name])
            return [rows[i] for i in self._indices(indices)]
        return [target for _ in self._indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name in self.PER_ENV:
            return self._owners(attr_name, indices)
        return [getattr(owner, attr_name) for owner in self._owners(attr_name, indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        if attr_name in self.PER_ENV:
            raise AttributeError(f"set_attr: {attr_name!r} is env state, not settable")
        if sorted(set(self._indices(indices))) != list(range(self.num_envs)):
            raise ValueError(
                f"set_attr: {attr_name!r} is shared by every env of the batch; set it for all "
                "envs (indices=None)"
            )
        setattr(self.venv.unwrapped, attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        """``method_name`` of each selected env's episode bookkeeping (``EpisodeLogic``) if it has
        one, called per env; else the shared vector env's, called once for all of them."""
        episodes = self._owners("episode", indices)
        if episodes and hasattr(episodes[0], method_name):
            return [getattr(ep, method_name)(*method_args, **method_kwargs) for ep in episodes]
        result = getattr(self.venv.unwrapped, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.venv.render_mode != "rgb_array":
            return [None for _ in range(self.num_envs)]
        return list(self.venv.render())


def _single_env(env_id: str, env_kwargs: dict[str, Any]) -> gym.Env:
    """One env of ``env_id`` whose every last step carries the episode summary (also when
    ``gym.make``'s TimeLimit ends it), as the batched env's do."""
    return EpisodeSummary(gym.make(env_id, **env_kwargs))


def make_sb3_vec_env(num_envs: int = 1, env_id: str = "GranularIntruder-v0",
                     **env_kwargs: Any) -> VecEnv:  # fmt: skip
    """The SB3 vector env of ``num_envs`` envs of ``env_id`` (episode limit and keyword
    defaults from the registration; ``"GranularIntruder-v1"`` for the v1 task): the batched
    vector env wrapped for SB3 where the id has one, else SB3's ``DummyVecEnv`` of single envs
    stepped in turn (``GranularIntruderUnknownMedium-v0`` and ``GranularIntruderUnknownForce-v0``,
    whose media are separate envs, with different grain counts, that cannot share one batch)."""
    import undulate_env  # noqa: F401  (registration)

    if gym.spec(env_id).vector_entry_point is None:
        from stable_baselines3.common.vec_env import DummyVecEnv

        return DummyVecEnv([partial(_single_env, env_id, env_kwargs) for _ in range(num_envs)])
    venv = gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode="disabled",
        **env_kwargs,
    )
    return GranularIntruderSB3VecEnv(venv)


__all__ = ["GranularIntruderSB3VecEnv", "make_sb3_vec_env"]
