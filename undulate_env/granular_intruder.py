# ruff: noqa: E501  (the env docstring's Markdown tables, as in Gymnasium's Swimmer-v5)
"""GranularIntruder-v1 (and -v0): steer a steel disk through a dense granular monolayer
(Gymnasium 1.x).

The physics is :mod:`dem_core`; this package is a thin layer, one module per concern:

* :mod:`~undulate_env.task` - the task keywords, their defaults and validation (``TaskSpec``);
* :mod:`~undulate_env.packings` - the prepared packings (cached per process), the pick at reset;
* :mod:`~undulate_env.observation` - the observation, in Numba, from :mod:`dem_core.measurement.observables`;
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
from dem_core.support.schema import Flag, Integer, validate

from .episode import EpisodeLogic, validate_action
from .observation import observe
from .packings import choose_packing, packing_template, perturb, start_template
from .task import ACTION_MODES, DEFAULT_MAX_EPISODE_STEPS, REWARD_MODES, TaskSpec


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
    The action space is a `Box(-1, 1, (1,), float32)` (`Box(-1, 1, (3,), float32)` in the
    schedule modes); its meaning depends on `action_mode`:

    | Num | action_mode   | Action                     | Control Min | Control Max | Maps to                                                 |
    |-----|---------------|----------------------------|-------------|-------------|---------------------------------------------------------|
    | 0   | `"angle"`     | force direction            | -1          | 1           | θ = a π/2 ∈ [-π/2, π/2], ω = 0, magnitude F0 (rad)      |
    | 0   | `"frequency"` | oscillation frequency      | -1          | 1           | ω = ω_min (ω_max/ω_min)^((a+1)/2) (rad/s, log scale)    |
    | 0   | `"amplitude"` | force magnitude            | -1          | 1           | \|F\| = F0 (a+1)/2 at the fixed `omega` (N)             |
    | 0-2 | `"schedule"`  | schedule parameters        | -1          | 1           | u = (a+1)/2 in the family's box: ω ∈ [ω_min, ω_max] (log), A ∈ [0, π/2], bias ∈ [-π/6, π/6] |
    | 0-2 | `"schedule_residual"` | correction of `residual_schedule` | -1  | 1           | u = u_base + `residual_scale` a (clipped to the box); a = 0 is the base schedule |

    In `"frequency"` and `"amplitude"` modes the phase θ is integrated continuously
    (dθ/dt = ω), so a change of ω or of |F| never makes the force direction jump; with ω held
    constant the drive is exactly the paper's sinusoid θ = ω t. Episodes start at θ = 0 (force
    along +x) with ω = `omega` (frequency mode) or |F| = F0 (amplitude mode).
    `undulate_env.Schedule` gives open-loop `"angle"`-mode actions: θ(t) = bias + A w(ωt) with
    a sine, triangle or square waveform w (the paper's sinusoid is the triangle of swing π/2,
    the constant push A = 0); `schedule.action_at_step(k, env.dt)` is the action of interval k.
    In the schedule modes the action selects a schedule of that family (waveform
    `schedule_waveform`, or the base's) and the env integrates its phase, holding at each control
    interval the direction the open-loop schedule has at the interval's midpoint: a constant
    action is exactly the open-loop `"angle"` rollout of its schedule (`undulate_env.schedules.
    vector_from_schedule` gives the action of a schedule), and a change of ω keeps the waveform's
    argument continuous. Actions outside [-1, 1] are clipped and counted (`info["action_clipped"]`,
    `info["n_clipped_actions"]`); a NaN or infinite action raises `ValueError`.

    ## Observation Space
    The observation is a `Box(-Inf, Inf, (n,), float32)`, computed in Numba from the DEM state
    (`dem_core.measurement.observables`), with n = 15 (`"angle"`) or 16 (the other modes), one
    more with `exclude_current_positions_from_observation=False`; `observe_interval=True` appends
    6 more (11 in the schedule modes), rows n+0 to n+5 (n+10) with n the size without them.
    In order:

    | Num     | Observation                                                          | Normalisation                           | Unit of the raw value |
    |---------|----------------------------------------------------------------------|-----------------------------------------|-----------------------|
    | excluded| intruder x progress (x - x_start) / (x_f - x_start)                   | 0 at the start, 1 at x_f                 | m                     |
    | 0       | intruder y                                                           | y / (L_y / 2)                            | m                     |
    | 1       | intruder velocity along x                                            | v_x / `velocity_scale`                   | m/s                   |
    | 2       | intruder velocity along y                                            | v_y / `velocity_scale`                   | m/s                   |
    | 3       | cos θ of the drive (the force direction in `"angle"` mode)           | none                                     |                       |
    | 4       | sin θ of the drive                                                   | none                                     |                       |
    | 5*      | `"frequency"`: current ω; `"amplitude"`: current \|F\|; schedule modes: the waveform's argument ωt + phase | 2 log(ω/ω_min)/log(ω_max/ω_min) - 1; \|F\|/F_ref; (arg mod 2π)/π - 1 |                  |
    | 5 (6)   | local packing fraction within 2.5 d_int of the intruder              | (φ_loc - φ_ref) / `packing_fraction_scale` |                       |
    | 6 (7)   | coordination number Z of the grains within 2 d_int                   | Z / 6                                    |                       |
    | 7-14 (8-15) | summed \|F\| of grain-grain contacts within 2.5 d_int, 8 sectors of 45° by the angle of the contact point about the intruder, sector 0 centred on +x (ahead), counter-clockwise | / F_ref | N |
    | n+0, n+1 | `observe_interval`: net contact force on the intruder from grains and walls (x, y): the resultant of the contact forces the next DEM step applies (the sectors' contact pass); not the drive, not basal friction | / F_ref | N |
    | n+2     | `observe_interval`: the last control interval's progress Δx (0 at reset)                  | Δx / d_int                               | m                     |
    | n+3     | `observe_interval`: the last interval's drive work max(ΔW, 0), the ΔW+ the v1 reward charges (0 at reset) | / (F_ref d_int)            | J                     |
    | n+4     | `observe_interval`: elapsed fraction of the episode t / T                                 | k / `observation_horizon` after k steps (0 at reset; not clipped) |        |
    | n+5 (n+5 - n+7) | `observe_interval`: the previous action, clipped to [-1, 1] (zeros at reset); 3 numbers in the schedule modes | none         |                       |
    | (n+8 - n+10) | `observe_interval`, schedule modes: the schedule played this interval, its point u of the family's box after the residual and the clip (at reset: that of the zero action, in `"schedule_residual"` the base) | 2u - 1, the `"schedule"` action of that schedule | |

    (*) absent in `"angle"` mode; indices in parentheses are those of the other modes.
    φ_loc is the exact area of the disks (intruder included) inside the circle divided by the
    part of the circle inside the box; φ_ref is `packing_fraction_reference`, by default the
    task's nominal packing fraction φ; F_ref is `observation_force_reference`, by default the
    task's F0. Z counts grain-grain and grain-intruder contacts. The sectors follow the paper's
    Fig. 7(a).
    `observe_interval` is named for what it adds: the control interval just played (what the
    medium pushed back with, what the interval gained and cost, the action and schedule that
    played it) and where it falls in the fixed-horizon episode, the terms of the return's next
    increment that a critic otherwise has to infer from velocities and sectors. With `gym.make`,
    whose `max_episode_steps` sets only its `TimeLimit`, give T as `observation_horizon`.
    `env.unwrapped.observation_structure` gives the size of each block. Regardless of
    `exclude_current_positions_from_observation`, the position is in `info["x_position"]` and
    `info["y_position"]`.

    ## Rewards
    `GranularIntruder-v1` (the task to use) and `GranularIntruder-v0` (kept as it was) differ only
    in keyword defaults: v1 is `reward_mode="episode_ratio"`, `energy_measure="drive_work"`,
    `warmup_time=0.2` (`undulate_env.V1_DEFAULTS`).

    **v1: the episode's progress per energy.** With x_0 the intruder's x at the start of the
    episode, W+_t the drive's work so far counted per control interval and never refunded
    (sum of max(ΔW_k, 0)), and P0 the resting cost (W), the running ratio is

        R_t = F0 (x_t - x_0) / (W+_t + P0 t),      R_0 = 0,

    and the reward is its increment, r_t = R_t - R_{t-1} (*reward_progress_per_energy*). The
    return of any episode therefore *equals* its progress per energy F0 Δx / (W+ + P0 T),
    whatever the order in which progress and energy came (no pay for bursts), and it is what
    `episode_summary["progress_per_energy"]` reports.
    Why these choices:
    - *The drive's work, not the dissipation.* The drive pays for the energy it stores in the
      medium (compressed contacts, moving grains) when it stores it; charging the dissipation
      would let a policy bank free energy in elastic stress (measured: 33% of a constant push's
      work over 0.5 s from rest). Negative work (the medium pushing the intruder back against
      the force) is not refunded, so storing and releasing never pays.
    - *The resting cost P0.* With the work charged, a force along x gives F0 Δx / W = 1 at any
      speed, so a bare ratio would crown the slowest push. P0 t charges time, like a basal
      metabolic rate in a cost of transport: the ratio then has its optimum at a finite speed.
      The default (`resting_power=None`) is the medium's own power scale
      P_ref = μ_d,int m_int g sqrt(g d_int): what the intruder's basal friction dissipates when
      it slides alone at the granular velocity scale sqrt(g d_int) (small preset: 0.7 x 5.65 g x
      9.81 m/s² x 0.396 m/s = 15.4 mW). It is well below the drive power of moving gaits
      (60-180 mW measured) and dominates only for a stalled intruder, where the ratio then
      measures speed. `docs/leaderboard.md` shows how rankings move at P0/2 and 2 P0.
    There is no floor: P0 > 0 keeps the denominator positive from the first step.

    **The other modes.** Over one control interval, with dx the intruder's displacement along x
    and E the interval's energy (`energy_measure="dissipated"`: E_diss, the energy dissipated
    by the whole system - basal friction, normal and tangential damping, Coulomb slip, the core's
    ledger - plus P0 dt if a `resting_power` is given; `"drive_work"`: max(ΔW, 0) + P0 dt), the
    reward is the sum of three terms, each in `info`:

    - *reward_progress_per_energy* = w_ppe F0 dx / (max(E, 0) + E_floor) (v0's per-step
      ratio; E_floor = `dissipation_floor` x F0 x d_int, default 1.28e-5 J); in `"episode_ratio"`
      mode w_ppe (R_t - R_{t-1}) instead.
    - *reward_forward* = w_forward dx / d_int.
    - *reward_energy* = -w_energy E / (F0 d_int).

    `reward_mode="progress_per_energy"` (v0's default) sets (w_ppe, w_forward, w_energy) =
    (1, 0, 0), `"episode_ratio"` (v1's) (1, 0, 0), `"dinkelbach"` (0, 1, λ) (below), and
    `reward_mode="lagrangian"` (0, 1, 0.1),
    i.e. progress minus weighted energy, (F0 dx - 0.1 E) / (F0 d_int), for tracing the
    speed-energy frontier by sweeping w_energy (in v1, E includes P0 dt). (Measured on v0 at
    φ = 0.80 under the paper's sinusoid, ω = 100 rad/s: E_diss is about 1.8e-4 J per 2 ms
    interval, about 14 E_floor, and F0 dx / E_diss about 0.57, so weight 1 would make standing
    still pay.) Any weight given explicitly (`progress_per_energy_weight`,
    `forward_reward_weight`, `energy_cost_weight`) overrides the mode's default.
    `info` also holds the energies of the interval (J): `drive_work`, `dissipated_energy`
    (= E_diss), `dissipated_basal`, `dissipated_normal_damping`,
    `dissipated_tangential_damping`, `dissipated_coulomb_slip`, `dissipation_floor` (E_floor),
    `charged_energy` (E), `resting_energy` (P0 dt), `running_ratio` (R_t) and
    `kinetic_energy` (J, now).

    **`reward_mode="dinkelbach"`: the ratio's Lagrangian at a fixed λ.** With λ =
    `dinkelbach_ratio` (dimensionless, as the ratio) the reward is

        r_t = [F0 Δx_t - λ (max(ΔW_t, 0) + P0 dt)] / E_scale,      E_scale = F0 d_int,

    with the v1 ratio's own Δx, ΔW+ and P0 (`energy_measure="drive_work"` and P0 > 0 are
    required), so the return is [F0 (x_T - x_0) - λ (W+ + P0 T)] / (F0 d_int): the
    Lagrangian mode with its weights fixed at (0, 1, λ). `reward_forward` is the progress term,
    `reward_energy` the charged one (`reward_progress_per_energy` is 0).
    Dinkelbach: with D = W+ + P0 T > 0 the return is positive exactly when F0 Δx / D > λ, so
    at λ = the best ratio so far any positive return is a better ratio, and at λ = the optimal
    ratio the return's maximisers are the ratio's (its optimum is 0). (Over random episodes
    this holds for the ratio of expectations E[F0 Δx] / E[D].) The
    summary's `progress_per_energy` stays the v1 ratio, the score, in every mode. λ has no
    default: the ratio to beat moves with the medium, F0 and P0, and a fixed number would
    silently be another objective (λ = 0 is pure progress).

    ## Starting State
    `reset(seed=s)` loads cached packing number s % `n_packings` (`dem_core.preparation.cache`; built on first
    use, then loaded in milliseconds and kept in memory), with the intruder at the preset's
    start; `options={"packing": k}` picks packing k; without a seed the packing is drawn from the
    env's generator. With `warmup_time` = 0 (v0) the packing is at rest. With `warmup_time` > 0
    (v1: 0.2 s) the episode starts from a *driven* state: the packing after `warmup_time` under
    the reference schedule, the paper's sinusoid F = |F0 cos ωt| i + F0 sin ωt j at
    ω = `warmup_omega` (default the preset's 100 rad/s, about 3 periods), integrated exactly by
    the core. Each packing's warm state is built once (100 control intervals, a few seconds),
    saved beside the packing (`<packing>-warm<key>.h5`, atomic, with its key; rebuilt when stale)
    and kept in memory, so a reset costs a copy. The episode's origin (x_0, t = 0, energies) is
    taken after the warm-up: the warm-up is not part of the episode, and the medium around the
    intruder is already flowing, so a 1 s episode measures a gait rather than a start-up
    (from rest, a constant push stalls within 0.5 s while storing a third of its work). With `reset_noise_scale` = s > 0, U(-s, s) m/s is added to each velocity
    component of every body. Everything is deterministic given the seed.

    ## Episode End
    ### Termination
    When the intruder reaches x >= x_f (`info["episode_summary"]["outcome"] == "reached_target"`).

    ### Truncation
    The registered episode length is 250 control intervals for v1 (0.5 s of physical time after
    the 0.2 s warm-up: at least 3 periods of any ω >= 40 rad/s) and 500 for v0 (1 s from rest),
    by Gymnasium's `TimeLimit`, or `gym.make(..., max_episode_steps=N)`; the env cannot see that
    wrapper, so it puts the episode summary into `info` only when it ends the episode itself:
    at x_f, on a jam with `truncate_on_jam`, or at its own `max_episode_steps` keyword (direct
    construction, the vector env). For the summary at a `TimeLimit`'s truncation, wrap the made
    env in `undulate_env.EpisodeSummary` (outside `TimeLimit`), or call
    `env.unwrapped.episode_summary()`.
    The intruder is *jammed* while it has gained less than `jam_distance` x d_int of new ground
    over the last `jam_window` seconds (`info["jammed"]`, `dem_core.measurement.jam.JamDetector`, the detector
    the sweep runs use); with `truncate_on_jam=True` that ends the episode.
    On the last step `info["episode_summary"]` holds `outcome` ("reached_target", "jammed" or
    "time_cap", the names of `dem_core.measurement.jam`), `transit_time` (s, until x_f or the end), `net_progress` (m), `path_length` (m),
    `mean_velocity` (m/s), `total_dissipated_energy` (J), `total_drive_work` (J),
    `progress_per_energy` (v1: F0 x net progress / (W+ + P0 T), the episode's return; v0:
    F0 x net progress / (total dissipation + E_floor)), `total_positive_work` (W+),
    `total_charged_energy`, `resting_power` (P0), `episode_time` (T), and
    `info["is_success"]` (reached) for SB3's callbacks.

    ## Arguments
    ```python
    import gymnasium as gym
    import undulate_env
    env = gym.make("GranularIntruder-v1", action_mode="frequency", packing_fraction=0.807)
    ```

    | Parameter | Type | Default | Description |
    |-----------|------|---------|-------------|
    | `preset` | **str**, mapping or `SimulationConfig` | `"small"` | DEM preset (`"small"`, `"paper"`, a YAML path, a mapping) |
    | `config_overrides` | **dict** | `None` | nested overrides merged into the preset (`dem_core.load_config`) |
    | `packing_fraction` | **float** | preset default | a key of the preset's packings table |
    | `F0` | **float** | preset drive F0 (0.8 N) | force magnitude (N) |
    | `action_mode` | **str** | `"angle"` | `"angle"`, `"frequency"`, `"amplitude"`, `"schedule"` or `"schedule_residual"` (see Action Space) |
    | `omega_min`, `omega_max` | **float** | `1`, `1000` | frequency range of the `"frequency"` and schedule modes (rad/s) |
    | `omega` | **float** | preset drive ω (100 rad/s) | initial ω (`"frequency"`), fixed ω (`"amplitude"`) |
    | `frame_skip` | **int** | 2 ms / `time_step` (625) | DEM steps per env step (625 x 3.2 µs = 2 ms; at most 100000); `env.dt` is the control interval |
    | `time_step` | **float** | preset's (3.2e-6) | s, the DEM time step of the episodes (the packings stay those prepared at the preset's); e.g. for a time-step convergence check. A larger one changes the contact dynamics: at 6.25e-6 the grain-grain restitution is 1.6-1.8% off the exact contact law's, above the 1% the default is held to, so such episodes are not comparable with the leaderboard's (docs/benchmarks.md) |
    | `reward_mode` | **str** | `"progress_per_energy"` (v1: `"episode_ratio"`) | or `"lagrangian"`, `"dinkelbach"` (see Rewards) |
    | `dinkelbach_ratio` | **float** | `None` | λ >= 0 of `reward_mode="dinkelbach"` (required there, refused with the other modes) |
    | `progress_per_energy_weight` | **float** | mode default | w_ppe |
    | `forward_reward_weight` | **float** | mode default | w_forward |
    | `energy_cost_weight` | **float** | mode default | w_energy |
    | `dissipation_floor` | **float** | `1e-3` | E_floor in units of F0 d_int |
    | `velocity_scale` | **float** | `0.1` | m/s, velocity normalisation of the observation |
    | `packing_fraction_scale` | **float** | `0.02` | normalisation of φ_loc - φ_ref |
    | `packing_fraction_reference` | **float** | `packing_fraction` | φ_ref, the reference of the observed local packing fraction (fixed across media in `GranularIntruderUnknownMedium-v0`) |
    | `observation_force_reference` | **float** | `F0` | N, F_ref: the unit of the observed forces and drive amplitude (and F_ref d_int of the observed work); the reward keeps F0 (fixed across drive forces in `GranularIntruderUnknownForce-v0`) |
    | `n_packings` | **int** | `8` | number of cached packings (seeds 0..n-1) |
    | `reset_noise_scale` | **float** | `0` | m/s, uniform velocity perturbation at reset |
    | `jam_window` | **float** | `0.2` | s, window of the jam detector |
    | `jam_distance` | **float** | `0.1` | in d_int, least progress over the window |
    | `truncate_on_jam` | **bool** | `False` | end the episode when jammed |
    | `max_episode_steps` | **int** | `None` | the env truncates itself here, with the summary in `info` (`gym.make`'s `TimeLimit` is separate) |
    | `exclude_current_positions_from_observation` | **bool** | `True` | omit x progress from the observation |
    | `observe_interval` | **bool** | `False` | append the last interval's contact force, progress, drive work, t / T, previous action and applied schedule (see Observation Space) |
    | `observation_horizon` | **int** | `None` (`max_episode_steps`) | T of the observed t / T, control steps; only with `observe_interval`, and required there when `max_episode_steps` is None (`gym.make`); equal to it when both are given |
    | `render_mode` | **str** | `None` | `"rgb_array"` or `"human"` |
    | `width`, `height` | **int** | `512` | frame size (pixels) |
    | `render_force_chains` | **bool** | `False` | draw grain-grain contact forces as lines |
    | `cache_dir` | **str** | `None` | packing cache (default `$UNDULATE_CACHE_DIR` or `~/.cache/undulate/packings`) |
    | `target_x` | **float** | preset's x_f | m, the finish line (does not change the packings; e.g. for a curriculum) |
    | `energy_measure` | **str** | `"dissipated"` (v1: `"drive_work"`) | energy the reward charges (see Rewards) |
    | `resting_power` | **float** | `None` | W, resting cost P0 (None: P_ref with `"drive_work"`, 0 with `"dissipated"`) |
    | `schedule_waveform` | **str** | `"triangle"` | `"sine"`, `"triangle"` or `"square"`: the waveform of `"schedule"` mode |
    | `residual_schedule` | **dict** | `None` | the base schedule of `"schedule_residual"` mode (omega, amplitude, bias, waveform) |
    | `residual_scale` | **float** | `0.25` | the residual's step in the unit box per unit action |
    | `warmup_time` | **float** | `0` (v1: `0.2`) | s, warm-up before the episode (see Starting State; at most 5 s and 5e6 DEM steps) |
    | `warmup_omega` | **float** | preset drive ω (100 rad/s) | rad/s, the reference sinusoid of the warm-up |
    | `basal_rule` | **str** | preset's (`"coulomb"`) | basal friction rule: `"coulomb"` (dt-independent), `"stop"` (the paper's sentence as written; dt-dependent creep), `"stop_end_of_step"`, `"coulomb_before_drive"` (the hold tested before the drive is added; docs/model.md) |
    | `intruder_basal_rule` | **str** | `None` (the basal rule for every body) | the intruder's own basal rule, one of the same names: e.g. grains under `"stop"` and the intruder under `"coulomb"` |

    ## Vector env
    `gym.make_vec("GranularIntruder-v1", num_envs=N)` gives `undulate_env.vector.
    GranularIntruderVectorEnv`: N systems stepped by one parallel Numba call (next-step autoreset
    by default); `undulate_env.sb3.GranularIntruderSB3VecEnv` wraps it for stable-baselines3.

    ## Version History
    * v1: the reward's return is the episode's progress per energy F0 Δx / (W+ + P0 T) (drive's
      work, resting cost P0, no floor); episodes start from a cached driven state (0.2 s
      warm-up under the paper's sinusoid).
    * v0: Initial version (per-step ratio F0 dx / (E_diss + E_floor), episodes from rest).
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
        self.sim = start_template(self.task, k).copy()
        perturb(self.sim, self.task, self.np_random)
        info = self._episode.begin(self.sim, k)
        obs, info = self._episode.observe(self.sim)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.sim is None:
            raise RuntimeError("GranularIntruderEnv: call reset() before step()")
        value = validate_action(action, size=self.task.action_size)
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
            self._viewer = HumanViewer("GranularIntruder")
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
    "validate_action",
]
