# ruff: noqa: E501  (the env docstring's Markdown tables)
"""GranularIntruderUnknownMedium-v0 and GranularIntruderUnknownForce-v0: GranularIntruder-v1 in a
medium drawn per episode and not observed, so that no single open-loop gait can be the best
everywhere. A medium is a (packing fraction, drive force F0) pair: the first task draws the
packing fraction, the second the actuator's strength F0."""

from __future__ import annotations

import math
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
#: The drive forces F0 drawn per episode by GranularIntruderUnknownForce-v0, N: an actuator
#: whose strength varies from run to run around the preset's 0.8 N. The best open-loop gait
#: changes with F0 (at 0.5 N a wider swing beats the unknown-medium task's robust schedule).
DRIVE_FORCES = (0.5, 0.8, 1.5)
#: The packing fractions of GranularIntruderUnknownForce-v0: one medium, the small preset's 0.80.
FORCE_TASK_PACKING_FRACTIONS = (0.80,)
#: The fixed unit F_ref of the observed forces and drive work of GranularIntruderUnknownForce-v0,
#: N: one unit for every drawn F0, so that the normalisation does not state which was drawn.
FORCE_REFERENCE = 0.8


class UnknownMediumEnv(gym.Env, EzPickle):
    r"""
    ## Description
    `GranularIntruder-v1` (see `undulate_env.GranularIntruderEnv`: the same intruder, drive,
    actions, reward and episode end), except that each episode is played in a medium drawn at
    reset, and the policy is not told which. A medium is a packing fraction φ from
    `packing_fractions` and a drive force F0 from `drive_forces`; every pair of the two is one
    medium, and the draw is uniform over the pairs.

    `GranularIntruderUnknownMedium-v0` draws φ from 0.79, 0.80, 0.805 (small preset) at the
    preset's F0 = 0.8 N. In that band the best open-loop gait changes with the medium: near 0.79
    the intruder moves fastest and cheapest under a constant push, near 0.805 a constant push
    stalls and a swinging force does better.

    `GranularIntruderUnknownForce-v0` plays φ = 0.80 and draws F0 from 0.5, 0.8, 1.5 N: a robot
    whose actuator strength varies from run to run (motor-strength randomisation). The best
    open-loop gait changes with F0 too: at 0.5 N a wider-swing schedule beats the one tuned at
    0.8 N on the mixture of packing fractions (`docs/unknown_force_headroom.md`).

    An open-loop schedule must be one schedule for all media; a closed-loop policy can sense the
    medium (its speed, its contacts, the local packing, the work the drive does) and adapt
    within the episode.

    ## Observation Space
    That of `GranularIntruder-v1` (15 numbers in `"angle"` mode), with its normalisations made
    the same for every medium, so that they do not give the medium away: the local packing
    fraction is observed as (φ_loc - φ_ref) / `packing_fraction_scale` with the fixed reference
    φ_ref = `packing_fraction_reference` (default 0.80), not the drawn φ; the force sectors,
    the `"amplitude"` mode's |F|, and the interval blocks' contact force and drive work are
    observed in units of the fixed F_ref = `observation_force_reference` (F_ref d_int for the
    work), not the drawn F0 (`GranularIntruderUnknownForce-v0`: 0.8 N). The reward and the
    episode summary keep the drawn F0: the return is F0 Δx / (W+ + P0 T) of that episode.
    `observe_interval=True` appends v1's interval blocks (contact force, the last interval's
    progress and drive work, t / T, the previous action, the applied schedule); `gym.make` keeps
    `max_episode_steps` for its `TimeLimit`, so give their T as `observation_horizon` (250, this
    task's episode length).

    ## Starting State
    The media are ordered (φ, F0) for φ in `packing_fractions`, for F0 in `drive_forces` (φ
    first). `reset(seed=s)` seeds the env's generator with s, draws the medium with one call
    `np_random.integers(n_media)` (its index in that order), and plays packing
    s % `n_packings` of it; the episode is then exactly `GranularIntruder-v1`'s
    `reset(seed=s)` with `packing_fraction=φ, F0=F0` (the same state, rewards and summary; the
    observed φ_loc differs by the constant (φ - φ_ref) / scale, and the observed forces and
    work by the factor F0 / F_ref). Without a seed, the draw of the medium is followed by one of
    the medium env's seed and one of the packing, from the same generator.
    `options={"packing_fraction": φ, "F0": f, "packing": k}` picks the medium and the packing;
    one of φ and f alone draws the other (the same single call, over the media that match).
    `info["packing_fraction"]` (every step) and, where F0 is drawn (`drive_forces` given),
    `info["F0"]` name the drawn medium, as `episode_summary()` does, for analysis; they are not
    part of the observation, and a policy that reads them is no longer solving this task.

    ## Arguments
    Every keyword of `GranularIntruder-v1` but `packing_fraction` (and `F0` where `drive_forces`
    is given), plus:

    | Parameter | Type | Default | Description |
    |-----------|------|---------|-------------|
    | `packing_fractions` | **sequence of float** | `(0.79, 0.80, 0.805)` (`UnknownForce`: `(0.80,)`) | the packing fractions drawn at reset, each a key of the preset's packings table |
    | `packing_fraction_reference` | **float** | `0.80` | φ_ref of the observed local packing fraction |
    | `drive_forces` | **sequence of float** | `None` (`UnknownForce`: `(0.5, 0.8, 1.5)`) | the drive forces F0 drawn at reset, N (distinct, > 0); None: the task's one F0 (the `F0` keyword, else the preset's), and a given `F0` is refused with them |
    | `observation_force_reference` | **float** | F0 (with `drive_forces`: the preset's F0; `UnknownForce`: `0.8`) | F_ref, N: the unit of the observed forces, amplitude and (times d_int) drive work, the same for every medium |

    There is no batched vector env: the media have different grain counts, so `gym.make_vec`
    builds Gymnasium's synchronous vector env of single envs.

    ## Version History
    * `GranularIntruderUnknownForce-v0`: Initial version (F0 from 0.5, 0.8, 1.5 N at φ = 0.80
      on the small preset, observed forces in units of 0.8 N; v1's defaults).
    * `GranularIntruderUnknownMedium-v0`: Initial version (φ from 0.79, 0.80, 0.805 on the
      small preset; v1's defaults).
    """

    metadata = GranularIntruderEnv.metadata

    def __init__(
        self,
        packing_fractions: Sequence[float] = PACKING_FRACTIONS,
        packing_fraction_reference: float = PACKING_FRACTION_REFERENCE,
        drive_forces: Sequence[float] | None = None,
        *,
        render_mode: str | None = None,
        **task_kwargs: Any,
    ):
        """``packing_fractions``, ``drive_forces``: the media drawn at reset (every pair);
        ``packing_fraction_reference``: the observation's fixed phi reference; the other
        keywords are those of the v1 task (:class:`~undulate_env.task.TaskSpec`) and rendering,
        applied to every medium."""
        EzPickle.__init__(self, packing_fractions, packing_fraction_reference, drive_forces,
                          render_mode=render_mode, **task_kwargs)  # fmt: skip
        render = {k: task_kwargs.pop(k) for k in ("width", "height", "render_force_chains")
                  if k in task_kwargs}  # fmt: skip
        tasks = medium_tasks(packing_fractions, packing_fraction_reference, drive_forces,
                             **task_kwargs)  # fmt: skip
        #: The media by (packing fraction, F0), in the order of the draw.
        self.media: dict[tuple[float, float], GranularIntruderEnv] = {
            (task.packing_fraction, task.F0): GranularIntruderEnv(
                task=task, render_mode=render_mode, **render)
            for task in tasks
        }  # fmt: skip
        first = next(iter(self.media.values()))
        self.packing_fractions = tuple(dict.fromkeys(phi for phi, _ in self.media))
        self.drive_forces = tuple(dict.fromkeys(f0 for _, f0 in self.media))
        self._force_drawn = drive_forces is not None  # info and summary name F0 where drawn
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
    def F0(self) -> float:
        """The drive force of the running episode, N."""
        return self._current.task.F0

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

    def _medium_info(self) -> dict[str, float]:
        """What names the running episode's medium in info and summary (for analysis)."""
        if self._force_drawn:
            return {"packing_fraction": self.packing_fraction, "F0": self.F0}
        return {"packing_fraction": self.packing_fraction}

    def _pick(self, opts: dict[str, Any]) -> tuple[float, float]:
        """The medium of this episode: the options' or one uniform draw over those matching."""
        phi, force = opts.pop("packing_fraction", None), opts.pop("F0", None)
        if phi is not None and float(phi) not in self.packing_fractions:
            raise ValueError(f"options['packing_fraction']: got {phi!r}; must be one of this "
                             f"env's packing_fractions {list(self.packing_fractions)}")  # fmt: skip
        if force is not None and float(force) not in self.drive_forces:
            raise ValueError(f"options['F0']: got {force!r}; must be one of this env's "
                             f"drive_forces {list(self.drive_forces)}")  # fmt: skip
        matching = [key for key in self.media if (phi is None or key[0] == float(phi))
                    and (force is None or key[1] == float(force))]  # fmt: skip
        if phi is not None and (force is not None or len(self.drive_forces) == 1):
            return matching[0]  # named: no draw (GranularIntruderUnknownMedium-v0's rule)
        return matching[int(self.np_random.integers(len(matching)))]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        seed = validate(Integer(0, optional=True), seed, ValueError, "seed")
        super().reset(seed=seed)
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"options: got {shown(options)}; must be a mapping or None")
        opts = dict(options or {})
        self._current = self.media[self._pick(opts)]
        # with a seed, the episode is v1's reset(seed=s) in the medium; without, the packing and
        # the medium env's own generator are drawn from this env's
        sub_seed = seed if seed is not None else int(self.np_random.integers(2**31 - 1))
        if seed is None and opts.get("packing") is None:
            opts["packing"] = int(self.np_random.integers(self.task.n_packings))
        obs, info = self._current.reset(seed=sub_seed, options=opts or None)
        return obs, {**info, **self._medium_info()}

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self._current.step(action)
        return obs, reward, terminated, truncated, {**info, **self._medium_info()}

    def render(self):
        return self._current.render()

    def episode_summary(self) -> dict[str, Any]:
        """The running episode's summary so far, with its medium's ``packing_fraction`` (and
        ``F0`` where it is drawn)."""
        return {**self._current.episode_summary(), **self._medium_info()}

    def close(self) -> None:
        for env in self.media.values():
            env.close()


