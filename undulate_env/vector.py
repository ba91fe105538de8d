"""Batched GranularIntruder-v0: N independent systems stepped by one parallel Numba call.

All N systems share the preset and packing fraction, hence the body count n; the kernel's input
bundles (:mod:`dem_core.engine.kernel`: state, bodies, workspace) are stacked with a leading env
axis (row e = env e), and :func:`dem_core.engine.kernel.advance_batch` loops ``numba.prange(N)``
over the rows, running the serial kernel with one strip on each, so the envs spread over all cores
without process overhead. Each env also gets a light
:class:`~dem_core.engine.simulation.Simulation` whose arrays *are* those row views; the observation,
reward and episode logic are then the single env's
(:class:`~undulate_env.episode.EpisodeLogic`), which is why the vector env reproduces N
single envs with the same seeds bit for bit.

Neighbour lists get one generous, equal capacity per env (``capacity_factor`` x n pairs, 12 x n by
default; a dense packing needs about 3 x n); a system that would need more raises
:class:`~dem_core.engine.simulation.SimulationError` naming the env, as does any guard error of the
core (NaN, overlap) - after which the vector env must be reset.

Autoreset follows Gymnasium 1.x: ``autoreset_mode="next_step"`` (the default, as Gymnasium's own
vector envs) returns the final observation of an episode with ``terminated`` or ``truncated``
set, and resets that env on the *next* ``step`` call, whose action for it is ignored and which
returns its first observation with reward 0 and both flags False. ``"same_step"`` resets at once
and puts the final observation and info in ``info["final_obs"]`` / ``info["final_info"]``;
``"disabled"`` leaves resetting to the caller (``reset(options={"reset_mask": mask})``).
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from dem_core import Bodies, Simulation, SimulationError, State
from dem_core.engine.kernel import (
    NEED_CAPACITY,
    OK,
    BodyArrays,
    Parameters,
    StateArrays,
    Workspace,
    advance_batch,
    allocate_workspace,
)
from dem_core.support.notices import announce_compile
from dem_core.support.schema import Flag, Integer, List, validate

from .episode import EpisodeLogic, validate_action
from .packings import choose_packing, packing_template, perturb, start_template
from .task import TaskSpec

_LIST_FIELDS = ("nbr_j", "nbr_xi")
#: Workspace arrays a packing carries over (the rest is scratch the kernel refills each call).
_CARRIED = ("is_large", "r_small_max", "stats")


class BatchRow(Simulation):
    """Env e's simulation in a vector env: its state, bodies and workspace are views of row e of
    the batch's stacked arrays, so it shows the env's current state (observables, rendering,
    :meth:`copy`). Only the vector env steps it: running it on its own, changing its strips or
    rebuilding its list would detach it from the batch, and raises instead."""

    def __init__(self, system, state: State, workspace: Workspace, env_index: int):
        self.env_index = int(env_index)
        super().__init__(system, state.x, state.y, state=state, workspace=workspace)

    def _refuse(self, what: str) -> RuntimeError:
        return RuntimeError(
            f"sims[{self.env_index}] is row {self.env_index} of a vector env's batch: it cannot "
            f"{what} on its own; step the vector env, or run a copy() of it"
        )

    def run(self, n_steps: int):
        raise self._refuse("be run")

    def build_neighbour_list(self) -> None:
        raise self._refuse("rebuild its neighbour list")

    @property
    def strips(self) -> int:
        return Simulation.strips.fget(self)

    @strips.setter
    def strips(self, value: int) -> None:
        if value != Simulation.strips.fget(self):
            raise self._refuse("change its strips")

    def copy(self) -> Simulation:
        """An independent, runnable Simulation with this row's bits (state and workspace)."""
        return Simulation(
            copy.deepcopy(self.system), None, None, state=copy.deepcopy(self.state),
            workspace=Workspace(*(a.copy() for a in self.workspace)),
        )  # fmt: skip


