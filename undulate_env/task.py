"""The task of GranularIntruder-v0: its arguments, their defaults and validation, in one place.

:class:`TaskSpec`'s fields *are* the env's task keywords (``gym.make("GranularIntruder-v0",
**kwargs)``, ``gym.make_vec``, ``agents.rl.train``'s ``env_kwargs``): constructing one validates
them and resolves every ``None`` default against the preset (the drive's F0 and omega, the packing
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

from dem_core import disk_mass
from dem_core.configuration.config import ConfigError, SimulationConfig
from dem_core.configuration.run_defaults import (
    BASAL_RULE,
    CONTROL_INTERVAL,  # an env step's default length, s: frame_skip defaults to it / dt
    NON_NEGATIVE,
    PACKING_FRACTION,
    POSITIVE,
)
from dem_core.configuration.scenario import Scenario, run_configs
from dem_core.configuration.timestep import check_time_step
from dem_core.preparation.cache import resolve_scenario, scenario_with_seed
from dem_core.support.schema import check_arguments

from .schedules import WAVEFORMS

ACTION_MODES = ("angle", "frequency", "amplitude", "schedule", "schedule_residual")
#: Modes whose action is a point of the schedule family (log omega, swing A, bias): 3 numbers.
SCHEDULE_MODES = ("schedule", "schedule_residual")
REWARD_MODES = ("progress_per_energy", "lagrangian", "episode_ratio", "dinkelbach")
#: Mode defaults of (progress_per_energy_weight, forward_reward_weight, energy_cost_weight);
#: ``"dinkelbach"``'s are fixed at (0, 1, dinkelbach_ratio) instead.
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
#: Number of contact-force sectors in the observation (the run files' have
#: ``dem_core.measurement.observables.N_SECTORS``, 16).
N_OBSERVATION_SECTORS = 8


#: A keyword the schema declares without checking it (:func:`~dem_core.support.schema.Deferred`):
#: its one check, with its range first, is the resolution that needs the preset anyway (the packing
#: fraction's match against the preset's table, the time step's against its contact times).
_CHECKED_WITH_THE_PRESET = {"schema": {"deferred": True}}


@dataclass(frozen=True)
class TaskSpec:
    """The env's task keywords (see the env docstring), validated and resolved on construction.

    ``TaskSpec(**kwargs)`` raises ``ValueError`` naming the first bad argument (``TypeError`` for
    an unknown one). After construction every field holds its resolved value (a ``None`` default
    replaced by the preset's or the reward mode's) and :attr:`config` the resolved preset.
    """

    preset: str | Mapping[str, Any] | SimulationConfig = "small"
    config_overrides: Mapping[str, Any] | None = None
    packing_fraction: float | None = field(default=None, metadata=_CHECKED_WITH_THE_PRESET)
    F0: float | None = None
    action_mode: str = "angle"
    omega_min: float = 1.0
    omega_max: float = 1000.0
    omega: float | None = None
    frame_skip: int | None = None
    reward_mode: str = "progress_per_energy"
    progress_per_energy_weight: float | None = None
    forward_reward_weight: float | None = None
    energy_cost_weight: float | None = None
    dissipation_floor: float = 1e-3
    velocity_scale: float = 0.1
    packing_fraction_scale: float = 0.02
    packing_fraction_reference: float | None = None
    observation_force_reference: float | None = None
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
    intruder_basal_rule: str | None = None
    energy_measure: str = "dissipated"
    resting_power: float | None = None
    warmup_time: float = 0.0
    warmup_omega: float | None = None
    schedule_waveform: str = "triangle"
    residual_schedule: Mapping[str, Any] | None = None
    residual_scale: float = 0.25
    time_step: float | None = field(default=None, metadata=_CHECKED_WITH_THE_PRESET)
    observe_interval: bool = False
    observation_horizon: int | None = None
    dinkelbach_ratio: float | None = None
    #: The preset with ``config_overrides`` and ``basal_rule`` applied (resolved, not an argument).
    config: SimulationConfig = field(init=False, repr=False, compare=False)
    #: The packings' scenarios by index, each resolved on first use (:meth:`scenario`).
    _scenarios: dict[int, Scenario] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        def resolved(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        # types, ranges and choices of every keyword: the annotations and ARGUMENT_RULES
        for name, value in check_arguments(self, ARGUMENT_RULES, ConfigError).items():
            resolved(name, value)
        # the preset, its overrides and the rules given (packings are then prepared and cached
        # under them too), loaded and checked once
        rules = {key: value for key, value in (("rule", self.basal_rule),
                 ("intruder_rule", self.intruder_basal_rule)) if value is not None}  # fmt: skip
        cfg, _ = run_configs(self.preset, self.config_overrides, rules=rules)
        if cfg.box is None or cfg.intruder is None:
            raise ValueError("preset: needs a box and an intruder")
        resolved("config", cfg)
        resolved("basal_rule", cfg.basal_friction.rule)
        # The episode's DEM time step; the packings stay those of the preset's time step. The
        # keyword's one check (a number > 0, then the contact times) is check_time_step's; the
        # preset's own time step, checked with the preset, is not checked again.
        dt = self.time_step
        if dt is None or (type(dt) is float and dt == cfg.time_step):
            resolved("time_step", float(cfg.time_step))
        else:
            resolved("time_step", check_time_step(dataclasses.replace(cfg, time_step=dt)))
        if self.frame_skip is None:
            steps = CONTROL_INTERVAL / self.time_step
            if abs(steps - round(steps)) > 1e-6 * steps:
                raise ValueError(
                    f"frame_skip: got None with time_step = {self.time_step:g} s, which does not "
                    f"divide the {CONTROL_INTERVAL * 1e3:g} ms control interval; give frame_skip "
                    "(DEM steps per env step, an integer >= 1)"
                )
            if round(steps) > MAX_FRAME_SKIP:
                raise ValueError(
                    f"time_step: got {self.time_step:g} s; with frame_skip None it must be >= "
                    f"{CONTROL_INTERVAL / MAX_FRAME_SKIP:g} s (at most {MAX_FRAME_SKIP} DEM "
                    "steps per 2 ms env step)"
                )
            resolved("frame_skip", int(round(steps)))
        # warmup_time alone is bounded in seconds; at a small time step (with frame_skip given)
        # its DEM steps are bounded too, or the warm-up before the first episode is hours long
        warmup_dem_steps = self.warmup_steps * self.frame_skip
        if warmup_dem_steps > MAX_WARMUP_DEM_STEPS:
            raise ValueError(
                f"warmup_time: got {self.warmup_time!r} s at time_step = {self.time_step:g} s, "
                f"{warmup_dem_steps:.3g} DEM steps; must be at most {MAX_WARMUP_DEM_STEPS:.3g} "
                "steps (warmup_time / time_step): a shorter warm-up or a larger time_step"
            )
        resolved("intruder_basal_rule", cfg.basal_friction.intruder_rule)
        # the packing fraction checked (its range, then the preset's table) and matched once,
        # with the first packing's scenario (the others' differ by their seed only)
        first = resolve_scenario(cfg, packing_fraction=self.packing_fraction, seed=0,
                                 cache_dir=self.cache_dir)  # fmt: skip
        resolved("_scenarios", {0: first})
        resolved("packing_fraction", float(first.packing_fraction))
        if self.packing_fraction_reference is None:  # the observed phi_local is relative to it
            resolved("packing_fraction_reference", self.packing_fraction)
        if self.F0 is None:
            if not cfg.drive.F0 > 0:
                raise ValueError(f"F0: got None; the preset's drive.F0 = {cfg.drive.F0!r}, not > 0")
            resolved("F0", float(cfg.drive.F0))
        if self.observation_force_reference is None:  # the observed forces are in units of it
            resolved("observation_force_reference", self.F0)
        if self.omega_max <= self.omega_min:
            raise ValueError(
                f"omega_max: got {self.omega_max!r}; must be > omega_min = {self.omega_min!r}"
            )
        omega = float(cfg.drive.omega) if self.omega is None else self.omega
        if self.action_mode == "frequency":
            omega = min(max(omega, self.omega_min), self.omega_max)
        if self.action_mode in SCHEDULE_MODES:
            self._resolve_schedule(resolved)
        resolved("omega", omega)
        if self.reward_mode == "dinkelbach":
            self._resolve_dinkelbach(resolved)
        elif self.dinkelbach_ratio is not None:
            raise ValueError(f"dinkelbach_ratio: got {self.dinkelbach_ratio!r}; only used with "
                             f"reward_mode 'dinkelbach' (reward_mode = {self.reward_mode!r})")
        else:
            defaults = dict(zip(
                ("progress_per_energy_weight", "forward_reward_weight", "energy_cost_weight"),
                REWARD_DEFAULTS[self.reward_mode], strict=True,
            ))  # fmt: skip
            for name, default in defaults.items():
                if getattr(self, name) is None:
                    resolved(name, default)
        self._resolve_horizon(resolved)
        x0 = float(cfg.intruder.start[0])
        target = float(cfg.intruder.target_x) if self.target_x is None else self.target_x
        # the bound of a config file's intruder.target_x: the centre of an intruder touching
        # the wall; a target beyond it is never reached (the episode would run to its limit)
        x_max = 0.5 * cfg.box.length_x - 0.5 * cfg.intruder.diameter
        if not x0 < target <= x_max:
            raise ValueError(
                f"target_x: got {target!r}; must be in (start x, box.length_x/2 - radius] = "
                f"({x0:g}, {x_max:g}] m (the drive pushes towards +x, and the intruder's centre "
                "stops a radius short of the wall)"
            )
        resolved("target_x", target)
        if self.resting_power is None:
            p0 = self.reference_resting_power if self.energy_measure == "drive_work" else 0.0
        else:
            p0 = float(self.resting_power)
        if self.reward_mode in ("episode_ratio", "dinkelbach") and not p0 > 0.0:
            raise ValueError(
                f"resting_power: got {self.resting_power!r}; must be > 0 with reward_mode = "
                f"{self.reward_mode!r} (the ratio is undefined before anything moves otherwise)"
            )
        resolved("resting_power", p0)
        w_omega = float(cfg.drive.omega) if self.warmup_omega is None else self.warmup_omega
        resolved("warmup_omega", float(w_omega))

    def _resolve_schedule(self, resolved) -> None:
        """The schedule modes' residual base, as a Schedule inside [omega_min, omega_max]."""
        from .schedules import Schedule  # schedules imports nothing of the env

        omega_min, omega_max = self.omega_min, self.omega_max
        base = self.residual_schedule
        if self.action_mode == "schedule_residual":
            if base is None:
                raise ValueError("residual_schedule: required with action_mode 'schedule_residual'"
                                 " (a Schedule or its dict: omega, amplitude, bias, waveform)")
            base = base if isinstance(base, Schedule) else _residual_base(base)
            if not omega_min <= base.omega <= omega_max:
                raise ValueError(f"residual_schedule.omega: got {base.omega!r}; must be in "
                                 f"[omega_min, omega_max] = [{omega_min:g}, {omega_max:g}]")
            lo, hi = self.schedule_bounds["bias"]
            if not lo <= base.bias <= hi:  # outside, the smallest action would jump into the box
                raise ValueError(f"residual_schedule.bias: got {base.bias!r}; must be in the "
                                 f"search box [{lo:.6g}, {hi:.6g}] rad")  # fmt: skip
            if base.phase != 0.0:  # the residual schedules are the family's, of phase 0
                raise ValueError(f"residual_schedule.phase: got {base.phase!r}; must be 0 (a "
                                 "corrected schedule starts from phase 0)")  # fmt: skip
            resolved("schedule_waveform", base.waveform)
        resolved("residual_schedule", base)

    def _resolve_dinkelbach(self, resolved) -> None:
        """reward_mode "dinkelbach": the Lagrangian of the v1 ratio at lambda, i.e. the weights
        (w_ppe, w_forward, w_energy) = (0, 1, lambda) on the ratio's energy W+ + P0 dt, so the
        return is [F0 (x_T - x_0) - lambda (W+ + P0 T)] / (F0 d_int). lambda has no default:
        it is the ratio to beat, a number of the task and of the policies so far."""
        lam = self.dinkelbach_ratio
        if lam is None:
            raise ValueError("dinkelbach_ratio: got None; required with reward_mode 'dinkelbach' "
                             "(lambda >= 0, the progress per energy to beat, e.g. the best "
                             "policy's episode_summary['progress_per_energy'])")  # fmt: skip
        if self.energy_measure != "drive_work":
            raise ValueError(f"energy_measure: got {self.energy_measure!r}; must be 'drive_work' "
                             "with reward_mode 'dinkelbach' (the ratio's energy W+ + P0 T)")
        weights = {"progress_per_energy_weight": 0.0, "forward_reward_weight": 1.0,
                   "energy_cost_weight": float(lam)}  # fmt: skip
        for name, value in weights.items():
            given = getattr(self, name)
            if given is not None and given != value:  # the resolved value is accepted again
                raise ValueError(f"{name}: got {given!r}; with reward_mode 'dinkelbach' the "
                                 "weights (w_ppe, w_forward, w_energy) are (0, 1, "
                                 "dinkelbach_ratio): give dinkelbach_ratio only")  # fmt: skip
            resolved(name, value)

    def _resolve_horizon(self, resolved) -> None:
        """observe_interval's horizon T (control steps) of the observed t / T: the keyword, or
        the env's own max_episode_steps; never guessed (gym.make's TimeLimit is out of sight)."""
        horizon, steps = self.observation_horizon, self.max_episode_steps
        if not self.observe_interval:
            if horizon is not None:
                raise ValueError(f"observation_horizon: got {horizon!r}; only used with "
                                 "observe_interval=True")  # fmt: skip
            return
        if horizon is None and steps is None:
            raise ValueError(
                "observation_horizon: got None with observe_interval=True and max_episode_steps "
                "None; give the episode length T (control steps) of the observed t / T, e.g. 250 "
                "for GranularIntruder-v1 (gym.make's max_episode_steps sets only its TimeLimit)"
            )
        if horizon is not None and steps is not None and horizon != steps:
            raise ValueError(f"observation_horizon: got {horizon!r}; must equal "
                             f"max_episode_steps = {steps!r} when both are given")  # fmt: skip
        resolved("observation_horizon", int(steps if horizon is None else horizon))

    def scenario(self, index: int) -> Scenario:
        """The scenario of packing number ``index`` (its seed): the task's configuration, the
        packing fraction and the packing's cache key and file, resolved once per task."""
        found = self._scenarios.get(index)
        if found is None:
            found = scenario_with_seed(self._scenarios[0], index)
            self._scenarios[index] = found
        return found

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
        """The task keywords (every field but the resolved :attr:`config` and scenarios)."""
        return tuple(f.name for f in dataclasses.fields(cls) if f.init)

    # -------------------------------------------------------------- derived quantities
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
        return float(disk_mass(rho, 0.5 * cfg.intruder.diameter, cfg.intruder.height))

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
        """The size of each block of the observation, in order (the env docstring's table)."""
        blocks = {
            "x_progress": 0 if self.exclude_current_positions_from_observation else 1,
            "y_position": 1,
            "velocity": 2,
            "drive": self.drive_size,
            "packing_fraction": 1,
            "coordination_number": 1,
            "force_sectors": N_OBSERVATION_SECTORS,
        }
        if self.observe_interval:
            blocks.update(
                contact_force=2,
                interval_progress=1,
                interval_work=1,
                elapsed_fraction=1,
                previous_action=self.action_size,
                applied_schedule=3 if self.action_mode in SCHEDULE_MODES else 0,
            )
        return blocks

    @property
    def observation_size(self) -> int:
        return sum(self.observation_structure.values())

    def observation_space(self) -> spaces.Box:
        n = self.observation_size
        return spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float32)

    def action_space(self) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(self.action_size,), dtype=np.float32)


