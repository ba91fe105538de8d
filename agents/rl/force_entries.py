"""The entries of the GranularIntruderUnknownForce-v0 board and how one episode of each is played.

An *entry* is named on the command line as ``NAME=KIND:SOURCE`` (:func:`parse_entry`); its
*kind* (a key of :data:`KINDS`) turns the source into one :class:`Player` per training seed (one
for the non-learned kinds). A player knows the controller keywords its episodes are played with
(the action mode and, for a model, what it observes) and gives, per episode, the actor
``act(task, k, obs) -> action`` of step k. Every episode is the registered task's
``reset(seed=packing, options={"F0": force})``: v1 at phi = 0.80 on packing ``packing`` under
the drive force ``force``, with the task's own reward (its return is the episode's progress per
energy, whatever reward a model was trained with).

The kinds:

* ``schedule:BEST.json`` (family ``open_loop``): the ``schedule`` of a search's ``best.json``
  (:class:`undulate_env.Schedule`), played in ``"angle"`` mode with float64 actions, the angle at
  each control interval's midpoint (:meth:`undulate_env.Schedule.action_at_step`);
* ``clairvoyant:SEARCH_DIR`` (``reference``): per force, the schedule tuned for that force
  (:func:`agents.rl.force_headroom.search_dir`), played knowing the drawn force;
* ``learned:RUN[,RUN...][@N|@final]`` (``learned``): a model trained by ``undulate train`` on
  this task (:func:`agents.rl.evaluate.load_model`: PPO, SAC or TQC with its VecNormalize
  statistics and time feature), deterministic, at the checkpoint of ``RUN/validation_best.json``
  (or ``@N``: the checkpoint of N env steps; ``@final``: the final model); one player per run,
  its ``train_seed`` the run's seed;
* ``stochastic:RUN...`` (``control``): the same with sampled actions, torch seeded per episode
  from (``--stochastic-seed``, packing, F0) and gSDE's noise resampled at the episode start and
  every ``sde_sample_freq`` steps, as in training;
* ``zero_action:RUN...`` (``control``): action 0 in the model's ``"schedule_residual"`` mode,
  which plays the residual's base schedule (only the run's ``config.yaml`` is read);
* ``distilled:RUN...`` (``control``): the open-loop distillation ``RUN/distillation.json``
  (:func:`agents.rl.force_leaderboard.distill`): the action of step k is the table's row of the
  phase bin of step k (:func:`phase_bin`), in the model's action mode;
* ``feedback_rule:BEST.json`` (``closed_loop_rule``): a rule of :mod:`agents.rl.medium_bars`
  (``feedback_rule`` or ``feedback_gains``, the ``schedule`` of its search's ``best.json``), the
  angle of step k from that step's observation;
* ``harmonics:BEST.json`` (``open_loop``): the wider open loop of :mod:`agents.rl.medium_bars`
  (a bias and three harmonics).

One more kind is a few lines: a function of ``(spec, overrides)`` returning its players, under
``@entry_kind(name, family)`` (see ``_rule_entry``).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from undulate_env import UNKNOWN_FORCE_DRIVE_FORCES, UNKNOWN_FORCE_ENV_ID

from .leaderboard import ROW_FIELDS as LEADERBOARD_FIELDS
from .leaderboard import episode_row

ENV_ID = UNKNOWN_FORCE_ENV_ID
#: The drive forces of the task, N: every packing is played under each.
FORCES = tuple(float(f) for f in UNKNOWN_FORCE_DRIVE_FORCES)
#: The plan's packings: training 0-7, validation 8-23, test 100-163 (held out).
N_TRAINING = 8
VALIDATION = tuple(range(8, 24))
TEST = tuple(range(100, 164))
#: The env's packing range (n_packings) is widened to this (and to any packing beyond it).
N_PACKINGS = 164
#: Phase bins of the open-loop distillation.
N_BINS = 16
#: The rows' families (the plan's).
FAMILIES = ("open_loop", "closed_loop_rule", "learned", "control", "reference")

#: The keywords a model brings from its training (its action mode and what it observes).
CONTROLLER_KEYS = (
    "action_mode", "omega_min", "omega_max", "omega", "schedule_waveform",
    "residual_schedule", "residual_scale", "observe_interval", "observation_horizon",
    "velocity_scale", "packing_fraction_scale", "exclude_current_positions_from_observation",
)  # fmt: skip
#: The training's reward keywords: the board plays the task's reward instead.
REWARD_KEYS = ("reward_mode", "dinkelbach_ratio", "progress_per_energy_weight",
               "forward_reward_weight", "energy_cost_weight", "dissipation_floor")  # fmt: skip
#: Keywords of the training's own set-up, not of the task.
LOCAL_KEYS = ("n_packings", "cache_dir", "render_mode", "width", "height",
              "render_force_chains", "capacity_factor")  # fmt: skip

Actor = Callable[[Any, int, np.ndarray], np.ndarray]


# ------------------------------------------------------------------------------ packings
def split_of(packing: int) -> str:
    """``validation`` (8-23), ``test`` (100-163) or ``other``."""
    p = int(packing)
    return "validation" if p in VALIDATION else "test" if p in TEST else "other"


def check_packings(packings: Sequence[int], *, test: bool = False,
                   command: str = "evaluate") -> list[int]:  # fmt: skip
    """The packings as ints, or a ValueError: a training packing (0-7) always; a test packing
    (100-163) unless ``test`` (with ``command`` ``evaluate``; ``curve`` and ``distill`` never
    play them); a packing twice."""
    ps = [int(p) for p in packings]
    if not ps:
        raise ValueError("--packings: need at least one")
    if len(set(ps)) != len(ps):
        raise ValueError(f"--packings: {ps} names a packing twice")
    if train := [p for p in ps if p < N_TRAINING]:
        raise ValueError(f"--packings: got {train[0]}; packings 0-{N_TRAINING - 1} are the "
                         "task's training packings, never scored")  # fmt: skip
    held = [p for p in ps if p in TEST]
    if held and command != "evaluate":
        raise ValueError(f"--packings: got {held[0]}; packings 100-163 are the held-out test "
                         f"set, played once per entry by `evaluate --test` at the end: `{command}` "
                         "chooses things, on the validation packings 8-23 only")  # fmt: skip
    if held and not test:
        raise ValueError(f"--packings: got {held[0]}; packings 100-163 are the held-out test "
                         "set of the evaluation plan (docs/leaderboard.md), played once per "
                         "entry at the end and never used to choose anything: pass --test to "
                         "play them")  # fmt: skip
    return ps


# ------------------------------------------------------------------------------ envs
def registered_kwargs() -> dict[str, Any]:
    """The task's keywords as registered, with its episode limit."""
    import gymnasium as gym

    import undulate_env  # noqa: F401  (registers the ids)

    spec = gym.spec(ENV_ID)
    return {**spec.kwargs, "max_episode_steps": spec.max_episode_steps}