#: UnknownMediumEnv's own keywords (the others are the task's, TaskSpec's).
MEDIUM_KEYWORDS = ("packing_fractions", "packing_fraction_reference", "drive_forces")


def medium_tasks(
    packing_fractions: Sequence[float] = PACKING_FRACTIONS,
    packing_fraction_reference: float = PACKING_FRACTION_REFERENCE,
    drive_forces: Sequence[float] | None = None,
    **task_kwargs: Any,
) -> list[TaskSpec]:
    """The task of every medium of :class:`UnknownMediumEnv` with these keywords, in the order
    of the draw (phi first, then F0), validated as the env validates them (a ValueError naming
    the keyword) without building any simulation."""
    if "packing_fraction" in task_kwargs:
        raise ValueError("packing_fraction: not a keyword of this task (the medium is drawn "
                         "per episode); give packing_fractions, a sequence of them")
    if drive_forces is not None and task_kwargs.get("F0") is not None:
        raise ValueError(f"F0: got {task_kwargs['F0']!r} with drive_forces = {drive_forces!r}; "
                         "the force is drawn per episode from drive_forces: give one of F0 "
                         "and drive_forces")  # fmt: skip
    phis = _media(packing_fractions, "packing_fractions")
    common = {**task_kwargs, "packing_fraction_reference": packing_fraction_reference}
    if drive_forces is None:
        return [TaskSpec(**common, packing_fraction=phi) for phi in phis]
    forces = _media(drive_forces, "drive_forces")
    common.pop("F0", None)  # None: the drawn force replaces it
    if common.get("observation_force_reference") is None:
        # one unit for every force: the task's own F0 had no force been drawn (the preset's)
        common["observation_force_reference"] = TaskSpec(**common, packing_fraction=phis[0]).F0
    return [TaskSpec(**common, packing_fraction=phi, F0=force) for phi in phis for force in forces]