#: The largest ``frame_skip``: 1e5 DEM steps (0.32 s at the presets' 3.2 us) per env step, a
#: whole episode's worth; beyond, one step is minutes of work and the agent controls nothing.
MAX_FRAME_SKIP = 100_000
#: The longest warm-up, s (25 x v1's 0.2 s): the warm-up is simulated once per packing, and
#: longer ones are hours of work before the first episode.
MAX_WARMUP_TIME = 5.0
#: The longest warm-up in DEM steps: MAX_WARMUP_TIME at 1 us (3x the steps of 5 s at the
#: presets' 3.2 us), so that a small time_step cannot make it hours long either.
MAX_WARMUP_DEM_STEPS = 5_000_000
#: Ranges and choices of the task keywords; their types come from TaskSpec's annotations
#: (dem_core.support.schema.check_arguments), so a keyword added there is type-checked at once.
ARGUMENT_RULES: dict[str, dict[str, Any]] = {
    "F0": POSITIVE,
    "action_mode": {"choices": ACTION_MODES},
    "omega_min": POSITIVE,
    "omega_max": POSITIVE,
    "omega": NON_NEGATIVE,
    "frame_skip": {"lo": 1, "hi": MAX_FRAME_SKIP},
    "reward_mode": {"choices": REWARD_MODES},
    "dissipation_floor": POSITIVE,
    "velocity_scale": POSITIVE,
    "packing_fraction_scale": POSITIVE,
    "packing_fraction_reference": PACKING_FRACTION,
    "observation_force_reference": POSITIVE,
    "n_packings": {"lo": 1},
    "reset_noise_scale": NON_NEGATIVE,
    "jam_window": POSITIVE,
    "jam_distance": NON_NEGATIVE,
    "max_episode_steps": {"lo": 1},
    "cache_dir": {"path": True},
    "basal_rule": BASAL_RULE,
    "intruder_basal_rule": BASAL_RULE,
    "packing_fraction": PACKING_FRACTION,
    "energy_measure": {"choices": ENERGY_MEASURES},
    "resting_power": NON_NEGATIVE,
    "warmup_time": {"lo": 0.0, "hi": MAX_WARMUP_TIME},
    "warmup_omega": NON_NEGATIVE,
    "schedule_waveform": {"choices": WAVEFORMS},
    "residual_scale": POSITIVE,
    "time_step": POSITIVE,
    "observation_horizon": {"lo": 1},
    "dinkelbach_ratio": NON_NEGATIVE,
}