class BatchSimulationError(SimulationError):
    """A :class:`~dem_core.SimulationError` of env ``env_index`` of a vector env."""

    def __init__(self, message: str, *, env_index: int, step: int, bodies, value: float):
        super().__init__(message, step=step, bodies=bodies, value=value)
        self.env_index = int(env_index)


def _stacked(bundle, source, n_envs: int, capacity: int = 0):
    """A bundle of zeroed arrays shaped and typed like ``source``'s fields, with a leading env
    axis; the neighbour-list arrays get ``capacity`` rows."""
    arrays = []
    for name in bundle._fields:
        ref = getattr(source, name)
        shape = (capacity,) if name in _LIST_FIELDS else ref.shape
        arrays.append(np.zeros((n_envs, *shape), dtype=ref.dtype))
    return bundle(*arrays)


def _autoreset_mode(value: Any) -> AutoresetMode:
    if isinstance(value, AutoresetMode):
        return value
    names = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP,
             "disabled": AutoresetMode.DISABLED}  # fmt: skip
    key = str(value).lower().replace("-", "_")
    for mode in AutoresetMode:
        names[mode.value.lower()] = mode
    if key not in names:
        raise ValueError(f"autoreset_mode = {value!r}: must be one of {sorted(names)}")
    return names[key]


