# ruff: noqa: E501  (the env docstring's Markdown tables, as in Gymnasium's Swimmer-v5)
"""GranularIntruder-v0: steer a steel disk through a dense granular monolayer (Gymnasium 1.x).

The physics is :mod:`dem_core`; this module is a thin layer: it maps actions onto the drive,
builds the observation from :mod:`dem_core.observables` (in Numba), books the reward from the
core's energy ledger and keeps the episode's bookkeeping. :class:`EpisodeLogic` is shared with
the batched vector env (:mod:`undulate_env.vector`), which steps many systems in one Numba call.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from dem_core import integrator as _k
from dem_core.cache import cache_path, cached_packing, resolve_packing_fraction
from dem_core.config import SimulationConfig, check_basal_rule, load_config
from dem_core.jam import JAMMED, REACHED, TIME_CAP, JamDetector
from dem_core.jit import njit
from dem_core.jit_cache import guard
from dem_core.observables import circle_box_area, neighbourhood_kernel
from dem_core.simulation import Simulation

ACTION_MODES = ("angle", "frequency", "amplitude")
REWARD_MODES = ("progress_per_energy", "lagrangian")
#: Mode defaults of (progress_per_energy_weight, forward_reward_weight, energy_cost_weight).
REWARD_DEFAULTS = {"progress_per_energy": (1.0, 0.0, 0.0), "lagrangian": (0.0, 1.0, 0.1)}
#: Episode length used by the registration (control intervals; 500 x 2 ms = 1 s physical time).
DEFAULT_MAX_EPISODE_STEPS = 500
#: Number of contact-force sectors in the observation.
N_SECTORS = 8
_DISSIPATION = slice(_k.BASAL, _k.COULOMB_SLIP + 1)


# ---------------------------------------------------------------------------------- arguments
@dataclass(frozen=True)
class TaskSpec:
    """The constructor arguments, resolved and validated (shared by the single and vector env)."""

    config: SimulationConfig
    packing_fraction: float
    F0: float
    action_mode: str
    omega_min: float
    omega_max: float
    omega: float
    frame_skip: int
    reward_mode: str
    progress_per_energy_weight: float
    forward_reward_weight: float
    energy_cost_weight: float
    dissipation_floor: float
    velocity_scale: float
    packing_fraction_scale: float
    n_packings: int
    reset_noise_scale: float
    jam_window: float
    jam_distance: float
    truncate_on_jam: bool
    max_episode_steps: int | None
    exclude_current_positions_from_observation: bool
    cache_dir: str | None
    target: float

    # -------------------------------------------------------------- derived quantities
    @property
    def time_step(self) -> float:
        return float(self.config.time_step)

    @property
    def control_interval(self) -> float:
        """Physical time per env step, s (``frame_skip`` x dt)."""
        return self.frame_skip * self.time_step

    @property
    def intruder_diameter(self) -> float:
        return float(self.config.intruder.diameter)

    @property
    def x_start(self) -> float:
        return float(self.config.intruder.start[0])

    @property
    def target_x(self) -> float:
        """x_f, m (the preset's, unless overridden by the ``target_x`` argument)."""
        return self.target

    @property
    def half_width_y(self) -> float:
        return 0.5 * float(self.config.box.length_y)

    @property
    def energy_floor(self) -> float:
        """E_floor = dissipation_floor x F0 x d_int, J (added to E_diss in the reward)."""
        return self.dissipation_floor * self.F0 * self.intruder_diameter

    @property
    def jam_steps(self) -> int:
        return max(1, int(math.ceil(self.jam_window / self.control_interval - 1e-9)))

    @property
    def drive_size(self) -> int:
        return 2 if self.action_mode == "angle" else 3

    @property
    def observation_structure(self) -> dict[str, int]:
        return {
            "x_progress": 0 if self.exclude_current_positions_from_observation else 1,
            "y_position": 1,
            "velocity": 2,
            "drive": self.drive_size,
            "packing_fraction": 1,
            "coordination_number": 1,
            "force_sectors": N_SECTORS,
        }

    @property
    def observation_size(self) -> int:
        return sum(self.observation_structure.values())

    def observation_space(self) -> spaces.Box:
        n = self.observation_size
        return spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float32)

    def action_space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)


def _finite(name: str, value: Any, *, positive: bool = False, non_negative: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: must be a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} = {value!r}: must be finite")
    if positive and v <= 0.0:
        raise ValueError(f"{name} = {value!r}: must be > 0")
    if non_negative and v < 0.0:
        raise ValueError(f"{name} = {value!r}: must be >= 0")
    return v


