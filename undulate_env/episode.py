"""Episode bookkeeping of GranularIntruder-v0, shared by the single and the vector env: actions
onto the drive, the reward from the core's energy ledger, termination, truncation, the jam
detector, ``info`` and the episode summary."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from dem_core import Simulation
from dem_core.engine.kernel import (
    BASAL,
    COULOMB_SLIP,
    DRIVE_WORK,
    NORMAL_DAMPING,
    TANGENTIAL_DAMPING,
)
from dem_core.measurement.jam import JAMMED, REACHED, TIME_CAP, JamDetector

from .observation import interval_observation, observe
from .schedules import (
    HALF_PI,
    Schedule,
    omega_of_action,
    schedule_from_vector,
    vector_from_schedule,
)
from .task import SCHEDULE_MODES, TaskSpec

_DISSIPATION = slice(BASAL, COULOMB_SLIP + 1)


def validate_action(action: Any, name: str = "action", size: int = 1) -> float | np.ndarray:
    """The action: one float (``size`` 1) or a float64 array of ``size`` values; ValueError
    naming it if it is None, not a number, NaN/inf or of the wrong shape."""
    shape = f"shape ({size},)"
    if action is None or isinstance(action, (str, bytes)):
        raise ValueError(f"{name}: got {action!r}; must be finite numbers ({shape})")
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: got {action!r}; must be finite numbers ({shape})") from None
    if a.size != size:
        raise ValueError(f"{name}: expected {shape}, got {a.shape}")
    flat = a.reshape(-1)
    bad = [float(v) for v in flat if not math.isfinite(v)]
    if bad:
        raise ValueError(f"{name}: got {a.tolist()!r}; must be finite (got {bad[0]!r})")
    return float(flat[0]) if size == 1 else flat.copy()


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
        # Time in control steps, so the window is exactly jam_steps long (dem_core.measurement.jam).
        self._jam = JamDetector(spec.jam_steps, spec.jam_distance * spec.intruder_diameter)
        self._jam.reset(0, self.x0)
        self.jammed = False
        self._clipped = False
        self._before: tuple[float, float, np.ndarray] | None = None
        # the running ratio of reward_mode "episode_ratio": R = F0 (x - x0) / (W+ + P0 t)
        self.positive_work = 0.0
        self.charged_energy = 0.0
        self.running_ratio = 0.0
        # schedule modes: theta = Schedule(omega, A, bias, phase).angle(t) with t from the
        # episode's start; ``phase`` keeps theta's argument continuous when omega changes
        self.schedule = None
        self.schedule_phase = 0.0
        # the last interval, for observe_interval: none played yet
        self.previous_action: float | np.ndarray = np.zeros(spec.action_size)
        self.interval_progress = 0.0
        self.interval_positive_work = 0.0
        return self._state_info(sim)

    # -------------------------------------------------------------- step
    def apply_action(self, sim: Simulation, value: float | np.ndarray) -> None:
        """Clip a validated action to [-1, 1] and set the drive; remember the pre-step state."""
        spec = self.spec
        if spec.action_mode in SCHEDULE_MODES:
            a = np.clip(value, -1.0, 1.0)
            self._clipped = bool(np.any(a != value))
            self.n_clipped += int(self._clipped)
            self.previous_action = a
            self._apply_schedule(sim, a)
            x, y = sim.intruder_position
            self._before = (x, y, sim.state.ledger.copy())
            return
        a = min(max(value, -1.0), 1.0)
        self._clipped = a != value
        self.n_clipped += int(self._clipped)
        self.previous_action = a
        if spec.action_mode == "angle":
            sim.set_drive(F0=spec.F0, omega=0.0, phase=0.5 * math.pi * a)
        elif spec.action_mode == "frequency":
            omega = omega_of_action(a, spec.omega_min, spec.omega_max)
            if omega != sim.drive_omega:
                sim.set_drive(omega=omega)  # the phase carries on: the force does not jump
        else:
            amplitude = spec.F0 * 0.5 * (a + 1.0)
            if amplitude != sim.drive_amplitude:
                sim.set_drive(F0=amplitude)
        x, y = sim.intruder_position
        self._before = (x, y, sim.state.ledger.copy())

    def schedule_of_action(self, a: np.ndarray) -> Schedule:
        """The schedule an action selects: the point (a + 1)/2 of the family's box
        (``"schedule"``), or the residual base moved by ``residual_scale`` x a in that box
        (``"schedule_residual"``: a = 0 is the base schedule itself)."""
        spec = self.spec
        bounds = spec.schedule_bounds
        if spec.action_mode == "schedule":
            return schedule_from_vector(0.5 * (np.asarray(a) + 1.0), spec.schedule_waveform, bounds)
        base = spec.residual_schedule
        if not np.any(a):
            return base
        u = vector_from_schedule(base, bounds) + spec.residual_scale * np.asarray(a)
        return schedule_from_vector(u, base.waveform, bounds)

    def _apply_schedule(self, sim: Simulation, a: np.ndarray) -> None:
        """Hold the schedule's direction at this control interval's midpoint (as an open-loop
        ``"angle"`` rollout of the same schedule does, :meth:`Schedule.action_at_step`)."""
        spec = self.spec
        k = self.elapsed_steps
        new = self.schedule_of_action(a)
        old = self.schedule
        if old is not None and new.omega != old.omega:
            # theta's argument omega t + phase stays continuous at this interval's start
            self.schedule_phase += (old.omega - new.omega) * (k * spec.control_interval)
        schedule = dataclasses.replace(new, phase=self.schedule_phase)
        self.schedule = schedule
        theta = schedule.action_at_step(k, spec.control_interval) * HALF_PI
        sim.set_drive(F0=spec.F0, omega=0.0, phase=theta)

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
        # The drive's work is charged, never refunded: energy the drive stores in the medium and
        # gets back later (the medium pushing the intruder against the force) is paid when stored.
        w_pos = max(float(d_ledger[DRIVE_WORK]), 0.0)
        self.positive_work += w_pos
        e_rest = spec.resting_power * spec.control_interval
        if spec.energy_measure == "drive_work":
            energy = w_pos + e_rest
        else:
            energy = w_diss + e_rest
        self.charged_energy += energy
        if spec.reward_mode == "episode_ratio":
            # increment of the running ratio: the return telescopes to the episode's ratio
            ratio = F0 * (x - self.x0) / self.charged_energy
            r_ppe = spec.progress_per_energy_weight * (ratio - self.running_ratio)
            self.running_ratio = ratio
        else:
            floor = spec.energy_floor
            r_ppe = spec.progress_per_energy_weight * F0 * dx / (max(energy, 0.0) + floor)
        r_fwd = spec.forward_reward_weight * dx / d_int
        r_en = -spec.energy_cost_weight * energy / (F0 * d_int)
        reward = r_ppe + r_fwd + r_en
        self.interval_progress = dx
        self.interval_positive_work = w_pos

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
            drive_work=float(d_ledger[DRIVE_WORK]),
            dissipated_energy=w_diss,
            dissipated_basal=float(d_ledger[BASAL]),
            dissipated_normal_damping=float(d_ledger[NORMAL_DAMPING]),
            dissipated_tangential_damping=float(d_ledger[TANGENTIAL_DAMPING]),
            dissipated_coulomb_slip=float(d_ledger[COULOMB_SLIP]),
            dissipation_floor=spec.energy_floor,
            charged_energy=energy,
            resting_energy=e_rest,
            running_ratio=self.running_ratio,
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
        argument = 0.0
        if self.schedule is not None:  # where the schedule's waveform is now
            t = self.elapsed_steps * self.spec.control_interval
            argument = self.schedule.omega * t + self.schedule.phase
        obs, phi, z, nc = observe(sim, self.spec, argument)
        if self.spec.observe_interval:
            obs = np.concatenate((obs, interval_observation(
                sim, self.spec, self.interval_progress, self.interval_positive_work,
                self.elapsed_steps, self.previous_action, self.applied_schedule_vector(),
            )))  # fmt: skip
        info = self._state_info(sim)
        info.update(local_packing_fraction=phi, coordination_number=z, grain_contacts=nc)
        return obs, info

    def applied_schedule_vector(self) -> np.ndarray:
        """In the schedule modes, the schedule played this interval as its point u of the
        family's box (after the residual and the clip), mapped to [-1, 1] as the ``"schedule"``
        action (2u - 1); before the first step, that of the zero action (in
        ``"schedule_residual"``, the base). Empty in the other modes."""
        spec = self.spec
        if spec.action_mode not in SCHEDULE_MODES:
            return np.zeros(0)
        played = self.schedule
        if played is None:
            played = self.schedule_of_action(np.zeros(spec.action_size))
        return 2.0 * vector_from_schedule(played, spec.schedule_bounds) - 1.0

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
            "drive_omega": sim.drive_omega,
            "drive_amplitude": sim.drive_amplitude,
            "drive_fx": float(fx),
            "drive_fy": float(fy),
            "kinetic_energy": float(e_t + e_r),
            "packing_seed": self.packing_seed,
            "elapsed_steps": self.elapsed_steps,
        }

    def outcome_now(self, sim: Simulation) -> str:
        """REACHED, JAMMED (by the detector, now) or TIME_CAP (:mod:`dem_core.measurement.jam`)."""
        if self.reached_time is not None:
            return REACHED
        return JAMMED if self.jammed else TIME_CAP

    def summary(self, sim: Simulation, outcome: str) -> dict[str, Any]:
        """Episode-level metrics (docs/model.md §11): transit time, progress, energy, outcome."""
        spec = self.spec
        x, y = sim.intruder_position
        total = sim.state.ledger - self.ledger0
        w_diss = float(total[_DISSIPATION].sum())
        t = self.reached_time if self.reached_time is not None else sim.time - self.t0
        net = x - self.x0
        if spec.energy_measure == "drive_work" or spec.reward_mode == "episode_ratio":
            # the v1 ratio, F0 x net progress / (W+ + P0 t): what the "episode_ratio" return is
            ppe = spec.F0 * net / self.charged_energy if self.charged_energy > 0 else 0.0
        else:
            ppe = spec.F0 * net / (max(w_diss, 0.0) + spec.energy_floor)
        return {
            "outcome": outcome,
            "transit_time": float(t),
            "net_progress": float(net),
            "path_length": float(self.path_length),
            "mean_velocity": float(net / t) if t > 0 else 0.0,
            "total_dissipated_energy": w_diss,
            "total_drive_work": float(total[DRIVE_WORK]),
            "progress_per_energy": float(ppe),
            "total_positive_work": float(self.positive_work),
            "total_charged_energy": float(self.charged_energy),
            "resting_power": float(spec.resting_power),
            "episode_time": float(sim.time - self.t0),
            "n_clipped_actions": int(self.n_clipped),
            "elapsed_steps": int(self.elapsed_steps),
            "basal_rule": self.spec.config.basal_friction.rule,
            "intruder_basal_rule": self.spec.config.basal_friction.intruder_rule
            or self.spec.config.basal_friction.rule,
        }


__all__ = ["EpisodeLogic", "validate_action"]