def env_kwargs(controller: Mapping[str, Any], overrides: Mapping[str, Any] | None,
               packing: int) -> dict[str, Any]:  # fmt: skip
    """The keywords of the env an episode on ``packing`` is played in: the task's, the
    controller's (its action mode and observation), ``overrides`` (tests only: shorter episodes)
    and ``n_packings`` wide enough that ``reset(seed=packing)`` plays packing ``packing``."""
    kw = {**registered_kwargs(), **controller, **(overrides or {})}
    if not kw.get("observe_interval"):  # the horizon of t/T only goes with the interval blocks
        kw.pop("observation_horizon", None)
    kw["n_packings"] = max(N_PACKINGS, int(packing) + 1)
    return kw


@functools.lru_cache(maxsize=4)
def _cached_env(key: str):
    from undulate_env.unknown_medium import UnknownMediumEnv

    return UnknownMediumEnv(**json.loads(key))


def task_env(controller: Mapping[str, Any], overrides: Mapping[str, Any] | None, packing: int):
    """The env of :func:`env_kwargs` (one per set of keywords and process, reused: every episode
    starts from its seeded reset, so an env's past does not matter)."""
    return _cached_env(canonical(env_kwargs(controller, overrides, packing)))


def canonical(obj: Any) -> str:
    """A JSON text of ``obj`` that two equal settings share (keys sorted, tuples as lists)."""
    return json.dumps(obj, sort_keys=True, default=str)