class GranularIntruderVectorEnv(VectorEnv):
    """N independent GranularIntruder-v0 systems stepped in one parallel Numba call.

    ``gym.make_vec("GranularIntruder-v0", num_envs=N, **env_kwargs)`` builds it (the registered
    ``vector_entry_point``; the spec's ``max_episode_steps``, 500, is passed on). Every keyword of
    :class:`~undulate_env.granular_intruder.GranularIntruderEnv` is accepted and applies to all
    N envs, plus ``autoreset_mode`` ("next_step" by default, "same_step", "disabled") and
    ``capacity_factor``. ``reset(seed=s)`` seeds env e with s + e (as Gymnasium's vector envs do),
    so env e follows ``GranularIntruderEnv().reset(seed=s + e)`` exactly. Observations are a
    float32 array (N, n_obs); infos are Gymnasium's dict of arrays with ``_key`` masks.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 30,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        capacity_factor: int = 12,
        render_mode: str | None = None,
        width: int = 512,
        height: int = 512,
        render_force_chains: bool = False,
        **env_kwargs: Any,
    ):
        num_envs = validate(Integer(1), num_envs, ValueError, "num_envs")
        capacity_factor = validate(Integer(1), capacity_factor, ValueError, "capacity_factor")
        width = validate(Integer(1), width, ValueError, "width")
        height = validate(Integer(1), height, ValueError, "height")
        render_force_chains = validate(Flag, render_force_chains, ValueError, "render_force_chains")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}: must be None or 'rgb_array'")
        self.num_envs = int(num_envs)
        self.task = TaskSpec(**env_kwargs)
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.render_force_chains = bool(render_force_chains)
        self.single_action_space = self.task.action_space()
        self.single_observation_space = self.task.observation_space()
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.observation_structure = self.task.observation_structure

        template = packing_template(self.task, 0)
        self._system0 = template.system
        n = template.system.n
        self.n_bodies = n
        self.capacity = int(capacity_factor) * n
        N = self.num_envs
        # The kernel's bundles with a leading env axis (row e = env e); one strip per env.
        self._state = _stacked(StateArrays, template.state, N, self.capacity)
        self._bodies = _stacked(BodyArrays, template.system.bodies, N)
        self._work = allocate_workspace(n, self.capacity, 1, n_envs=N)
        # every row steps at the task's time step (the packings keep the preset's)
        self._params = Parameters.of(self._system0)._replace(dt=self.task.time_step)
        self._codes = np.zeros(N, dtype=np.int64)
        self._done = np.zeros(N, dtype=np.int64)
        self.sims: list[BatchRow] = [self._make_view(e, template) for e in range(N)]
        self.episodes = [EpisodeLogic(self.task, self.task.max_episode_steps) for _ in range(N)]
        self._rngs: list[np.random.Generator | None] = [None] * N
        self._obs = np.zeros((N, self.task.observation_size), dtype=np.float32)
        self._needs_reset = np.ones(N, dtype=np.bool_)  # autoreset (next step) or not started
        self._started = False

    @property
    def state(self) -> StateArrays:
        """The envs' state arrays, stacked (row e = env e; :class:`dem_core.engine.kernel.
        StateArrays`). ``sims[e].state`` holds views of row e."""
        return self._state

    # -------------------------------------------------------------- views
    def _load(self, e: int, template: Simulation) -> None:
        """Copy a packing into row e, bit for bit."""
        st = template.state
        if template.system.n != self.n_bodies:
            raise ValueError(f"packing with {template.system.n} bodies, expected {self.n_bodies}")
        if template.system.intruder != self._system0.intruder:
            raise ValueError("all packings must have the intruder at the same index")
        n_pairs = st.n_pairs
        if n_pairs > self.capacity:
            raise SimulationError(
                f"env {e}: the packing lists {n_pairs} pairs, above the capacity "
                f"{self.capacity} (raise capacity_factor)", step=st.step, bodies=(), value=n_pairs,
            )  # fmt: skip
        for name, dst in self._state._asdict().items():
            src = getattr(st, name)
            if name in _LIST_FIELDS:
                dst[e, :n_pairs] = src[:n_pairs]
                dst[e, n_pairs:] = 0
            else:
                dst[e] = src
        for name, dst in self._bodies._asdict().items():
            dst[e] = getattr(template.system.bodies, name)
        work = self._work
        for name in _CARRIED:
            getattr(work, name)[e] = getattr(template.workspace, name)

    def _make_view(self, e: int, template: Simulation) -> BatchRow:
        """Row e loaded with ``template``, and its :class:`BatchRow` (which computes the row's
        wall candidates, as :class:`~dem_core.Simulation` does for any state)."""
        self._load(e, template)
        state = State(
            **{name: a[e] for name, a in self._state._asdict().items()},
            initial_mechanical=template.state.initial_mechanical,
        )
        system = dataclasses.replace(
            template.system,
            bodies=Bodies(**{name: a[e] for name, a in self._bodies._asdict().items()}),
            metadata=dict(template.system.metadata),
        )
        return BatchRow(system, state, self._work.row(e), e)

    # -------------------------------------------------------------- reset
    def _reset_env(
        self, e: int, seed: int | None, options: dict[str, Any] | None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._rngs[e], _ = seeding.np_random(int(seed))
        elif self._rngs[e] is None:
            self._rngs[e], _ = seeding.np_random()
        rng = self._rngs[e]
        k = choose_packing(self.task, rng, seed, options)
        sim = self.sims[e] = self._make_view(e, start_template(self.task, k))
        perturb(sim, self.task, rng)
        self.episodes[e].begin(sim, k)
        obs, info = self.episodes[e].observe(sim)
        self._obs[e] = obs
        self._needs_reset[e] = False
        return obs, info

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        N = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * N
        elif isinstance(seed, (list, tuple, np.ndarray)):
            seeds = list(validate(List(Integer(0, optional=True)), list(seed), ValueError, "seed"))
            if len(seeds) != N:
                raise ValueError(f"seed: a list must have num_envs = {N} entries, got {len(seeds)}")
        else:
            seed = validate(Integer(0), seed, ValueError, "seed")
            seeds = [seed + e for e in range(N)]
        super().reset(seed=seed if isinstance(seed, int) else None)
        options = dict(options) if options else {}
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(N, dtype=np.bool_)
        else:
            mask = np.asarray(mask)
            if mask.shape != (N,) or mask.dtype != np.bool_:
                raise ValueError(f"options['reset_mask']: must be a bool array of shape ({N},)")
            if not self._started and not mask.all():
                raise ValueError("options['reset_mask']: the first reset must reset every env")
        infos: dict[str, Any] = {}
        for e in np.flatnonzero(mask):
            _, info = self._reset_env(int(e), seeds[e], options)
            infos = self._add_info(infos, info, int(e))
        self._started = True
        return self._obs.copy(), infos

    # -------------------------------------------------------------- step
    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        if not self._started:
            raise RuntimeError("GranularIntruderVectorEnv: call reset() before step()")
        N = self.num_envs
        a = np.asarray(actions, dtype=np.float64)
        size = self.task.action_size
        if a.shape not in (((N,), (N, 1)) if size == 1 else ((N, size),)):
            raise ValueError(f"actions: expected shape ({N}, {size}), got {a.shape}")
        a = a.reshape(N, size)
        autoreset = self._needs_reset.copy()
        if self.autoreset_mode == AutoresetMode.DISABLED and autoreset.any():
            raise RuntimeError(
                f"envs {np.flatnonzero(autoreset).tolist()} have finished their episode: reset "
                "them first (reset(options={'reset_mask': mask}))"
            )
        active = ~autoreset
        for e in np.flatnonzero(active):
            value = validate_action(a[e], name=f"actions[{e}]", size=size)
            self.episodes[e].apply_action(self.sims[e], value)
        if active.any():
            self._advance(active)
        rewards = np.zeros(N)
        terminated = np.zeros(N, dtype=np.bool_)
        truncated = np.zeros(N, dtype=np.bool_)
        infos: dict[str, Any] = {}
        for e in range(N):
            if autoreset[e]:
                _, info = self._reset_env(e, None, None)
            else:
                obs, rewards[e], terminated[e], truncated[e], info = self.episodes[e].finish(
                    self.sims[e]
                )
                self._obs[e] = obs
                if terminated[e] or truncated[e]:
                    if self.autoreset_mode == AutoresetMode.SAME_STEP:
                        infos = self._add_info(
                            infos, {"final_obs": obs, "final_info": info}, e
                        )
                        _, info = self._reset_env(e, None, None)
                    else:
                        self._needs_reset[e] = True
            infos = self._add_info(infos, info, e)
        return self._obs.copy(), rewards, terminated, truncated, infos

    def _advance(self, active: np.ndarray) -> None:
        announce_compile([advance_batch])  # a fresh install compiles it on the first step
        advance_batch(
            active, self._codes, self._done, self._state, self._bodies, self._params, self._work,
            self.task.frame_skip,
        )  # fmt: skip
        for e in np.flatnonzero(self._codes != OK):
            code = int(self._codes[e])
            needed = int(self._work.err_i[e, 0])
            if code == NEED_CAPACITY:
                raise SimulationError(
                    f"env {e}: the neighbour list needs {needed} pairs, above the capacity "
                    f"{self.capacity} (raise capacity_factor); reset the vector env",
                    step=int(self._state.counters[e, 0]), bodies=(), value=float(needed),
                )  # fmt: skip
            try:
                self.sims[e].raise_error(code)
            except SimulationError as exc:
                raise BatchSimulationError(
                    f"env {e}: {exc}; reset the vector env", env_index=int(e), step=exc.step,
                    bodies=exc.bodies, value=exc.value,
                ) from exc  # fmt: skip

    # -------------------------------------------------------------- misc
    @property
    def dt(self) -> float:
        """Physical time per env step (s)."""
        return self.task.control_interval

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            gym.logger.warn("render() without render_mode; pass render_mode='rgb_array'")
            return None
        from .render import render_frame

        return tuple(
            render_frame(sim, self.width, self.height, force_chains=self.render_force_chains,
                         F0=self.task.F0)
            for sim in self.sims
        )  # fmt: skip


__all__ = ["BatchRow", "BatchSimulationError", "GranularIntruderVectorEnv"]