def resolve_spec(
    preset: str | Mapping[str, Any] | SimulationConfig = "small",
    config_overrides: Mapping[str, Any] | None = None,
    packing_fraction: float | None = None,
    F0: float | None = None,
    action_mode: str = "angle",
    omega_min: float = 1.0,
    omega_max: float = 1000.0,
    omega: float | None = None,
    frame_skip: int = 625,
    reward_mode: str = "progress_per_energy",
    progress_per_energy_weight: float | None = None,
    forward_reward_weight: float | None = None,
    energy_cost_weight: float | None = None,
    dissipation_floor: float = 1e-3,
    velocity_scale: float = 0.1,
    packing_fraction_scale: float = 0.02,
    n_packings: int = 8,
    reset_noise_scale: float = 0.0,
    jam_window: float = 0.2,
    jam_distance: float = 0.1,
    truncate_on_jam: bool = False,
    max_episode_steps: int | None = None,
    exclude_current_positions_from_observation: bool = True,
    cache_dir: str | None = None,
    target_x: float | None = None,
    basal_rule: str | None = None,
) -> TaskSpec:
    """Validate the env's keyword arguments (see the env docstring) into a :class:`TaskSpec`."""
    if isinstance(preset, SimulationConfig):
        cfg = preset
        if config_overrides:
            raise ValueError("config_overrides: only with a preset name, path or mapping")
    else:
        cfg = load_config(preset, config_overrides)
    if basal_rule is not None:  # packings are then prepared (and cached) under this rule too
        rule = check_basal_rule(basal_rule, "basal_rule")
        cfg = dataclasses.replace(
            cfg, basal_friction=dataclasses.replace(cfg.basal_friction, rule=rule)
        )
    if cfg.box is None or cfg.intruder is None:
        raise ValueError("preset: needs a box and an intruder")
    phi = resolve_packing_fraction(cfg, packing_fraction)
    F0 = _finite("F0", cfg.drive.F0 if F0 is None else F0, positive=True)
    if action_mode not in ACTION_MODES:
        raise ValueError(f"action_mode = {action_mode!r}: must be one of {ACTION_MODES}")
    omega_min = _finite("omega_min", omega_min, positive=True)
    omega_max = _finite("omega_max", omega_max, positive=True)
    if omega_max <= omega_min:
        raise ValueError(f"omega_max = {omega_max!r}: must be > omega_min = {omega_min!r}")
    omega = _finite("omega", cfg.drive.omega if omega is None else omega, non_negative=True)
    if action_mode == "frequency":
        omega = min(max(omega, omega_min), omega_max)
    if int(frame_skip) != frame_skip or int(frame_skip) < 1:
        raise ValueError(f"frame_skip = {frame_skip!r}: must be an integer >= 1")
    if reward_mode not in REWARD_MODES:
        raise ValueError(f"reward_mode = {reward_mode!r}: must be one of {REWARD_MODES}")
    d_ppe, d_fwd, d_en = REWARD_DEFAULTS[reward_mode]
    w_ppe = _finite(
        "progress_per_energy_weight",
        d_ppe if progress_per_energy_weight is None else progress_per_energy_weight,
    )
    w_fwd = _finite("forward_reward_weight", d_fwd if forward_reward_weight is None else
                    forward_reward_weight)  # fmt: skip
    w_en = _finite("energy_cost_weight", d_en if energy_cost_weight is None else
                   energy_cost_weight)  # fmt: skip
    if int(n_packings) != n_packings or int(n_packings) < 1:
        raise ValueError(f"n_packings = {n_packings!r}: must be an integer >= 1")
    x0 = float(cfg.intruder.start[0])
    target = _finite("target_x", cfg.intruder.target_x if target_x is None else target_x)
    if not x0 < target < 0.5 * cfg.box.length_x:
        raise ValueError(
            f"target_x = {target!r}: must lie between the start x = {x0!r} and the wall "
            f"x = {0.5 * cfg.box.length_x!r}"
        )
    if max_episode_steps is not None and (
        int(max_episode_steps) != max_episode_steps or int(max_episode_steps) < 1
    ):
        raise ValueError(f"max_episode_steps = {max_episode_steps!r}: must be None or >= 1")
    return TaskSpec(
        config=cfg,
        packing_fraction=float(phi),
        F0=F0,
        action_mode=action_mode,
        omega_min=omega_min,
        omega_max=omega_max,
        omega=omega,
        frame_skip=int(frame_skip),
        reward_mode=reward_mode,
        progress_per_energy_weight=w_ppe,
        forward_reward_weight=w_fwd,
        energy_cost_weight=w_en,
        dissipation_floor=_finite("dissipation_floor", dissipation_floor, positive=True),
        velocity_scale=_finite("velocity_scale", velocity_scale, positive=True),
        packing_fraction_scale=_finite(
            "packing_fraction_scale", packing_fraction_scale, positive=True
        ),  # fmt: skip
        n_packings=int(n_packings),
        reset_noise_scale=_finite("reset_noise_scale", reset_noise_scale, non_negative=True),
        jam_window=_finite("jam_window", jam_window, positive=True),
        jam_distance=_finite("jam_distance", jam_distance, non_negative=True),
        truncate_on_jam=bool(truncate_on_jam),
        max_episode_steps=None if max_episode_steps is None else int(max_episode_steps),
        exclude_current_positions_from_observation=bool(exclude_current_positions_from_observation),
        cache_dir=None if cache_dir is None else str(cache_dir),
        target=target,
    )


# ---------------------------------------------------------------------------------- packings
_TEMPLATES: dict[str, Simulation] = {}