def play_episode(env, actor: Actor, packing: int, force: float,
                 record: bool = False) -> tuple[dict[str, Any], np.ndarray | None]:  # fmt: skip
    """One episode from ``env.reset(seed=packing, options={"F0": force})``, the action of step
    k ``actor(task, k, obs)``: the episode summary with its ``return`` (the sum of the rewards)
    and ``packing``, and with ``record`` the actions played (clipped to [-1, 1], one row per
    step)."""
    obs, _ = env.reset(seed=int(packing), options={"F0": float(force)})
    task = env.task
    ret, k, actions = 0.0, 0, []
    while True:
        a = actor(task, k, obs)
        obs, reward, terminated, truncated, info = env.step(a)
        if record:
            actions.append(np.clip(np.asarray(a, dtype=np.float64).reshape(-1), -1.0, 1.0))
        ret += float(reward)
        k += 1
        if terminated or truncated:
            break
    summary = dict(info.get("episode_summary") or env.episode_summary())
    summary.update({"return": ret, "packing": int(packing),
                    "control_interval": float(task.control_interval)})  # fmt: skip
    return summary, (np.array(actions) if record else None)


# ------------------------------------------------------------------------------ phase bins
def schedule_phase(omega: float, k: int, control_interval: float) -> float:
    """The base schedule's phase at control interval k, in [0, 2 pi): omega ((k + 1/2) dt) mod
    2 pi, at the interval's midpoint, where ``"schedule_residual"`` mode samples the schedule
    (:meth:`undulate_env.Schedule.action_at_step`; the base schedule's own phase is 0)."""
    return (float(omega) * ((int(k) + 0.5) * float(control_interval))) % (2.0 * math.pi)


def phase_bin(omega: float, k: int, control_interval: float, n_bins: int = N_BINS) -> int:
    """The bin of :func:`schedule_phase`: floor(n_bins phase / 2 pi), bin 0 from phase 0."""
    phase = schedule_phase(omega, k, control_interval)
    return min(int(phase * n_bins / (2.0 * math.pi)), n_bins - 1)


# ------------------------------------------------------------------------------ entries
@dataclass(frozen=True)
class EntrySpec:
    """An entry as named on the command line: ``NAME=KIND:SOURCE[@CHECKPOINT]``."""

    name: str
    kind: str
    source: str
    checkpoint: str | None = None  # learned kinds: env steps, "final"; None: validation_best
    seed: int = 0  # the stochastic control's torch seed


@dataclass
class Player:
    """What plays an entry's episodes (one training seed of it): the controller keywords,
    ``episode(packing, force) -> actor``, and what its rows say of it."""

    controller: dict[str, Any]
    episode: Callable[[int, float], Actor]
    identity: str  # what is played; a resumed evaluation refuses rows of another identity
    train_seed: Any = ""
    checkpoint: Any = ""  # env steps of the model played
    source: str = ""
    schedules: Any = None  # the schedule (or {F0: schedule}) of the rows' schedule columns

    def schedule_at(self, force: float) -> Any:
        s = self.schedules
        return s.get(float(force)) if isinstance(s, Mapping) else s


@dataclass(frozen=True)
class Kind:
    family: str
    build: Callable[[EntrySpec, Mapping[str, Any] | None], list[Player]]


#: The entry kinds by name (:func:`entry_kind` adds one).
KINDS: dict[str, Kind] = {}


def entry_kind(name: str, family: str):
    """Register ``build(spec, overrides) -> [Player, ...]`` as the entry kind ``name``."""
    if family not in FAMILIES:
        raise ValueError(f"family = {family!r}: must be one of {FAMILIES}")

    def register(build):
        KINDS[name] = Kind(family, build)
        return build

    return register


def parse_entry(text: str, checkpoint: str | None = None, seed: int = 0) -> EntrySpec:
    """``NAME=KIND:SOURCE`` (a learned kind's source may end in ``@N`` or ``@final``, which
    overrides ``checkpoint``) as an :class:`EntrySpec`."""
    name, eq, rest = text.partition("=")
    kind, colon, source = rest.partition(":")
    if not (eq and colon and name and source):
        raise ValueError(f"--entry {text!r}: expected NAME=KIND:SOURCE, KIND one of "
                         f"{sorted(KINDS)}")  # fmt: skip
    if kind not in KINDS:
        raise ValueError(f"--entry {text!r}: unknown kind {kind!r}; one of {sorted(KINDS)}")
    if "@" in source:
        source, _, checkpoint = source.rpartition("@")
    return EntrySpec(name, kind, source, checkpoint, int(seed))


