# ruff: noqa: E501  (the env docstring's Markdown tables)
"""GranularIntruderUnknownMedium-v0: GranularIntruder-v1 in a medium drawn per episode and not
observed, so that no single open-loop gait can be the best everywhere."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import EzPickle

from dem_core.support.schema import Integer, shown, validate

from .granular_intruder import GranularIntruderEnv
from .task import TaskSpec

#: The packing fractions drawn per episode (the registered default): the band of the small
#: preset's packings table in which the intruder still moves. At 0.79 the constant push beats
#: the swinging gaits; at 0.805 it is the worst of them.
PACKING_FRACTIONS = (0.79, 0.80, 0.805)
#: The fixed reference of the observed local packing fraction, (phi_loc - 0.80) / scale: one
#: reference for every medium, so the observation does not state which medium was drawn.
PACKING_FRACTION_REFERENCE = 0.80


class UnknownMediumEnv(gym.Env, EzPickle):
    r"""
    ## Description
    `GranularIntruder-v1` (see `undulate_env.GranularIntruderEnv`: the same intruder, drive,
    actions, reward and episode end), except that each episode is played in a medium drawn at
    reset: the packing fraction φ is drawn uniformly from `packing_fractions` (default
    0.79, 0.80, 0.805 on the small preset), and the policy is not told which. In that band the
    best open-loop gait changes with the medium: near 0.79 the intruder moves fastest and
    cheapest under a constant push, near 0.805 a constant push stalls and a swinging force does
    better. An open-loop schedule must be one schedule for all of them; a closed-loop policy can
    sense the medium (its speed, its contacts, the local packing) and adapt within the episode.

    ## Observation Space
    That of `GranularIntruder-v1` (15 numbers in `"angle"` mode), with one change: the local
    packing fraction is observed as (φ_loc - φ_ref) / `packing_fraction_scale` with the fixed
    reference φ_ref = `packing_fraction_reference` (default 0.80), not the drawn φ, so that
    the observation does not give the medium away. `observe_interval=True` appends v1's
    interval blocks (contact force, the last interval's progress and drive work, t / T, the
    previous action, the applied schedule); `gym.make` keeps `max_episode_steps` for its
    `TimeLimit`, so give their T as `observation_horizon` (250, this task's episode length).

    ## Starting State
    `reset(seed=s)` draws φ from the env's generator seeded by s and plays packing
    s % `n_packings` of that φ; the episode is then exactly `GranularIntruder-v1`'s
    `reset(seed=s)` with `packing_fraction=φ` (the same state, rewards and summary; only the
    observed φ_loc differs by the constant (φ - φ_ref) / scale). `options={"packing_fraction":
    φ, "packing": k}` picks the medium and the packing. `info["packing_fraction"]` (every step)
    names the drawn medium, for analysis; it is not part of the observation, and a policy that
    reads it is no longer solving this task.

    ## Arguments
    Every keyword of `GranularIntruder-v1` but `packing_fraction`, plus:

    | Parameter | Type | Default | Description |
    |-----------|------|---------|-------------|
    | `packing_fractions` | **sequence of float** | `(0.79, 0.80, 0.805)` | the media drawn at reset, each a key of the preset's packings table |
    | `packing_fraction_reference` | **float** | `0.80` | φ_ref of the observed local packing fraction |

    There is no batched vector env: the media have different grain counts, so `gym.make_vec`
    builds Gymnasium's synchronous vector env of single envs.

    ## Version History
    * v0: Initial version (φ from 0.79, 0.80, 0.805 on the small preset; v1's defaults).
    """

    metadata = GranularIntruderEnv.metadata

    def __init__(
        self,
        packing_fractions: Sequence[float] = PACKING_FRACTIONS,
        packing_fraction_reference: float = PACKING_FRACTION_REFERENCE,
        *,
        render_mode: str | None = None,
        **task_kwargs: Any,
    ):
        """``packing_fractions``: the media drawn at reset; ``packing_fraction_reference``: the
        observation's fixed phi reference; the other keywords are those of the v1 task
        (:class:`~undulate_env.task.TaskSpec`) and rendering, applied to every medium."""
        if "packing_fraction" in task_kwargs:
            raise ValueError("packing_fraction: not a keyword of this task (the medium is drawn "
                             "per episode); give packing_fractions, a sequence of them")
        EzPickle.__init__(self, packing_fractions, packing_fraction_reference,
                          render_mode=render_mode, **task_kwargs)  # fmt: skip
        phis = _media(packing_fractions)
        render = {k: task_kwargs.pop(k) for k in ("width", "height", "render_force_chains")
                  if k in task_kwargs}  # fmt: skip
        self.media: dict[float, GranularIntruderEnv] = {}
        for phi in phis:
            task = TaskSpec(**task_kwargs, packing_fraction=phi,
                            packing_fraction_reference=packing_fraction_reference)  # fmt: skip
            self.media[task.packing_fraction] = GranularIntruderEnv(
                task=task, render_mode=render_mode, **render)
        first = next(iter(self.media.values()))
        self.packing_fractions = tuple(self.media)
        self.render_mode = first.render_mode
        self.action_space = first.action_space
        self.observation_space = first.observation_space
        self.observation_structure = first.observation_structure
        self._current = first

    # ------------------------------------------------------------------ the drawn medium
    @property
    def packing_fraction(self) -> float:
        """The medium of the running episode (its packing fraction)."""
        return self._current.task.packing_fraction

    @property
    def task(self) -> TaskSpec:
        """The running episode's task (that of its medium)."""
        return self._current.task

    @property
    def sim(self):
        """The running episode's simulation."""
        return self._current.sim

    @property
    def episode(self):
        return self._current.episode

    @property
    def dt(self) -> float:
        return self._current.dt

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        seed = validate(Integer(0, optional=True), seed, ValueError, "seed")
        super().reset(seed=seed)
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"options: got {shown(options)}; must be a mapping or None")
        opts = dict(options or {})
        phi = opts.pop("packing_fraction", None)
        if phi is None:
            phi = self.packing_fractions[int(self.np_random.integers(len(self.packing_fractions)))]
        elif float(phi) not in self.media:
            raise ValueError(f"options['packing_fraction']: got {phi!r}; must be one of this "
                             f"env's packing_fractions {list(self.packing_fractions)}")  # fmt: skip
        self._current = self.media[float(phi)]
        # with a seed, the episode is v1's reset(seed=s) at phi; without, the packing and the
        # medium env's own generator are drawn from this env's
        sub_seed = seed if seed is not None else int(self.np_random.integers(2**31 - 1))
        if seed is None and opts.get("packing") is None:
            opts["packing"] = int(self.np_random.integers(self.task.n_packings))
        obs, info = self._current.reset(seed=sub_seed, options=opts or None)
        return obs, {**info, "packing_fraction": self.packing_fraction}

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self._current.step(action)
        return obs, reward, terminated, truncated, {**info,
                                                     "packing_fraction": self.packing_fraction}

    def render(self):
        return self._current.render()

    def episode_summary(self) -> dict[str, Any]:
        """The running episode's summary so far, with its medium's ``packing_fraction``."""
        return {**self._current.episode_summary(), "packing_fraction": self.packing_fraction}

    def close(self) -> None:
        for env in self.media.values():
            env.close()


def _media(values: Any) -> tuple[float, ...]:
    """The media as distinct floats (a ValueError naming ``packing_fractions`` otherwise)."""
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
        raise ValueError(f"packing_fractions: got {values!r}; must be a non-empty sequence of "
                         "packing fractions (keys of the preset's packings table)")  # fmt: skip
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 < float(v) < 1.0:
            raise ValueError(f"packing_fractions: got {v!r} in {list(values)}; each must be a "
                             "number in (0, 1), a key of the preset's packings table")  # fmt: skip
        out.append(float(v))
    if len(set(out)) != len(out):
        raise ValueError(f"packing_fractions: got {list(values)}; the media must be distinct")
    return tuple(out)


__all__ = ["PACKING_FRACTIONS", "PACKING_FRACTION_REFERENCE", "UnknownMediumEnv"]