def packing_template(spec: TaskSpec, index: int) -> Simulation:
    """The cached packing number ``index`` (its seed) for ``spec``; do not modify it.

    Loaded through :func:`dem_core.cache.cached_packing` (built and saved on first use) and kept in
    memory for the life of the process, so a reset copies arrays instead of reading a file.
    """
    key = str(cache_path(spec.config, spec.packing_fraction, index, cache_dir=spec.cache_dir))
    sim = _TEMPLATES.get(key)
    if sim is None:
        sim = cached_packing(spec.config, spec.packing_fraction, index, cache_dir=spec.cache_dir)
        if sim.system.intruder < 0 or sim.system.box is None:
            raise ValueError(f"packing {key}: needs an intruder and walls")
        _TEMPLATES[key] = sim
    return sim


def choose_packing(spec: TaskSpec, rng: np.random.Generator, seed: int | None, options) -> int:
    """Packing index: ``options["packing"]`` if given, else ``seed % n_packings``, else drawn."""
    if options and options.get("packing") is not None:
        k = int(options["packing"])
        if not 0 <= k < spec.n_packings:
            raise ValueError(f"options['packing'] = {k}: must be in [0, {spec.n_packings})")
        return k
    if seed is not None:
        return int(seed) % spec.n_packings
    return int(rng.integers(spec.n_packings))


def perturb(sim: Simulation, spec: TaskSpec, rng: np.random.Generator) -> None:
    """Add U(-s, s) m/s to every free body's velocity components (s = reset_noise_scale)."""
    s = spec.reset_noise_scale
    if s <= 0.0:
        return
    n = sim.system.n
    free = sim.system.bodies.fixed == 0
    sim.state.vx += np.where(free, rng.uniform(-s, s, n), 0.0)
    sim.state.vy += np.where(free, rng.uniform(-s, s, n), 0.0)


# ---------------------------------------------------------------------------------- observation
# fmt: off
@njit
def observation_kernel(
    x, y, vx, vy, w, radius, height, mass, kind, fixed, is_large, r_small_max, skin, stale,
    start, nbr_j, nbr_xi, wall_xi,
    pair_Ec, pair_g, pair_beta, pair_mu, wall_Ec, wall_g, wall_beta, wall_mu, box, dt,
    intruder, include_x, x_start, target_x, half_ly, v_scale, phase, extra, has_extra,
    phi_nominal, phi_scale, d_int, F0, n_sectors,
):
    # fmt: on
    """The observation vector (float32) and (phi_local, Z, n_grain_contacts)."""
    cx = x[intruder]
    cy = y[intruder]
    r_phi = 2.5 * d_int
    area = circle_box_area(cx, cy, r_phi, box[0], box[1], box[2], box[3])
    phi, z, nc, sectors = neighbourhood_kernel(
        x, y, vx, vy, w, radius, height, mass, kind, fixed, is_large, r_small_max, skin, stale,
        start, nbr_j, nbr_xi, wall_xi,
        pair_Ec, pair_g, pair_beta, pair_mu, wall_Ec, wall_g, wall_beta, wall_mu, True, box, dt,
        cx, cy, r_phi, area, 2.0 * d_int, 2.5 * d_int, n_sectors,
    )
    size = 1 + 2 + 2 + 1 + 1 + n_sectors + (1 if include_x else 0) + (1 if has_extra else 0)
    out = np.empty(size, dtype=np.float32)
    m = 0
    if include_x:
        out[m] = (cx - x_start) / (target_x - x_start)
        m += 1
    out[m] = cy / half_ly
    out[m + 1] = vx[intruder] / v_scale
    out[m + 2] = vy[intruder] / v_scale
    out[m + 3] = math.cos(phase)
    out[m + 4] = math.sin(phase)
    m += 5
    if has_extra:
        out[m] = extra
        m += 1
    out[m] = (phi - phi_nominal) / phi_scale
    out[m + 1] = z / 6.0
    m += 2
    for s in range(n_sectors):
        out[m + s] = sectors[s] / F0
    return out, phi, z, nc


guard([observation_kernel])  # recompile when dem_core (its callees) changes


def observe(sim: Simulation, spec: TaskSpec) -> tuple[np.ndarray, float, float, int]:
    """``(observation, local packing fraction, coordination number, grain-grain contacts)``."""
    st, b, c, s = sim.state, sim.system.bodies, sim.system.contacts, sim.system
    phase = sim.drive_phase()
    if spec.action_mode == "frequency":
        omega = max(float(st.drive[1]), spec.omega_min)
        extra = 2.0 * math.log(omega / spec.omega_min) / math.log(
            spec.omega_max / spec.omega_min
        ) - 1.0
    elif spec.action_mode == "amplitude":
        extra = float(st.drive[0]) / spec.F0
    else:
        extra = 0.0
    obs, phi, z, nc = observation_kernel(
        st.x, st.y, st.vx, st.vy, st.omega, b.radius, b.height, b.mass, b.kind, b.fixed,
        sim.is_large, sim.r_small_max, s.skin, int(st.counters[1]),
        st.nbr_start, st.nbr_j, st.nbr_xi, st.wall_xi,
        c.pair_Ec, c.pair_g, c.pair_beta, c.pair_mu, c.wall_Ec, c.wall_g, c.wall_beta, c.wall_mu,
        sim.box_array, s.dt, s.intruder, not spec.exclude_current_positions_from_observation,
        spec.x_start, spec.target_x, spec.half_width_y, spec.velocity_scale, phase, extra,
        spec.action_mode != "angle", spec.packing_fraction, spec.packing_fraction_scale,
        spec.intruder_diameter, spec.F0, N_SECTORS,
    )  # fmt: skip
    return obs, float(phi), float(z), int(nc)


