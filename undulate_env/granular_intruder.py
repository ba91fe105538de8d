# ruff: noqa: E501  (the env docstring's Markdown tables, as in Gymnasium's Swimmer-v5)
"""GranularIntruder-v0: steer a steel disk through a dense granular monolayer (Gymnasium 1.x).

The physics is :mod:`dem_core`; this package is a thin layer, one module per concern:

* :mod:`~undulate_env.task` - the task keywords, their defaults and validation (``TaskSpec``);
* :mod:`~undulate_env.packings` - the prepared packings (cached per process), the pick at reset;
* :mod:`~undulate_env.observation` - the observation, in Numba, from :mod:`dem_core.observables`;
* :mod:`~undulate_env.episode` - actions onto the drive, the reward from the core's energy
  ledger, termination and the episode summary (``EpisodeLogic``, shared with the vector env);
* this module - the env class, with the documentation of all of it.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import EzPickle

from dem_core import Simulation
from dem_core.schema import Flag, Integer, validate

from .episode import EpisodeLogic, validate_action
from .observation import observe
from .packings import choose_packing, packing_template, perturb
from .task import (
    ACTION_MODES,
    DEFAULT_MAX_EPISODE_STEPS,
    REWARD_MODES,
    TaskSpec,
    resolve_spec,
)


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
    `gym.make` limits an episode to 500 control intervals (1 s of physical time by default) by
    Gymnasium's `TimeLimit`, or to `gym.make(..., max_episode_steps=N)`; the env cannot see that
    wrapper, so it puts the episode summary into `info` only when it ends the episode itself:
    at x_f, on a jam with `truncate_on_jam`, or at its own `max_episode_steps` keyword (direct
    construction, the vector env). For the summary at a `TimeLimit`'s truncation, wrap the made
    env in `undulate_env.EpisodeSummary` (outside `TimeLimit`), or call
    `env.unwrapped.episode_summary()`.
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
    | `max_episode_steps` | **int** | `None` | the env truncates itself here, with the summary in `info` (`gym.make`'s `TimeLimit` is separate) |
    | `exclude_current_positions_from_observation` | **bool** | `True` | omit x progress from the observation |
    | `render_mode` | **str** | `None` | `"rgb_array"` or `"human"` |
    | `width`, `height` | **int** | `512` | frame size (pixels) |
    | `render_force_chains` | **bool** | `False` | draw grain-grain contact forces as lines |
    | `cache_dir` | **str** | `None` | packing cache (default `$UNDULATE_CACHE_DIR` or `~/.cache/undulate/packings`) |
    | `target_x` | **float** | preset's x_f | m, the finish line (does not change the packings; e.g. for a curriculum) |
    | `basal_rule` | **str** | preset's (`"coulomb"`) | basal friction rule: `"coulomb"` (dt-independent), `"stop"` (the paper's sentence as written; dt-dependent creep), `"stop_end_of_step"`, `"coulomb_before_drive"` (the hold tested before the drive is added; docs/model.md) |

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
        task: TaskSpec | None = None,
        *,
        render_mode: str | None = None,
        width: int = 512,
        height: int = 512,
        render_force_chains: bool = False,
        **task_kwargs: Any,
    ):
        """``task``: the task (:class:`~undulate_env.task.TaskSpec`, which owns the defaults and
        the validation of its keywords); or its keywords (the table above) given here instead,
        as ``gym.make`` does. ``render_mode``, ``width``, ``height``, ``render_force_chains``:
        rendering."""
        if task is not None and task_kwargs:
            raise TypeError(
                f"GranularIntruderEnv: give a TaskSpec or task keywords, not both (got task and "
                f"{sorted(task_kwargs)})"
            )
        if task is not None and not isinstance(task, TaskSpec):
            raise TypeError(f"task: expected a TaskSpec, got {type(task).__name__}")
        EzPickle.__init__(
            self, task, render_mode=render_mode, width=width, height=height,
            render_force_chains=render_force_chains, **task_kwargs,
        )  # fmt: skip
        self.task = task if task is not None else TaskSpec(**task_kwargs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode = {render_mode!r}: must be None or one of "
                f"{self.metadata['render_modes']}"
            )
        self.render_mode = render_mode
        self.width = validate(Integer(1), width, ValueError, "width")
        self.height = validate(Integer(1), height, ValueError, "height")
        self.render_force_chains = validate(Flag, render_force_chains, ValueError,
                                            "render_force_chains")  # fmt: skip
        self.action_space = self.task.action_space()
        self.observation_space = self.task.observation_space()
        self.observation_structure = self.task.observation_structure
        self.sim: Simulation | None = None
        self._episode = EpisodeLogic(self.task, self.task.max_episode_steps)
        self._viewer = None

    @property
    def episode(self) -> EpisodeLogic:
        """The running episode's bookkeeping (:class:`~undulate_env.episode.EpisodeLogic`: its
        limit, clipped actions, jam state; ``apply_action`` / ``finish`` step it by hand)."""
        return self._episode

    @property
    def dt(self) -> float:
        """Physical time per env step (s)."""
        return self.task.control_interval

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        seed = validate(Integer(0, optional=True), seed, ValueError, "seed")
        super().reset(seed=seed)
        k = choose_packing(self.task, self.np_random, seed, options)
        self.sim = packing_template(self.task, k).copy()
        perturb(self.sim, self.task, self.np_random)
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


class EpisodeSummary(gym.Wrapper):
    """Puts the env's episode summary (and ``is_success``) into the ``info`` of the step that ends
    an episode, whoever ended it: apply it outside ``TimeLimit``, e.g.
    ``EpisodeSummary(gym.make("GranularIntruder-v0", max_episode_steps=N))``. Steps on which the
    env already gave the summary pass unchanged."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if (terminated or truncated) and "episode_summary" not in info:
            info = {
                **info,
                "episode_summary": self.env.unwrapped.episode_summary(),
                "is_success": bool(terminated),
            }
        return obs, reward, terminated, truncated, info


__all__ = [
    "ACTION_MODES",
    "DEFAULT_MAX_EPISODE_STEPS",
    "EpisodeSummary",
    "REWARD_MODES",
    "EpisodeLogic",
    "GranularIntruderEnv",
    "TaskSpec",
    "observe",
    "packing_template",
    "resolve_spec",
    "validate_action",
]