#: The keys of a ``residual_schedule`` mapping: each is required but the phase (0 if given).
RESIDUAL_KEYS = ("omega", "amplitude", "bias", "waveform")


def _residual_base(value: Any) -> Any:
    """The Schedule of a ``residual_schedule`` mapping: every key of :data:`RESIDUAL_KEYS`
    given (a base of only an omega would silently be the constant push), no other but
    ``phase``; a ValueError naming the key otherwise."""
    from .schedules import Schedule

    if not isinstance(value, Mapping):
        raise ValueError(f"residual_schedule: got {value!r}; must be a Schedule or a mapping of "
                         f"{', '.join(RESIDUAL_KEYS)}")  # fmt: skip
    accepted = (*RESIDUAL_KEYS, "phase")
    for key in value:
        if key not in accepted:
            raise ValueError(f"residual_schedule.{key}: unknown key; accepted keys: "
                             f"{', '.join(accepted)}")  # fmt: skip
    for key in RESIDUAL_KEYS:
        if key not in value:
            raise ValueError(f"residual_schedule.{key}: missing required key (the base schedule "
                             f"needs each of {', '.join(RESIDUAL_KEYS)})")  # fmt: skip
    try:
        return Schedule.from_dict(value)
    except ValueError as exc:
        raise ValueError(f"residual_schedule.{exc}") from None


__all__ = [
    "ACTION_MODES",
    "ARGUMENT_RULES",
    "CONTROL_INTERVAL",
    "DEFAULT_MAX_EPISODE_STEPS",
    "ENERGY_MEASURES",
    "MAX_FRAME_SKIP",
    "MAX_WARMUP_DEM_STEPS",
    "MAX_WARMUP_TIME",
    "N_OBSERVATION_SECTORS",
    "REWARD_DEFAULTS",
    "REWARD_MODES",
    "SCHEDULE_MODES",
    "TaskSpec",
]