# ---------------------------------------------------------------------------------- actions
def validate_action(action: Any, name: str = "action") -> float:
    """The single action value; ValueError naming it if it is NaN/inf or of the wrong shape."""
    a = np.asarray(action, dtype=np.float64)
    if a.size != 1:
        raise ValueError(f"{name}: expected shape (1,), got {a.shape}")
    value = float(a.reshape(-1)[0])
    if not math.isfinite(value):
        raise ValueError(f"{name} = {a.tolist()!r}: must be finite (got {value!r})")
    return value


# ---------------------------------------------------------------------------------- episode
class EpisodeLogic:
    """Per-episode bookkeeping of one system: drive from actions, reward, termination, info."""

    def __init__(self, spec: TaskSpec, max_episode_steps: int | None = None):
        self.spec = spec
        self.max_episode_steps = max_episode_steps
        self.packing_seed = -1
        self.elapsed_steps = 0

    # -------------------------------------------------------------- reset
    def begin(self, sim: Simulation, packing_seed: int) -> dict[str, Any]:
        """Start an episode on ``sim`` (a fresh copy of a packing): drive on at phase 0 (force
        along +x), ledger and position recorded as the episode's origin."""
        spec = self.spec
        omega = 0.0 if spec.action_mode == "angle" else spec.omega
        sim.set_drive(F0=spec.F0, omega=omega, phase=0.0)
        self.packing_seed = int(packing_seed)
        self.elapsed_steps = 0
        self.n_clipped = 0
        self.x0, self.y0 = sim.intruder_position
        self.ledger0 = sim.state.ledger.copy()
        self.path_length = 0.0
        self.reached_time: float | None = None
        self.t0 = sim.time
        # Time in control steps, so the window is exactly jam_steps long (dem_core.jam).
        self._jam = JamDetector(spec.jam_steps, spec.jam_distance * spec.intruder_diameter)
        self._jam.reset(0, self.x0)
        self.jammed = False
        self._clipped = False
        self._before: tuple[float, float, np.ndarray] | None = None
        return self._state_info(sim)

    # -------------------------------------------------------------- step
    def apply_action(self, sim: Simulation, value: float) -> None:
        """Clip a validated action to [-1, 1] and set the drive; remember the pre-step state."""
        spec = self.spec
        a = min(max(value, -1.0), 1.0)
        self._clipped = a != value
        self.n_clipped += int(self._clipped)
        if spec.action_mode == "angle":
            sim.set_drive(F0=spec.F0, omega=0.0, phase=0.5 * math.pi * a)
        elif spec.action_mode == "frequency":
            omega = spec.omega_min * (spec.omega_max / spec.omega_min) ** (0.5 * (a + 1.0))
            if omega != sim.state.drive[1]:
                sim.set_drive(omega=omega)  # the phase carries on: the force does not jump
        else:
            amplitude = spec.F0 * 0.5 * (a + 1.0)
            if amplitude != sim.state.drive[0]:
                sim.set_drive(F0=amplitude)
        x, y = sim.intruder_position
        self._before = (x, y, sim.state.ledger.copy())

    def finish(self, sim: Simulation) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """After ``frame_skip`` steps: observation, reward, terminated, truncated, info."""
        spec = self.spec
        if self._before is None:
            raise RuntimeError("finish() called without apply_action()")
        x_b, y_b, ledger_b = self._before
        self._before = None
        self.elapsed_steps += 1
        x, y = sim.intruder_position
        dx, dy = x - x_b, y - y_b
        self.path_length += math.hypot(dx, dy)
        d_ledger = sim.state.ledger - ledger_b
        w_diss = float(d_ledger[_DISSIPATION].sum())
        d_int, F0 = spec.intruder_diameter, spec.F0
        r_ppe = spec.progress_per_energy_weight * F0 * dx / (max(w_diss, 0.0) + spec.energy_floor)
        r_fwd = spec.forward_reward_weight * dx / d_int
        r_en = -spec.energy_cost_weight * w_diss / (F0 * d_int)
        reward = r_ppe + r_fwd + r_en

        jammed = self._jam.update(self.elapsed_steps, x)
        self.jammed = jammed
        terminated = bool(x >= spec.target_x)
        if terminated and self.reached_time is None:
            self.reached_time = sim.time - self.t0
        truncated = False
        if not terminated:
            if jammed and spec.truncate_on_jam:
                truncated = True
            if self.max_episode_steps is not None and self.elapsed_steps >= self.max_episode_steps:
                truncated = True

        obs, info = self.observe(sim)
        dt_env = spec.control_interval
        info.update(
            x_velocity=dx / dt_env,
            y_velocity=dy / dt_env,
            progress=dx / d_int,
            reward_progress_per_energy=r_ppe,
            reward_forward=r_fwd,
            reward_energy=r_en,
            drive_work=float(d_ledger[_k.DRIVE_WORK]),
            dissipated_energy=w_diss,
            dissipated_basal=float(d_ledger[_k.BASAL]),
            dissipated_normal_damping=float(d_ledger[_k.NORMAL_DAMPING]),
            dissipated_tangential_damping=float(d_ledger[_k.TANGENTIAL_DAMPING]),
            dissipated_coulomb_slip=float(d_ledger[_k.COULOMB_SLIP]),
            dissipation_floor=spec.energy_floor,
            action_clipped=bool(self._clipped),
            n_clipped_actions=int(self.n_clipped),
            jammed=jammed,
        )
        if terminated or truncated:
            outcome = REACHED if terminated else (JAMMED if jammed else TIME_CAP)
            info["episode_summary"] = self.summary(sim, outcome)
            info["is_success"] = bool(terminated)
        return obs, float(reward), terminated, truncated, info

    # -------------------------------------------------------------- info
    def observe(self, sim: Simulation) -> tuple[np.ndarray, dict[str, Any]]:
        obs, phi, z, nc = observe(sim, self.spec)
        info = self._state_info(sim)
        info.update(local_packing_fraction=phi, coordination_number=z, grain_contacts=nc)
        return obs, info

    def _state_info(self, sim: Simulation) -> dict[str, Any]:
        x, y = sim.intruder_position
        vx, vy = sim.intruder_velocity
        fx, fy = sim.drive_force()
        e_t, e_r = sim.kinetic_energy()
        return {
            "x_position": x,
            "y_position": y,
            "distance_from_start": math.hypot(x - self.x0, y - self.y0),
            "intruder_vx": vx,
            "intruder_vy": vy,
            "time": sim.time - self.t0,
            "drive_phase": sim.drive_phase(),
            "drive_omega": float(sim.state.drive[1]),
            "drive_amplitude": float(sim.state.drive[0]),
            "drive_fx": float(fx),
            "drive_fy": float(fy),
            "kinetic_energy": float(e_t + e_r),
            "packing_seed": self.packing_seed,
            "elapsed_steps": self.elapsed_steps,
        }

    def outcome_now(self, sim: Simulation) -> str:
        """REACHED, JAMMED (by the detector, now) or TIME_CAP (:mod:`dem_core.jam`)."""
        if self.reached_time is not None:
            return REACHED
        return JAMMED if self.jammed else TIME_CAP

    def summary(self, sim: Simulation, outcome: str) -> dict[str, Any]:
        """Episode-level metrics (docs/model.md §11): transit time, progress, energy, outcome."""
        x, y = sim.intruder_position
        total = sim.state.ledger - self.ledger0
        w_diss = float(total[_DISSIPATION].sum())
        t = self.reached_time if self.reached_time is not None else sim.time - self.t0
        net = x - self.x0
        return {
            "outcome": outcome,
            "transit_time": float(t),
            "net_progress": float(net),
            "path_length": float(self.path_length),
            "mean_velocity": float(net / t) if t > 0 else 0.0,
            "total_dissipated_energy": w_diss,
            "total_drive_work": float(total[_k.DRIVE_WORK]),
            "progress_per_energy": float(
                self.spec.F0 * net / (max(w_diss, 0.0) + self.spec.energy_floor)
            ),
            "n_clipped_actions": int(self.n_clipped),
            "elapsed_steps": int(self.elapsed_steps),
            "basal_rule": self.spec.config.basal_friction.rule,
        }