def players(spec: EntrySpec, overrides: Mapping[str, Any] | None = None) -> list[Player]:
    """The players of an entry (cached per process; a model is loaded when first played)."""
    return _players(spec, canonical(overrides or {}))


@functools.lru_cache(maxsize=8)
def _players(spec: EntrySpec, overrides: str) -> list[Player]:
    if spec.kind not in KINDS:
        raise ValueError(f"entry {spec.name!r}: unknown kind {spec.kind!r}; one of {sorted(KINDS)}")
    out = KINDS[spec.kind].build(spec, json.loads(overrides))
    seeds = [p.train_seed for p in out]
    if len(set(map(str, seeds))) != len(seeds):
        raise ValueError(f"entry {spec.name!r}: two of its runs have the same training seed "
                         f"({seeds}); one run per seed")  # fmt: skip
    return out


def load_schedule(path: str | Path):
    """The ``schedule`` of a search's ``best.json`` (an :class:`undulate_env.Schedule`)."""
    from undulate_env import Schedule

    best = json.loads(Path(path).read_text())
    if not isinstance(best, Mapping) or "schedule" not in best:
        raise ValueError(f"{path}: no 'schedule' key (a schedule search's best.json has one: "
                         "undulate_env.Schedule.as_dict())")  # fmt: skip
    return Schedule.from_dict(best["schedule"])


def schedule_actor(schedule) -> Actor:
    """The open loop: ``"angle"``-mode action of step k, float64, the midpoint's angle."""

    def act(task, k: int, obs: np.ndarray) -> np.ndarray:
        return np.array([schedule.action_at_step(k, task.control_interval)], dtype=np.float64)

    return act


@entry_kind("schedule", "open_loop")
def _schedule_entry(spec: EntrySpec, overrides) -> list[Player]:
    sched = load_schedule(spec.source)
    act = schedule_actor(sched)
    return [Player({"action_mode": "angle"}, lambda packing, force: act,
                   identity=f"schedule {canonical(sched.as_dict())}", source=spec.source,
                   schedules=sched)]  # fmt: skip


@entry_kind("clairvoyant", "reference")
def _clairvoyant_entry(spec: EntrySpec, overrides) -> list[Player]:
    from .force_headroom import search_dir

    scheds = {f: load_schedule(search_dir(Path(spec.source), f) / "best.json") for f in FORCES}
    actors = {f: schedule_actor(s) for f, s in scheds.items()}
    ident = canonical({f"{f:g}": s.as_dict() for f, s in scheds.items()})
    return [Player({"action_mode": "angle"}, lambda packing, force: actors[float(force)],
                   identity=f"clairvoyant {ident}", source=spec.source,
                   schedules=scheds)]  # fmt: skip


@entry_kind("feedback_rule", "closed_loop_rule")
def _rule_entry(spec: EntrySpec, overrides) -> list[Player]:
    """A closed-loop rule of :mod:`agents.rl.medium_bars` (``feedback_rule`` or
    ``feedback_gains``): the ``schedule`` of its search's ``best.json``, read from each step's
    observation of the ``"angle"`` mode, as its search played it."""
    from undulate_env.schedules import HALF_PI

    from .medium_bars import FeedbackRule

    rule = FeedbackRule.from_dict(json.loads(Path(spec.source).read_text())["schedule"])

    def act(task, k: int, obs: np.ndarray) -> np.ndarray:
        offset = 0 if task.exclude_current_positions_from_observation else 1
        th = rule.angles(k, obs, task.control_interval, task.velocity_scale, offset)
        return (th / HALF_PI).astype(np.float32)  # the rule's search played float32 actions

    return [Player({"action_mode": "angle"}, lambda packing, force: act,
                   identity=f"feedback_rule {canonical(rule.as_dict())}", source=spec.source,
                   schedules=rule)]  # fmt: skip


@entry_kind("harmonics", "open_loop")
def _harmonics_entry(spec: EntrySpec, overrides) -> list[Player]:
    """The wider open loop of :mod:`agents.rl.medium_bars`: a bias and three harmonics, the
    ``schedule`` of its search's ``best.json``."""
    from .medium_bars import HarmonicSchedule

    sched = HarmonicSchedule.from_dict(json.loads(Path(spec.source).read_text())["schedule"])

    def act(task, k: int, obs: np.ndarray) -> np.ndarray:
        return np.array([sched.action_at_step(k, task.control_interval)], dtype=np.float32)

    return [Player({"action_mode": "angle"}, lambda packing, force: act,
                   identity=f"harmonics {canonical(sched.as_dict())}", source=spec.source)]