def _media(values: Any, name: str) -> tuple[float, ...]:
    """The media of keyword ``name`` (``packing_fractions`` or ``drive_forces``) as distinct
    floats: packing fractions in (0, 1), forces positive and finite; a ValueError naming
    ``name`` otherwise."""
    what = ("packing fractions (keys of the preset's packings table)"
            if name == "packing_fractions" else "drive forces F0, N")  # fmt: skip
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
        raise ValueError(f"{name}: got {values!r}; must be a non-empty sequence of {what}")
    out = []
    for v in values:
        number = not isinstance(v, bool) and isinstance(v, (int, float))
        if name == "packing_fractions" and not (number and 0.0 < float(v) < 1.0):
            raise ValueError(f"{name}: got {v!r} in {list(values)}; each must be a number in "
                             "(0, 1), a key of the preset's packings table")  # fmt: skip
        if name == "drive_forces" and not (number and 0.0 < float(v) < math.inf):
            raise ValueError(f"{name}: got {v!r} in {list(values)}; each must be a finite "
                             "number > 0 (N)")  # fmt: skip
        out.append(float(v))
    if len(set(out)) != len(out):
        raise ValueError(f"{name}: got {list(values)}; the media must be distinct")
    return tuple(out)


__all__ = ["DRIVE_FORCES", "FORCE_REFERENCE", "FORCE_TASK_PACKING_FRACTIONS", "MEDIUM_KEYWORDS",
           "PACKING_FRACTIONS", "PACKING_FRACTION_REFERENCE", "UnknownMediumEnv", "medium_tasks"]
