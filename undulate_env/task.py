"""The task of GranularIntruder-v0: its arguments, their defaults and validation, in one place.

:class:`TaskSpec`'s fields *are* the env's task keywords (``gym.make("GranularIntruder-v0",
**kwargs)``, ``gym.make_vec``, ``agents.train``'s ``env_kwargs``): constructing one validates them
and resolves every ``None`` default against the preset (the drive's F0 and omega, the packing
fraction, the finish line, the reward mode's weights). The single env, the vector env and the
trainer all build their task here; the env's docstring documents each keyword.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces

from dem_core.cache import resolve_packing_fraction
from dem_core.config import SimulationConfig, check_basal_rule, load_config
from dem_core.validation import parse_number

ACTION_MODES = ("angle", "frequency", "amplitude", "schedule", "schedule_residual")
#: Modes whose action is a point of the schedule family (log omega, swing A, bias): 3 numbers.
SCHEDULE_MODES = ("schedule", "schedule_residual")
REWARD_MODES = ("progress_per_energy", "lagrangian", "episode_ratio")
#: Mode defaults of (progress_per_energy_weight, forward_reward_weight, energy_cost_weight).
REWARD_DEFAULTS = {
    "progress_per_energy": (1.0, 0.0, 0.0),
    "lagrangian": (0.0, 1.0, 0.1),
    "episode_ratio": (1.0, 0.0, 0.0),
}
#: What the energy terms charge: the dissipation (v0) or the drive's positive work plus the
#: resting cost P0 t (v1).
ENERGY_MEASURES = ("dissipated", "drive_work")
#: v_ref of the resting cost P0 = mu_d,int m_int g v_ref, in units of sqrt(g d_int).
RESTING_SPEED_FACTOR = 1.0
#: Episode length used by the registration (control intervals; 500 x 2 ms = 1 s physical time).
DEFAULT_MAX_EPISODE_STEPS = 500
#: Number of contact-force sectors in the observation.
N_SECTORS = 8


def _finite(name: str, value: Any, *, positive: bool = False, non_negative: bool = False) -> float:
    """``value`` as a finite float (> 0 with ``positive``, >= 0 with ``non_negative``), else a
    ValueError naming the keyword and the accepted range (:func:`dem_core.validation`)."""
    lo = 0.0 if (positive or non_negative) else None
    number, problem = parse_number(value, lo, lo_open=positive)
    if problem is not None:
        raise ValueError(f"{name} = {value!r}: {problem}")
    return number


@dataclass(frozen=True)
class TaskSpec:
    """The env's task keywords (see the env docstring), validated and resolved on construction.

    ``TaskSpec(**kwargs)`` raises ``ValueError`` naming the first bad argument (``TypeError`` for
    an unknown one). After construction every field holds its resolved value (a ``None`` default
    replaced by the preset's or the reward mode's) and :attr:`config` the resolved preset.
    """

    preset: str | Mapping[str, Any] | SimulationConfig = "small"
    config_overrides: Mapping[str, Any] | None = None
    packing_fraction: float | None = None
    F0: float | None = None
    action_mode: str = "angle"
    omega_min: float = 1.0
    omega_max: float = 1000.0
    omega: float | None = None
    frame_skip: int = 625
    reward_mode: str = "progress_per_energy"
    progress_per_energy_weight: float | None = None
    forward_reward_weight: float | None = None
    energy_cost_weight: float | None = None
    dissipation_floor: float = 1e-3
    velocity_scale: float = 0.1
    packing_fraction_scale: float = 0.02
    n_packings: int = 8
    reset_noise_scale: float = 0.0
    jam_window: float = 0.2
    jam_distance: float = 0.1
    truncate_on_jam: bool = False
    max_episode_steps: int | None = None
    exclude_current_positions_from_observation: bool = True
    cache_dir: str | None = None
    target_x: float | None = None
    basal_rule: str | None = None
    energy_measure: str = "dissipated"
    resting_power: float | None = None
    warmup_time: float = 0.0
    warmup_omega: float | None = None
    schedule_waveform: str = "triangle"
    residual_schedule: Mapping[str, Any] | None = None
    residual_scale: float = 0.25
    #: The preset with ``config_overrides`` and ``basal_rule`` applied (resolved, not an argument).
    config: SimulationConfig = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        def resolved(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        if isinstance(self.preset, SimulationConfig):
            cfg = self.preset
            if self.config_overrides:
                raise ValueError("config_overrides: only with a preset name, path or mapping")
        else:
            cfg = load_config(self.preset, self.config_overrides)
        if self.basal_rule is not None:  # packings are then prepared (and cached) under it too
            rule = check_basal_rule(self.basal_rule, "basal_rule")
            cfg = dataclasses.replace(
                cfg, basal_friction=dataclasses.replace(cfg.basal_friction, rule=rule)
            )
        if cfg.box is None or cfg.intruder is None:
            raise ValueError("preset: needs a box and an intruder")
        resolved("config", cfg)
        resolved("basal_rule", cfg.basal_friction.rule)
        resolved("packing_fraction", float(resolve_packing_fraction(cfg, self.packing_fraction)))
        resolved("F0", _finite("F0", cfg.drive.F0 if self.F0 is None else self.F0, positive=True))
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode = {self.action_mode!r}: must be one of {ACTION_MODES}")
        omega_min = _finite("omega_min", self.omega_min, positive=True)
        omega_max = _finite("omega_max", self.omega_max, positive=True)
        if omega_max <= omega_min:
            raise ValueError(f"omega_max = {omega_max!r}: must be > omega_min = {omega_min!r}")
        omega = cfg.drive.omega if self.omega is None else self.omega
        omega = _finite("omega", omega, non_negative=True)
        if self.action_mode == "frequency":
            omega = min(max(omega, omega_min), omega_max)
        if self.action_mode in SCHEDULE_MODES:
            self._resolve_schedule(resolved, omega_min, omega_max)
        resolved("omega_min", omega_min)
        resolved("omega_max", omega_max)
        resolved("omega", omega)
        if int(self.frame_skip) != self.frame_skip or int(self.frame_skip) < 1:
            raise ValueError(f"frame_skip = {self.frame_skip!r}: must be an integer >= 1")
        resolved("frame_skip", int(self.frame_skip))
        if self.reward_mode not in REWARD_MODES:
            raise ValueError(f"reward_mode = {self.reward_mode!r}: must be one of {REWARD_MODES}")
        defaults = dict(zip(
            ("progress_per_energy_weight", "forward_reward_weight", "energy_cost_weight"),
            REWARD_DEFAULTS[self.reward_mode], strict=True,
        ))  # fmt: skip
        for name, default in defaults.items():
            value = getattr(self, name)
            resolved(name, _finite(name, default if value is None else value))
        if int(self.n_packings) != self.n_packings or int(self.n_packings) < 1:
            raise ValueError(f"n_packings = {self.n_packings!r}: must be an integer >= 1")
        resolved("n_packings", int(self.n_packings))
        x0 = float(cfg.intruder.start[0])
        target = cfg.intruder.target_x if self.target_x is None else self.target_x
        target = _finite("target_x", target)
        if not x0 < target < 0.5 * cfg.box.length_x:
            raise ValueError(
                f"target_x = {target!r}: must lie between the start x = {x0!r} and the wall "
                f"x = {0.5 * cfg.box.length_x!r}"
            )
        resolved("target_x", target)
        steps = self.max_episode_steps
        if steps is not None and (int(steps) != steps or int(steps) < 1):
            raise ValueError(f"max_episode_steps = {steps!r}: must be None or >= 1")
        resolved("max_episode_steps", None if steps is None else int(steps))
        for name, positive in (
            ("dissipation_floor", True), ("velocity_scale", True),
            ("packing_fraction_scale", True), ("reset_noise_scale", False),
            ("jam_window", True), ("jam_distance", False),
        ):  # fmt: skip
            value = _finite(name, getattr(self, name), positive=positive, non_negative=True)
            resolved(name, value)
        resolved("truncate_on_jam", bool(self.truncate_on_jam))
        resolved(
            "exclude_current_positions_from_observation",
            bool(self.exclude_current_positions_from_observation),
        )
        resolved("cache_dir", None if self.cache_dir is None else str(self.cache_dir))
        if self.energy_measure not in ENERGY_MEASURES:
            raise ValueError(
                f"energy_measure = {self.energy_measure!r}: must be one of {ENERGY_MEASURES}"
            )
        if self.resting_power is None:
            p0 = self.reference_resting_power if self.energy_measure == "drive_work" else 0.0
        else:
            p0 = _finite("resting_power", self.resting_power, non_negative=True)
        if self.reward_mode == "episode_ratio" and not p0 > 0.0:
            raise ValueError(
                f"resting_power = {self.resting_power!r}: must be > 0 with reward_mode = "
                "'episode_ratio' (the ratio is undefined before anything moves otherwise)"
            )
        resolved("resting_power", p0)
        resolved("warmup_time", _finite("warmup_time", self.warmup_time, non_negative=True))
        w_omega = cfg.drive.omega if self.warmup_omega is None else self.warmup_omega
        resolved("warmup_omega", _finite("warmup_omega", w_omega, non_negative=True))

    def _resolve_schedule(self, resolved, omega_min: float, omega_max: float) -> None:
        """The schedule modes' waveform, residual base (a Schedule) and scale, checked."""
        from .schedules import WAVEFORMS, Schedule  # schedules imports nothing of the env

        if self.schedule_waveform not in WAVEFORMS:
            raise ValueError(
                f"schedule_waveform = {self.schedule_waveform!r}: must be one of {WAVEFORMS}"
            )
        base = self.residual_schedule
        if self.action_mode == "schedule_residual":
            if base is None:
                raise ValueError("residual_schedule: required with action_mode 'schedule_residual'"
                                 " (a Schedule or its dict: omega, amplitude, bias, waveform)")
            base = base if isinstance(base, Schedule) else Schedule.from_dict(base)
            if not omega_min <= base.omega <= omega_max:
                raise ValueError(f"residual_schedule.omega = {base.omega!r}: must be in "
                                 f"[omega_min, omega_max] = [{omega_min:g}, {omega_max:g}]")
            resolved("schedule_waveform", base.waveform)
        resolved("residual_schedule", base)
        resolved("residual_scale", _finite("residual_scale", self.residual_scale, positive=True))

    @property
    def schedule_bounds(self) -> dict[str, tuple[float, float]]:
        """The box of the schedule modes' parameters: omega in [omega_min, omega_max] (log
        scale), swing A in [0, pi/2], bias in the optimiser's range (``SEARCH_BOUNDS``)."""
        from .schedules import SEARCH_BOUNDS

        return {**SEARCH_BOUNDS, "omega": (self.omega_min, self.omega_max)}

    @property
    def action_size(self) -> int:
        """3 in the schedule modes (log omega, swing, bias), else 1."""
        return 3 if self.action_mode in SCHEDULE_MODES else 1

    @classmethod
    def argument_names(cls) -> tuple[str, ...]:
        """The task keywords (every field but the resolved :attr:`config`)."""
        return tuple(f.name for f in dataclasses.fields(cls) if f.init)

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
    def half_width_y(self) -> float:
        return 0.5 * float(self.config.box.length_y)

    @property
    def energy_floor(self) -> float:
        """E_floor = dissipation_floor x F0 x d_int, J (added to E_diss in the reward)."""
        return self.dissipation_floor * self.F0 * self.intruder_diameter

    @property
    def intruder_mass(self) -> float:
        """m_int = density x pi (d_int/2)^2 x height, kg."""
        cfg = self.config
        rho = cfg.materials[cfg.intruder.material].density
        return float(rho * math.pi * (0.5 * cfg.intruder.diameter) ** 2 * cfg.intruder.height)

    @property
    def reference_resting_power(self) -> float:
        """The medium's power scale P_ref = mu_d,int m_int g sqrt(g d_int), W: the rate at which
        the intruder's own basal friction dissipates when it slides at the granular velocity
        scale sqrt(g d_int) (the default resting cost P0 of ``energy_measure="drive_work"``)."""
        bf = self.config.basal_friction
        g = float(bf.gravity)
        v_ref = RESTING_SPEED_FACTOR * math.sqrt(g * self.intruder_diameter)
        return float(bf.intruder.dynamic) * self.intruder_mass * g * v_ref

    @property
    def warmup_steps(self) -> int:
        """Control intervals of the warm-up (``warmup_time`` / control interval, rounded)."""
        return int(round(self.warmup_time / self.control_interval))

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
        return spaces.Box(-1.0, 1.0, shape=(self.action_size,), dtype=np.float32)


def resolve_spec(**kwargs: Any) -> TaskSpec:
    """``TaskSpec(**kwargs)`` (the name the env modules used before TaskSpec validated itself)."""
    return TaskSpec(**kwargs)


__all__ = [
    "ACTION_MODES",
    "DEFAULT_MAX_EPISODE_STEPS",
    "ENERGY_MEASURES",
    "N_SECTORS",
    "REWARD_DEFAULTS",
    "REWARD_MODES",
    "SCHEDULE_MODES",
    "TaskSpec",
    "resolve_spec",
]