# ------------------------------------------------------------------------------ models
def run_config(run: str | Path) -> dict[str, Any]:
    """A training folder's ``config.yaml``."""
    import yaml

    path = Path(run) / "config.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file (a run folder of `undulate train`)")
    return yaml.safe_load(path.read_text()) or {}


def controller_kwargs(cfg: Mapping[str, Any], where: Any,
                      overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
    """The controller keywords of a training config (:data:`CONTROLLER_KEYS`); a ValueError if
    it was trained on another env or changed any other keyword of the task (its reward
    keywords aside: the board plays the task's reward; ``overrides``' keys aside)."""
    from .train import task_kwargs

    if cfg.get("env_id") != ENV_ID:
        raise ValueError(f"{where}: trained on {cfg.get('env_id')!r}; this board is {ENV_ID}")
    task, trained = registered_kwargs(), task_kwargs(cfg)
    skip = set(REWARD_KEYS) | set(LOCAL_KEYS) | set(overrides or {})
    out = {}
    for key, value in trained.items():
        if key in CONTROLLER_KEYS:
            out[key] = value
        elif key not in skip and canonical(value) != canonical(task.get(key, _default(key))):
            raise ValueError(f"{where}: trained with {key} = {value!r}; the task's is "
                             f"{task.get(key, _default(key))!r} (the board plays the registered "
                             "task: only the action mode, the observation and the reward may "
                             "differ)")  # fmt: skip
    return out


def _default(key: str) -> Any:
    import dataclasses

    from undulate_env.task import TaskSpec

    return next((f.default for f in dataclasses.fields(TaskSpec) if f.name == key), None)


def resolve_checkpoint(run: str | Path, checkpoint: str | None) -> tuple[Path, int]:
    """The model zip of a run and its env steps: ``checkpoint`` N (``checkpoints/ppo_N_steps
    .zip``, or the final model of N steps), ``final`` (``model.zip``, else the newest
    checkpoint), or None: ``validation_best.json``'s."""
    from .checkpoints import PREFIX, checkpoint_steps
    from .ppo_study import final_timesteps

    run = Path(run)
    final = run / "model.zip"
    if checkpoint is None:
        best = run / "validation_best.json"
        if not best.is_file():
            raise FileNotFoundError(f"{best}: no such file; run `python -m "
                                    f"agents.rl.force_leaderboard curve --run {run}` first, or "
                                    "name a checkpoint (@N, @final, --checkpoint)")  # fmt: skip
        checkpoint = str(json.loads(best.read_text())["steps"])
    if checkpoint == "final":
        if final.is_file():
            return final, final_timesteps(final)
        found = sorted((checkpoint_steps(p), p) for p in (run / "checkpoints").glob(
            f"{PREFIX}_*_steps.zip") if checkpoint_steps(p) is not None)  # fmt: skip
        if not found:
            raise FileNotFoundError(f"{run}: no model.zip and no checkpoint")
        return found[-1][1], found[-1][0]
    try:
        steps = int(checkpoint)
    except ValueError:
        raise ValueError(f"checkpoint: got {checkpoint!r}; env steps N or 'final'") from None
    zip_path = run / "checkpoints" / f"{PREFIX}_{steps}_steps.zip"
    if zip_path.is_file():
        return zip_path, steps
    if final.is_file() and final_timesteps(final) == steps:
        return final, steps
    raise FileNotFoundError(f"{zip_path}: no such checkpoint (and {final} is not of {steps} "
                            "steps)")  # fmt: skip


class ModelPolicy:
    """A trained model as the actor of an episode: the observation with the training's time
    feature (1 - k/T) and frame stack, normalised with its VecNormalize statistics, then
    ``model.predict`` on that one observation (one env at a time: a batch may round differently,
    and the medium amplifies a last-bit change). ``deterministic=False`` samples the actions,
    torch seeded per episode by (``seed``, packing, F0), gSDE's noise resampled at the start and
    every ``sde_sample_freq`` steps."""

    def __init__(self, model: Any, vecnorm: Any, cfg: Mapping[str, Any],
                 deterministic: bool = True, seed: int = 0) -> None:  # fmt: skip
        from .train import time_feature_steps

        self.model, self.vecnorm = model, vecnorm
        self.limit = time_feature_steps(cfg)
        self.n_stack = int(cfg.get("frame_stack", 1) or 1)
        self.deterministic, self.seed = bool(deterministic), int(seed)

    def episode(self, packing: int, force: float) -> Actor:
        import torch

        from .time_feature import time_feature

        stack: list[np.ndarray] = []
        sde = bool(getattr(self.model, "use_sde", False)) and not self.deterministic
        freq = int(getattr(self.model, "sde_sample_freq", -1) or -1)
        if not self.deterministic:
            torch.manual_seed(episode_seed(self.seed, packing, force))

        def act(task, k: int, obs: np.ndarray) -> np.ndarray:
            o = np.asarray(obs, dtype=np.float32)
            if self.limit is not None:
                o = np.append(o, time_feature(k, self.limit, o.dtype))
            if self.n_stack > 1:  # as VecFrameStack: zeros before the first observation
                stack[:] = [*(stack or [np.zeros_like(o)] * self.n_stack)[1:], o]
                o = np.concatenate(stack)
            o = o[None]
            if self.vecnorm is not None:
                o = self.vecnorm.normalize_obs(o)
            if sde and (k == 0 or (freq > 0 and k % freq == 0)):
                self.model.policy.reset_noise(1)
            action, _ = self.model.predict(o, deterministic=self.deterministic)
            return np.asarray(action[0])

        return act


def episode_seed(seed: int, packing: int, force: float) -> int:
    """The stochastic control's torch seed of one episode (the same whatever else is played)."""
    return int(np.random.SeedSequence([int(seed), int(packing),
                                       int(round(1e6 * float(force)))]).generate_state(1)[0])


@dataclass
class _LazyModel:
    """A model loaded on first use (a player's rows are planned without loading it)."""

    zip_path: Path
    deterministic: bool
    seed: int
    policy: ModelPolicy | None = field(default=None, init=False)

    def episode(self, packing: int, force: float) -> Actor:
        if self.policy is None:
            import torch

            from .evaluate import load_model

            torch.set_num_threads(1)
            model, cfg, vecnorm = load_model(self.zip_path)
            self.policy = ModelPolicy(model, vecnorm, cfg, self.deterministic, self.seed)
        return self.policy.episode(packing, force)


def _runs(spec: EntrySpec) -> list[Path]:
    return [Path(r) for r in spec.source.split(",") if r]


def _run_controllers(spec: EntrySpec, overrides) -> list[tuple[Path, dict, dict, int]]:
    """Per run of a model entry: its folder, its training config, the controller keywords it is
    played with and its training seed."""
    out = []
    for run in _runs(spec):
        cfg = run_config(run)
        out.append((run, cfg, controller_kwargs(cfg, run, overrides), int(cfg.get("seed", 0))))
    return out


def _model_players(spec: EntrySpec, overrides, deterministic: bool) -> list[Player]:
    out = []
    for run, cfg, controller, seed in _run_controllers(spec, overrides):
        zip_path, steps = resolve_checkpoint(run, spec.checkpoint)
        lazy = _LazyModel(zip_path, deterministic, spec.seed)
        how = "deterministic" if deterministic else f"stochastic seed {spec.seed}"
        if spec.checkpoint is None:  # the run's final model of the plan
            how += " (validation_best)"
        out.append(Player(controller, lazy.episode, train_seed=seed,
                          identity=f"{cfg.get('algorithm', 'ppo')} {zip_path.name} steps "
                                   f"{steps} {how}",
                          checkpoint=steps, source=str(zip_path)))  # fmt: skip
    return out


@entry_kind("learned", "learned")
def _learned_entry(spec: EntrySpec, overrides) -> list[Player]:
    return _model_players(spec, overrides, deterministic=True)


@entry_kind("stochastic", "control")
def _stochastic_entry(spec: EntrySpec, overrides) -> list[Player]:
    return _model_players(spec, overrides, deterministic=False)


def residual_base(controller: Mapping[str, Any], where: Any):
    """The base schedule of a ``"schedule_residual"`` controller (a ValueError otherwise)."""
    from undulate_env import Schedule

    if controller.get("action_mode") != "schedule_residual":
        raise ValueError(f"{where}: action_mode = {controller.get('action_mode')!r}; the zero "
                         "action and the phase of the distillation are those of a "
                         "'schedule_residual' model's base schedule")  # fmt: skip
    return Schedule.from_dict(controller["residual_schedule"])


@entry_kind("zero_action", "control")
def _zero_entry(spec: EntrySpec, overrides) -> list[Player]:
    out = []
    for run, _, controller, seed in _run_controllers(spec, overrides):
        base = residual_base(controller, run)
        zero = np.zeros(3, dtype=np.float32)
        out.append(Player(controller, lambda packing, force, zero=zero: lambda t, k, o: zero,
                          identity=f"zero_action {canonical(base.as_dict())}",
                          train_seed=seed, source=str(run),
                          schedules=base))  # fmt: skip
    return out


@entry_kind("distilled", "control")
def _distilled_entry(spec: EntrySpec, overrides) -> list[Player]:
    out = []
    for run, _, controller, seed in _run_controllers(spec, overrides):
        path = run / "distillation.json"
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such file; run `python -m "
                                    f"agents.rl.force_leaderboard distill --run {run}` first")
        d = json.loads(path.read_text())
        out.append(Player(controller, distilled_actor(d), train_seed=seed,
                          identity=f"distilled {table_digest(d['mean_action'])}",
                          checkpoint=d.get("steps", ""), source=str(path)))  # fmt: skip
    return out


def distilled_actor(distillation: Mapping[str, Any]) -> Callable[[int, float], Actor]:
    """The open loop of a distillation: step k plays the mean action of its phase bin."""
    table = np.asarray(distillation["mean_action"], dtype=np.float64)
    omega = float(distillation["base_schedule"]["omega"])
    n_bins = len(table)

    def act(task, k: int, obs: np.ndarray) -> np.ndarray:
        return table[phase_bin(omega, k, task.control_interval, n_bins)].copy()

    return lambda packing, force: act


def table_digest(table: Any) -> str:
    """A short digest of a distillation's table (its identity on the board)."""
    text = canonical(np.asarray(table, dtype=float).tolist())
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------ rows
ROW_FIELDS = (*LEADERBOARD_FIELDS, "packing_fraction", "kind", "split", "checkpoint",
              "identity", "source")  # fmt: skip


def row_key(row: Mapping[str, Any]) -> tuple[str, str, str, str]:
    """A row's key: (policy, train_seed, packing, F0)."""
    return (str(row["policy"]), str(row.get("train_seed", "")), str(int(row["packing"])),
            f"{float(row['F0']):g}")  # fmt: skip


def board_row(spec: EntrySpec, player: Player, summary: Mapping[str, Any],
              force: float) -> dict[str, Any]:  # fmt: skip
    """The row of one episode (:data:`ROW_FIELDS`)."""
    row = episode_row(spec.name, KINDS[spec.kind].family, player.schedule_at(force), summary,
                      train_seed=player.train_seed, env_id=ENV_ID)  # fmt: skip
    row.update(F0=float(force), packing_fraction=summary.get("packing_fraction", ""),
               kind=spec.kind, split=split_of(summary["packing"]), checkpoint=player.checkpoint,
               identity=player.identity, source=player.source)  # fmt: skip
    return row


def play_job(spec: EntrySpec, index: int, packing: int, force: float,
             overrides: Mapping[str, Any] | None = None,
             record: bool = False) -> dict[str, Any]:  # fmt: skip
    """Worker task: one episode of player ``index`` of ``spec``: its row, and with ``record``
    its actions."""
    player = players(spec, overrides)[index]
    env = task_env(player.controller, overrides, packing)
    summary, actions = play_episode(env, player.episode(packing, force), packing, force, record)
    return {"row": board_row(spec, player, summary, force), "actions": actions,
            "control_interval": summary["control_interval"]}  # fmt: skip


__all__ = ["ENV_ID", "FORCES", "KINDS", "N_BINS", "ROW_FIELDS", "TEST", "VALIDATION",
           "EntrySpec", "ModelPolicy", "Player", "check_packings", "controller_kwargs",
           "entry_kind", "parse_entry", "phase_bin", "play_episode", "play_job", "players",
           "resolve_checkpoint", "row_key", "schedule_phase", "split_of"]  # fmt: skip
