"""Batched GranularIntruder-v0: N independent systems stepped by one parallel Numba call.

All N systems share the preset and packing fraction, hence the body count n; their arrays are
stacked into 2D arrays (row e = env e), and :func:`advance_batch` loops ``numba.prange(N)`` over
the rows, calling :func:`dem_core.integrator.advance` with one strip (serial) on each row's views,
so the envs spread over all cores without process overhead. Each env also gets a light
:class:`~dem_core.simulation.Simulation` whose arrays *are* those row views; the observation,
reward and episode logic are then the single env's
(:class:`~undulate_env.granular_intruder.EpisodeLogic`), which is why the vector env reproduces N
single envs with the same seeds bit for bit.

Neighbour lists get one generous, equal capacity per env (``capacity_factor`` x n pairs, 12 x n by
default; a dense packing needs about 3 x n); a system that would need more raises
:class:`~dem_core.simulation.SimulationError` naming the env, as does any guard error of the core
(NaN, overlap) - after which the vector env must be reset.

Autoreset follows Gymnasium 1.x: ``autoreset_mode="next_step"`` (the default, as Gymnasium's own
vector envs) returns the final observation of an episode with ``terminated`` or ``truncated``
set, and resets that env on the *next* ``step`` call, whose action for it is ignored and which
returns its first observation with reward 0 and both flags False. ``"same_step"`` resets at once
and puts the final observation and info in ``info["final_obs"]`` / ``info["final_info"]``;
``"disabled"`` leaves resetting to the caller (``reset(options={"reset_mask": mask})``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numba
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from dem_core import integrator as _k
from dem_core.config import basal_rule_index
from dem_core.jit import njit
from dem_core.jit_cache import guard
from dem_core.neighbors import build_wall_candidates
from dem_core.simulation import Simulation, SimulationError, State
from dem_core.system import Bodies

from .granular_intruder import (
    EpisodeLogic,
    choose_packing,
    packing_template,
    perturb,
    resolve_spec,
    validate_action,
)

_STATE_FIELDS = tuple(f.name for f in dataclasses.fields(State) if f.name != "initial_mechanical")
_BODY_FIELDS = tuple(f.name for f in dataclasses.fields(Bodies))
_LIST_FIELDS = ("nbr_j", "nbr_xi")
_SCRATCH = {
    # Simulation attribute: (per-env shape given n and capacity, dtype)
    "_start_b": (lambda n, c: (n + 1,), np.int64),
    "_nbr_j_b": (lambda n, c: (c,), np.int64),
    "_nbr_xi_b": (lambda n, c: (c,), np.float64),
    "_pair_i": (lambda n, c: (c,), np.int64),
    "_pair_j": (lambda n, c: (c,), np.int64),
    "_pair_const": (lambda n, c: (c, _k.PAIR_CONST_SIZE), np.float64),
    # one strip per env: no crossing pairs, so no partner slots or shares
    "_pair_slot": (lambda n, c: (c,), np.int64),
    "_in_start": (lambda n, c: (n + 1,), np.int64),
    "_in_m": (lambda n, c: (0,), np.int64),
    "_in_body": (lambda n, c: (0,), np.int64),
    "_share": (lambda n, c: (0, _k.SHARE_SIZE), np.float64),
    "_part": (lambda n, c: (1, _k.PART_SIZE), np.float64),
    "_strip_err_i": (lambda n, c: (1, 4), np.int64),
    "_strip_err_f": (lambda n, c: (1, 2), np.float64),
    "_fx": (lambda n, c: (n,), np.float64),
    "_fy": (lambda n, c: (n,), np.float64),
    "_tz": (lambda n, c: (n,), np.float64),
    "_visc": (lambda n, c: (5, n), np.float64),
    "_stats": (lambda n, c: (_k.STATS_SIZE,), np.int64),
    "_err_i": (lambda n, c: (4,), np.int64),
    "_err_f": (lambda n, c: (2,), np.float64),
    "_near_wall": (lambda n, c: (n,), np.int64),
    "_n_near": (lambda n, c: (1,), np.int64),
}


# fmt: off
@njit(parallel=True)
def advance_batch(
    active, codes, done,
    x, y, vx, vy, w, held, x_ref, y_ref, wall_xi, counters,
    start, nbr_j, nbr_xi, start_b, nbr_j_b, nbr_xi_b, pair_i, pair_j, pair_const,
    radius, height, mass, inertia, kind, mu_s, mu_d, fixed, is_large, r_small_max,
    pair_Ec, pair_g, pair_beta, pair_mu, wall_Ec, wall_g, wall_beta, wall_mu,
    has_walls, box, near_wall, n_near,
    dt, gravity, speed_threshold, basal_rule, spin_torque, max_overlap_ratio, skin,
    ext_fx, ext_fy, driven, drive,
    ledger, stats, err_i, err_f, fx, fy, tz, visc,
    pair_slot, in_start, in_m, in_body, share, part, strip_err_i, strip_err_f,
    n_steps,
):
    # fmt: on
    """Advance every active env (row) by ``n_steps`` with :func:`dem_core.integrator.advance`.

    ``codes[e]``, ``done[e]``: the return code and steps done of env e (OK, n_steps if inactive).
    """
    n_envs = x.shape[0]
    for e in numba.prange(n_envs):
        if not active[e]:
            codes[e] = _k.OK
            done[e] = n_steps
            continue
        code, d = _k.advance(
            x[e], y[e], vx[e], vy[e], w[e], held[e], x_ref[e], y_ref[e], wall_xi[e], counters[e],
            start[e], nbr_j[e], nbr_xi[e], start_b[e], nbr_j_b[e], nbr_xi_b[e], pair_i[e],
            pair_j[e], pair_const[e],
            radius[e], height[e], mass[e], inertia[e], kind[e], mu_s[e], mu_d[e], fixed[e],
            is_large[e], r_small_max[e],
            pair_Ec, pair_g, pair_beta, pair_mu, wall_Ec, wall_g, wall_beta, wall_mu,
            has_walls, box, near_wall[e], n_near[e],
            dt, gravity, speed_threshold, basal_rule, spin_torque, max_overlap_ratio, skin,
            ext_fx[e], ext_fy[e], driven, drive[e, 0], drive[e, 1], drive[e, 2],
            np.int64(drive[e, 3]),
            ledger[e], stats[e], err_i[e], err_f[e], fx[e], fy[e], tz[e], visc[e],
            1, pair_slot[e], in_start[e], in_m[e], in_body[e], share[e], part[e],
            strip_err_i[e], strip_err_f[e],
            n_steps,
        )
        codes[e] = code
        done[e] = d


guard([advance_batch])  # recompile when dem_core (the integrator it calls) changes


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
        if int(num_envs) != num_envs or int(num_envs) < 1:
            raise ValueError(f"num_envs = {num_envs!r}: must be an integer >= 1")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}: must be None or 'rgb_array'")
        self.num_envs = int(num_envs)
        self.task = resolve_spec(**env_kwargs)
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
        self._state = {}
        for name in _STATE_FIELDS:
            ref = getattr(template.state, name)
            shape = (self.capacity,) if name in _LIST_FIELDS else ref.shape
            self._state[name] = np.zeros((N, *shape), dtype=ref.dtype)
        self._bodies = {
            name: np.zeros((N, n), dtype=getattr(template.system.bodies, name).dtype)
            for name in _BODY_FIELDS
        }
        self._scratch = {
            name: np.zeros((N, *shape(n, self.capacity)), dtype=dtype)
            for name, (shape, dtype) in _SCRATCH.items()
        }
        self._is_large = np.zeros((N, n), dtype=np.bool_)
        self._r_small_max = np.zeros(N)
        self._codes = np.zeros(N, dtype=np.int64)
        self._done = np.zeros(N, dtype=np.int64)
        self.sims: list[Simulation] = [self._make_view(e, template) for e in range(N)]
        self.episodes = [EpisodeLogic(self.task, self.task.max_episode_steps) for _ in range(N)]
        self._rngs: list[np.random.Generator | None] = [None] * N
        self._obs = np.zeros((N, self.task.observation_size), dtype=np.float32)
        self._needs_reset = np.ones(N, dtype=np.bool_)  # autoreset (next step) or not started
        self._started = False

    # -------------------------------------------------------------- views
    def _load(self, e: int, template: Simulation) -> None:
        """Copy a packing into row e, bit for bit."""
        st = template.state
        if template.system.n != self.n_bodies:
            raise ValueError(f"packing with {template.system.n} bodies, expected {self.n_bodies}")
        if template.system.intruder != self._system0.intruder:
            raise ValueError("all packings must have the intruder at the same index")
        n_pairs = int(st.nbr_start[-1])
        if n_pairs > self.capacity:
            raise SimulationError(
                f"env {e}: the packing lists {n_pairs} pairs, above the capacity "
                f"{self.capacity} (raise capacity_factor)", step=st.step, bodies=(), value=n_pairs,
            )  # fmt: skip
        for name in _STATE_FIELDS:
            dst = self._state[name][e]
            src = getattr(st, name)
            if name in _LIST_FIELDS:
                dst[:n_pairs] = src[:n_pairs]
                dst[n_pairs:] = 0
            else:
                dst[...] = src
        for name in _BODY_FIELDS:
            self._bodies[name][e] = getattr(template.system.bodies, name)
        self._is_large[e] = template._is_large
        self._r_small_max[e] = template._r_small_max
        self._scratch["_stats"][e] = template._stats
        # the bodies that may touch a wall, as Simulation.__init__ computes them for a copy
        box = np.array(self._system0.box, dtype=np.float64)
        self._scratch["_n_near"][e, 0] = build_wall_candidates(
            self._state["x"][e], self._state["y"][e], self._bodies["radius"][e], box,
            self._system0.skin, self._scratch["_near_wall"][e],
        )  # fmt: skip
        sim = getattr(self, "sims", None)
        if sim is not None:
            view = self.sims[e]
            view.state.initial_mechanical = st.initial_mechanical
            view._r_small_max = float(template._r_small_max)
            view.system.metadata = dict(template.system.metadata)

    def _make_view(self, e: int, template: Simulation) -> Simulation:
        self._load(e, template)
        state = State(
            **{name: self._state[name][e] for name in _STATE_FIELDS},
            initial_mechanical=template.state.initial_mechanical,
        )
        system = dataclasses.replace(
            template.system,
            bodies=Bodies(**{name: self._bodies[name][e] for name in _BODY_FIELDS}),
            metadata=dict(template.system.metadata),
        )
        sim = Simulation(system, state.x, state.y, state=state)
        # Point the simulation's scratch at the batch rows (a hook: these attributes are private to
        # Simulation; never call sim.run() on a view, which could regrow and detach them).
        for name in _SCRATCH:
            setattr(sim, name, self._scratch[name][e])
        sim._is_large = self._is_large[e]
        sim._r_small_max = float(self._r_small_max[e])
        sim._box = np.array(self._system0.box, dtype=np.float64)
        return sim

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
        self._load(e, packing_template(self.task, k))
        sim = self.sims[e]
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
        super().reset(seed=seed if isinstance(seed, int) else None)
        N = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * N
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + e for e in range(N)]
        else:
            seeds = list(seed)
            if len(seeds) != N:
                raise ValueError(f"seed: a list must have num_envs = {N} entries, got {len(seeds)}")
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
        if a.shape not in ((N,), (N, 1)):
            raise ValueError(f"actions: expected shape ({N}, 1), got {a.shape}")
        a = a.reshape(N)
        autoreset = self._needs_reset.copy()
        if self.autoreset_mode == AutoresetMode.DISABLED and autoreset.any():
            raise RuntimeError(
                f"envs {np.flatnonzero(autoreset).tolist()} have finished their episode: reset "
                "them first (reset(options={'reset_mask': mask}))"
            )
        active = ~autoreset
        for e in np.flatnonzero(active):
            value = validate_action(a[e], name=f"actions[{e}]")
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
        s, c, st, b, sc = self._system0, self._system0.contacts, self._state, self._bodies, \
            self._scratch  # fmt: skip
        box = np.array(s.box, dtype=np.float64)
        rule = basal_rule_index(s.basal_rule, "system.basal_rule")
        advance_batch(
            active, self._codes, self._done,
            st["x"], st["y"], st["vx"], st["vy"], st["omega"], st["held"], st["x_ref"],
            st["y_ref"], st["wall_xi"], st["counters"],
            st["nbr_start"], st["nbr_j"], st["nbr_xi"], sc["_start_b"], sc["_nbr_j_b"],
            sc["_nbr_xi_b"], sc["_pair_i"], sc["_pair_j"], sc["_pair_const"],
            b["radius"], b["height"], b["mass"], b["inertia"], b["kind"], b["basal_static"],
            b["basal_dynamic"], b["fixed"], self._is_large, self._r_small_max,
            c.pair_Ec, c.pair_g, c.pair_beta, c.pair_mu, c.wall_Ec, c.wall_g, c.wall_beta,
            c.wall_mu,
            True, box, sc["_near_wall"], sc["_n_near"],
            s.dt, s.gravity, s.speed_threshold, rule, s.spin_torque, s.max_overlap_ratio, s.skin,
            st["ext_fx"], st["ext_fy"], s.intruder, st["drive"],
            st["ledger"], sc["_stats"], sc["_err_i"], sc["_err_f"], sc["_fx"], sc["_fy"],
            sc["_tz"], sc["_visc"],
            sc["_pair_slot"], sc["_in_start"], sc["_in_m"], sc["_in_body"], sc["_share"],
            sc["_part"], sc["_strip_err_i"], sc["_strip_err_f"],
            self.task.frame_skip,
        )  # fmt: skip
        for e in np.flatnonzero(self._codes != _k.OK):
            code = int(self._codes[e])
            if code == _k.NEED_CAPACITY:
                raise SimulationError(
                    f"env {e}: the neighbour list needs {int(sc['_err_i'][e, 0])} pairs, above "
                    f"the capacity {self.capacity} (raise capacity_factor); reset the vector env",
                    step=int(st["counters"][e, 0]), bodies=(), value=float(sc["_err_i"][e, 0]),
                )  # fmt: skip
            try:
                self.sims[e]._raise(code)
            except SimulationError as exc:
                err = SimulationError(
                    f"env {e}: {exc}; reset the vector env", step=exc.step, bodies=exc.bodies,
                    value=exc.value,
                )  # fmt: skip
                err.env_index = int(e)
                raise err from exc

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


__all__ = ["GranularIntruderVectorEnv", "advance_batch"]