# ---------------------------------------------------------------------------------- the env
class GranularIntruderEnv(gym.Env, EzPickle):
    r"""
    ## Description
    A steel disk (the *intruder*, d_int = 16 mm) lies in a dense monolayer of soft bidisperse
    polyurethane disks (4 and 5 mm) that slide with static/dynamic basal friction on a glass plate,
    in a box with frictional walls: the system of Carvalho & Franklin, *Phys. Rev. E* **113**,
    055422 (2026), simulated by the `dem_core` DEM engine. A force of fixed magnitude F0 pushes the
    intruder, F = |F0 cos θ| i + F0 sin θ j (the paper's Eq. 3 with a general phase θ), and the goal is
    to bring it from its start to the line x = x_f while dissipating as little energy as possible.
    The paper's policy is the sinusoid θ = ω t; here the agent sets the force direction, or the
    oscillation frequency, every control interval.

    The default preset `small` is a reduced domain (120 mm x 80 mm, about 490 grains, start
    x = -40 mm, x_f = +40 mm), **not** the paper's configuration; `preset="paper"` gives the
    paper's 400 mm x 400 mm box with the Table III grain counts (about 8400 bodies, about 17x slower
    per step; each of its packings takes 10-20 s to prepare the first time, then loads from the
    cache).

    ## Action Space
    The action space is a `Box(-1, 1, (1,), float32)`; its meaning depends on `action_mode`:

    | Num | action_mode   | Action                     | Control Min | Control Max | Maps to                                                 |
    |-----|---------------|----------------------------|-------------|-------------|---------------------------------------------------------|
    | 0   | `"angle"`     | force direction            | -1          | 1           | θ = a π/2 ∈ [-π/2, π/2], ω = 0, magnitude F0 (rad)      |
    | 0   | `"frequency"` | oscillation frequency      | -1          | 1           | ω = ω_min (ω_max/ω_min)^((a+1)/2) (rad/s, log scale)    |
    | 0   | `"amplitude"` | force magnitude            | -1          | 1           | \|F\| = F0 (a+1)/2 at the fixed `omega` (N)             |

    In `"frequency"` and `"amplitude"` modes the phase θ is integrated continuously
    (dθ/dt = ω), so a change of ω or of |F| never makes the force direction jump; with ω held
    constant the drive is exactly the paper's sinusoid θ = ω t. Episodes start at θ = 0 (force
    along +x) with ω = `omega` (frequency mode) or |F| = F0 (amplitude mode).
    Actions outside [-1, 1] are clipped and counted (`info["action_clipped"]`,
    `info["n_clipped_actions"]`); a NaN or infinite action raises `ValueError`.

    ## Observation Space
    The observation is a `Box(-Inf, Inf, (n,), float32)`, computed in Numba from the DEM state
    (`dem_core.observables`), with n = 15 (`"angle"`) or 16 (`"frequency"`, `"amplitude"`), one
    more with `exclude_current_positions_from_observation=False`. In order:

    | Num     | Observation                                                          | Normalisation                           | Unit of the raw value |
    |---------|----------------------------------------------------------------------|-----------------------------------------|-----------------------|
    | excluded| intruder x progress (x - x_start) / (x_f - x_start)                   | 0 at the start, 1 at x_f                 | m                     |
    | 0       | intruder y                                                           | y / (L_y / 2)                            | m                     |
    | 1       | intruder velocity along x                                            | v_x / `velocity_scale`                   | m/s                   |
    | 2       | intruder velocity along y                                            | v_y / `velocity_scale`                   | m/s                   |
    | 3       | cos θ of the drive (the force direction in `"angle"` mode)           | none                                     |                       |
    | 4       | sin θ of the drive                                                   | none                                     |                       |
    | 5*      | `"frequency"`: current ω; `"amplitude"`: current \|F\|                 | 2 log(ω/ω_min)/log(ω_max/ω_min) - 1; \|F\|/F0 |                  |
    | 5 (6)   | local packing fraction within 2.5 d_int of the intruder              | (φ_loc - φ) / `packing_fraction_scale`   |                       |
    | 6 (7)   | coordination number Z of the grains within 2 d_int                   | Z / 6                                    |                       |
    | 7-14 (8-15) | summed \|F\| of grain-grain contacts within 2.5 d_int, 8 sectors of 45° by the angle of the contact point about the intruder, sector 0 centred on +x (ahead), counter-clockwise | / F0 | N |

    (*) absent in `"angle"` mode; indices in parentheses are those of the other modes.
    φ_loc is the exact area of the disks (intruder included) inside the circle divided by the
    part of the circle inside the box; φ is the preset's nominal packing fraction. Z counts
    grain-grain and grain-intruder contacts. The sectors follow the paper's Fig. 10(a).
    `env.unwrapped.observation_structure` gives the size of each block. Regardless of
    `exclude_current_positions_from_observation`, the position is in `info["x_position"]` and
    `info["y_position"]`.

    ## Rewards
    Over one control interval (`frame_skip` DEM steps), with dx the intruder's displacement along
    x and E_diss the energy dissipated by the whole system (basal friction, normal and tangential
    damping, Coulomb slip: the core's ledger), the reward is the sum of three terms, each in `info`:

    - *reward_progress_per_energy* = w_ppe F0 dx / (max(E_diss, 0) + E_floor): forward
      progress per dissipated energy, made dimensionless by F0. E_floor =
      `dissipation_floor` x F0 x d_int (default 1e-3 x 0.8 N x 16 mm = 1.28e-5 J) keeps it
      finite when nothing dissipates; it is 0 when nothing moves.
    - *reward_forward* = w_forward dx / d_int.
    - *reward_energy* = -w_energy E_diss / (F0 d_int).

    `reward_mode="progress_per_energy"` (default) sets (w_ppe, w_forward, w_energy) = (1, 0, 0);
    `reward_mode="lagrangian"` sets (0, 1, 0.1), i.e. progress minus weighted energy,
    (F0 dx - 0.1 E_diss) / (F0 d_int). (Measured on the small preset at φ = 0.80 under the
    paper's sinusoid, ω = 100 rad/s: E_diss is about 1.8e-4 J per 2 ms interval, about
    14 E_floor, and F0 dx / E_diss about 0.57, so weight 1 would make standing still pay.)
    Any weight given explicitly (`progress_per_energy_weight`,
    `forward_reward_weight`, `energy_cost_weight`) overrides the mode's default.
    `info` also holds the energies of the interval (J): `drive_work`, `dissipated_energy`
    (= E_diss), `dissipated_basal`, `dissipated_normal_damping`,
    `dissipated_tangential_damping`, `dissipated_coulomb_slip`, `dissipation_floor` (E_floor),
    and `kinetic_energy` (J, now).

    ## Starting State
    `reset(seed=s)` loads cached packing number s % `n_packings` (`dem_core.cache`; built on first
    use, then loaded in milliseconds and kept in memory), at rest, with the intruder at the preset's
    start; `options={"packing": k}` picks packing k; without a seed the packing is drawn from the
    env's generator. With `reset_noise_scale` = s > 0, U(-s, s) m/s is added to each velocity
    component of every body. Everything is deterministic given the seed.

    ## Episode End
    ### Termination
    When the intruder reaches x >= x_f (`info["episode_summary"]["outcome"] == "reached_target"`).

    ### Truncation
    The registered episode length is 500 control intervals (1 s of physical time by default), by
    `TimeLimit`; `gym.make(..., max_episode_steps=N)` sets it to N. The env truncates itself at
    the same step, with the episode summary in that step's `info`: at `max_episode_steps` if
    given (direct construction, the vector env), else at the limit of the `TimeLimit` wrapping
    it (read at each reset), else never.
    The intruder is *jammed* while it has gained less than `jam_distance` x d_int of new ground
    over the last `jam_window` seconds (`info["jammed"]`, `dem_core.jam.JamDetector`, the detector
    the sweep runs use); with `truncate_on_jam=True` that ends the episode.
    On the last step `info["episode_summary"]` holds `outcome` ("reached_target", "jammed" or
    "time_cap", the names of `dem_core.jam`), `transit_time` (s, until x_f or the end), `net_progress` (m), `path_length` (m),
    `mean_velocity` (m/s), `total_dissipated_energy` (J), `total_drive_work` (J),
    `progress_per_energy` (F0 x net progress / (total dissipation + E_floor)), and
    `info["is_success"]` (reached) for SB3's callbacks.

    ## Arguments
    ```python
    import gymnasium as gym
    import undulate_env
    env = gym.make("GranularIntruder-v0", action_mode="frequency", packing_fraction=0.807)
    ```

    | Parameter | Type | Default | Description |
    |-----------|------|---------|-------------|
    | `preset` | **str**, mapping or `SimulationConfig` | `"small"` | DEM preset (`"small"`, `"paper"`, a YAML path, a mapping) |
    | `config_overrides` | **dict** | `None` | nested overrides merged into the preset (`dem_core.load_config`) |
    | `packing_fraction` | **float** | preset default | a key of the preset's packings table |
    | `F0` | **float** | preset drive F0 (0.8 N) | force magnitude (N) |
    | `action_mode` | **str** | `"angle"` | `"angle"`, `"frequency"` or `"amplitude"` (see Action Space) |
    | `omega_min`, `omega_max` | **float** | `1`, `1000` | frequency range of `"frequency"` mode (rad/s) |
    | `omega` | **float** | preset drive ω (100 rad/s) | initial ω (`"frequency"`), fixed ω (`"amplitude"`) |
    | `frame_skip` | **int** | `625` | DEM steps per env step (625 x 3.2 µs = 2 ms); `env.dt` is the control interval |
    | `reward_mode` | **str** | `"progress_per_energy"` | or `"lagrangian"` (see Rewards) |
    | `progress_per_energy_weight` | **float** | mode default | w_ppe |
    | `forward_reward_weight` | **float** | mode default | w_forward |
    | `energy_cost_weight` | **float** | mode default | w_energy |
    | `dissipation_floor` | **float** | `1e-3` | E_floor in units of F0 d_int |
    | `velocity_scale` | **float** | `0.1` | m/s, velocity normalisation of the observation |
    | `packing_fraction_scale` | **float** | `0.02` | normalisation of φ_loc - φ |
    | `n_packings` | **int** | `8` | number of cached packings (seeds 0..n-1) |
    | `reset_noise_scale` | **float** | `0` | m/s, uniform velocity perturbation at reset |
    | `jam_window` | **float** | `0.2` | s, window of the jam detector |
    | `jam_distance` | **float** | `0.1` | in d_int, least progress over the window |
    | `truncate_on_jam` | **bool** | `False` | end the episode when jammed |
    | `max_episode_steps` | **int** | `None` | the env truncates itself here (default: its `TimeLimit`'s, 500 when made) |
    | `exclude_current_positions_from_observation` | **bool** | `True` | omit x progress from the observation |
    | `render_mode` | **str** | `None` | `"rgb_array"` or `"human"` |
    | `width`, `height` | **int** | `512` | frame size (pixels) |
    | `render_force_chains` | **bool** | `False` | draw grain-grain contact forces as lines |
    | `cache_dir` | **str** | `None` | packing cache (default `$UNDULATE_CACHE_DIR` or `~/.cache/undulate/packings`) |
    | `target_x` | **float** | preset's x_f | m, the finish line (does not change the packings; e.g. for a curriculum) |
    | `basal_rule` | **str** | preset's (`"coulomb"`) | basal friction rule: `"coulomb"` (dt-independent), `"stop"` (the paper's sentence as written; dt-dependent creep), `"stop_end_of_step"` (docs/model.md) |

    ## Vector env
    `gym.make_vec("GranularIntruder-v0", num_envs=N)` gives `undulate_env.vector.
    GranularIntruderVectorEnv`: N systems stepped by one parallel Numba call (next-step autoreset
    by default); `undulate_env.sb3.GranularIntruderSB3VecEnv` wraps it for stable-baselines3.

    ## Version History
    * v0: Initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(
        self,
        preset: str | Mapping[str, Any] | SimulationConfig = "small",
        config_overrides: Mapping[str, Any] | None = None,
        packing_fraction: float | None = None,
        F0: float | None = None,
        action_mode: str = "angle",
        omega_min: float = 1.0,
        omega_max: float = 1000.0,
        omega: float | None = None,
        frame_skip: int = 625,
        reward_mode: str = "progress_per_energy",
        progress_per_energy_weight: float | None = None,
        forward_reward_weight: float | None = None,
        energy_cost_weight: float | None = None,
        dissipation_floor: float = 1e-3,
        velocity_scale: float = 0.1,
        packing_fraction_scale: float = 0.02,
        n_packings: int = 8,
        reset_noise_scale: float = 0.0,
        jam_window: float = 0.2,
        jam_distance: float = 0.1,
        truncate_on_jam: bool = False,
        max_episode_steps: int | None = None,
        exclude_current_positions_from_observation: bool = True,
        render_mode: str | None = None,
        width: int = 512,
        height: int = 512,
        render_force_chains: bool = False,
        cache_dir: str | None = None,
        target_x: float | None = None,
        basal_rule: str | None = None,
    ):
        kwargs = dict(
            preset=preset, config_overrides=config_overrides, packing_fraction=packing_fraction,
            F0=F0, action_mode=action_mode, omega_min=omega_min, omega_max=omega_max,
            omega=omega, frame_skip=frame_skip, reward_mode=reward_mode,
            progress_per_energy_weight=progress_per_energy_weight,
            forward_reward_weight=forward_reward_weight, energy_cost_weight=energy_cost_weight,
            dissipation_floor=dissipation_floor, velocity_scale=velocity_scale,
            packing_fraction_scale=packing_fraction_scale, n_packings=n_packings,
            reset_noise_scale=reset_noise_scale, jam_window=jam_window,
            jam_distance=jam_distance, truncate_on_jam=truncate_on_jam,
            max_episode_steps=max_episode_steps,
            exclude_current_positions_from_observation=exclude_current_positions_from_observation,
            cache_dir=cache_dir, target_x=target_x, basal_rule=basal_rule,
        )  # fmt: skip
        EzPickle.__init__(
            self, **kwargs, render_mode=render_mode, width=width, height=height,
            render_force_chains=render_force_chains,
        )  # fmt: skip
        self.task = resolve_spec(**kwargs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode = {render_mode!r}: must be None or one of "
                f"{self.metadata['render_modes']}"
            )
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.render_force_chains = bool(render_force_chains)
        self.action_space = self.task.action_space()
        self.observation_space = self.task.observation_space()
        self.observation_structure = self.task.observation_structure
        self.sim: Simulation | None = None
        self._episode = EpisodeLogic(self.task, self.task.max_episode_steps)
        self._viewer = None

    @property
    def dt(self) -> float:
        """Physical time per env step (s)."""
        return self.task.control_interval

    def _limit(self) -> int | None:
        """The episode length: ``max_episode_steps`` if given, else that of the ``TimeLimit``
        wrapping this env (``gym.make``'s: the registered 500, or the caller's
        ``max_episode_steps=N``), else none.

        The env truncates at this limit itself, in step with ``TimeLimit``, so that it can put the
        episode summary into the last step's ``info``. ``gym.make`` gives the env a spec without
        the limit and applies it by a wrapper the env cannot otherwise see, so the limit is read
        from the ``TimeLimit`` whose ``reset`` is calling this env's (:meth:`reset` runs this).
        """
        if self.task.max_episode_steps is not None:
            return self.task.max_episode_steps
        from gymnasium.wrappers import TimeLimit

        frame = sys._getframe(1)
        for _ in range(64):  # the reset chain through the wrappers: a few frames
            if frame is None:
                break
            obj = frame.f_locals.get("self")
            if isinstance(obj, TimeLimit) and obj.unwrapped is self:
                return int(obj._max_episode_steps)
            frame = frame.f_back
        return None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        k = choose_packing(self.task, self.np_random, seed, options)
        self.sim = packing_template(self.task, k).copy()
        perturb(self.sim, self.task, self.np_random)
        self._episode.max_episode_steps = self._limit()
        info = self._episode.begin(self.sim, k)
        obs, info = self._episode.observe(self.sim)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.sim is None:
            raise RuntimeError("GranularIntruderEnv: call reset() before step()")
        value = validate_action(action)
        self._episode.apply_action(self.sim, value)
        self.sim.run(self.task.frame_skip)
        out = self._episode.finish(self.sim)
        if self.render_mode == "human":
            self.render()
        return out

    def render(self):
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render() without a render_mode; pass render_mode='rgb_array' "
                "or 'human' to the constructor (gym.make(..., render_mode=...))."
            )
            return None
        if self.sim is None:
            raise RuntimeError("GranularIntruderEnv: call reset() before render()")
        from .render import HumanViewer, render_frame

        frame = render_frame(
            self.sim, self.width, self.height, force_chains=self.render_force_chains,
            F0=self.task.F0,
        )  # fmt: skip
        if self.render_mode == "rgb_array":
            return frame
        if self._viewer is None:
            self._viewer = HumanViewer("GranularIntruder-v0")
        self._viewer.show(frame)
        return None

    def episode_summary(self) -> dict[str, Any]:
        """The running episode's summary so far (outcome "reached_target", "jammed" or "time_cap")."""
        if self.sim is None:
            raise RuntimeError("GranularIntruderEnv: call reset() first")
        return self._episode.summary(self.sim, self._episode.outcome_now(self.sim))

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


__all__ = [
    "ACTION_MODES",
    "DEFAULT_MAX_EPISODE_STEPS",
    "REWARD_MODES",
    "EpisodeLogic",
    "GranularIntruderEnv",
    "TaskSpec",
    "observe",
    "packing_template",
    "resolve_spec",
    "validate_action",
]
