"""``undulate train CONFIG.yaml``: SB3 PPO, SAC or TQC on GranularIntruder's vector envs.

The config is RL Zoo style (``configs/ppo/*.yaml``, the bundled training files of every
algorithm)::

    env_id: GranularIntruder-v1  # or GranularIntruder-v0 (the default, for the earlier configs)
    algorithm: ppo             # ppo (the default), sac or tqc (agents.rl.algorithms)
    seed: 0
    n_envs: 8                  # systems stepped together by one Numba call
    n_timesteps: 40000         # env steps in total (all envs)
    policy: MlpPolicy
    normalize: {norm_obs: true, norm_reward: true}   # VecNormalize (false: none)
    checkpoint_freq: 10000     # env steps between checkpoints (0: none)
    time_feature: false        # true: 1 - t / T appended to the observation (T: episode limit)
    hyperparameters: {n_steps: 128, batch_size: 256, learning_rate: 3.0e-4, ...}  # the algorithm's
    policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5, zero_init_action: false}
    env_kwargs: {action_mode: angle, n_packings: 8, max_episode_steps: 250}

Training uses packings 0 .. n_packings-1 only (the env picks packing ``seed % n_packings``, or a
random one of those); :mod:`agents.rl.evaluate` replays on packings from ``n_packings`` upwards.

Written to ``--out DIR``: ``model.zip`` (final), ``vecnormalize.pkl`` (normalisation statistics),
``config.yaml`` (the config as run, with the overrides), ``checkpoints/``, ``tb/`` (TensorBoard:
SB3's metrics and ``physics/*`` from :class:`agents.rl.callbacks.PhysicsLoggerCallback`),
``tb/progress.csv`` (the same scalars), ``episodes.csv`` (one row per finished episode) and
``train_info.json`` (wall time, steps, versions; totals over the training's segments, each
listed). ``--resume`` continues an interrupted training of the same config from its newest
checkpoint (and starts one in an empty ``--out``), so rerunning the same command after a kill goes
on where the checkpoints left off; the CSV logs keep their rows up to that checkpoint and go on
from it. An off-policy training (SAC, TQC) resumes with its replay buffer and the random
generators' states as well, so that it continues the same learning (its envs start new episodes:
from a checkpoint at the end of an episode, on a medium whose resets draw nothing, the resumed
training is the uninterrupted one).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BeforeValidator, Discriminator, Tag

from dem_core.configuration.config import ConfigError  # the package's one input error
from dem_core.configuration.presets import PresetError, names, resolve
from dem_core.support.schema import (
    MAX_SEED,
    AnyMapping,
    Choice,
    Flag,
    Integer,
    Number,
    Strict,
    invalid,
    shown,
    validate,
)

from .algorithms import (
    ALGORITHMS,
    DEFAULT_ALGORITHM,
    OFF_POLICY,
    PPOHyperparameters,
    PPOPolicyKwargs,
    SACHyperparameters,
    SACPolicyKwargs,
    TQCHyperparameters,
    TQCPolicyKwargs,
    algorithm_of,
    check_algorithm,
)
from .checkpoints import (
    Checkpoint,
    find_checkpoint,
    latest_checkpoint,
    save_model,
    save_vecnormalize,
)

#: The registered tasks a config may train on (``env_id``): each brings its keyword defaults and
#: episode limit (``undulate_env.V1_DEFAULTS``; ``env_kwargs`` override them). The unknown-medium
#: and unknown-force tasks have no batched vector env: their envs are stepped in turn (SB3's
#: ``DummyVecEnv``), and their ``env_kwargs`` take the medium env's own keywords too
#: (:data:`undulate_env.unknown_medium.MEDIUM_KEYWORDS`).
ENV_IDS = ("GranularIntruder-v0", "GranularIntruder-v1", "GranularIntruderUnknownMedium-v0",
           "GranularIntruderUnknownForce-v0")  # fmt: skip
#: The entry point of the tasks whose media are drawn per episode.
MEDIUM_ENTRY_POINT = "undulate_env.unknown_medium:UnknownMediumEnv"
MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.pkl"
CONFIG_FILE = "config.yaml"
DEFAULTS: dict[str, Any] = {
    "env_id": "GranularIntruder-v0",
    "algorithm": DEFAULT_ALGORITHM,
    "time_feature": False,
    "seed": 0,
    "n_envs": 8,
    "n_timesteps": 10_000,
    "policy": "MlpPolicy",
    "normalize": {"norm_obs": True, "norm_reward": True},
    "checkpoint_freq": 0,
    "frame_stack": 1,
    "hyperparameters": {},
    "policy_kwargs": {},
    "env_kwargs": {},
}
#: The keys added after the first trainings: a saved config without them had their defaults.
LATER_KEYS = {"algorithm": DEFAULT_ALGORITHM, "time_feature": False}


_POSITIVE = Number(0.0, lo_open=True)


class Normalize(Strict):
    """VecNormalize's options (``normalize: true`` is all defaults, ``false`` none)."""

    norm_obs: Flag = True
    norm_reward: Flag = True
    clip_obs: _POSITIVE = 10.0
    clip_reward: _POSITIVE = 10.0
    epsilon: _POSITIVE = 1e-8


#: The PPO schemas, under their earlier names (agents.rl.algorithms holds every algorithm's).
Hyperparameters = PPOHyperparameters
PolicyKwargs = PPOPolicyKwargs


def _normalize_option(value: Any) -> Any:
    if value is None or value is False:
        return False
    if value is True:
        return {}
    if isinstance(value, Mapping):
        return value
    raise invalid("must be true, false or a mapping of VecNormalize options")


NormalizeOption = Annotated[
    Annotated[Literal[False], Tag("bool[off]")] | Annotated[Normalize, Tag("mapping[options]")],
    Discriminator(lambda v: "bool[off]" if v is False else "mapping[options]"),
    BeforeValidator(_normalize_option),
]


class TrainConfig(Strict):
    """A training file (``configs/ppo/*.yaml``), after its ``--set`` overrides; PPO's schema
    (:data:`TRAIN_CONFIGS` has each algorithm's: their hyperparameters and policy options)."""

    env_id: Choice(ENV_IDS) = "GranularIntruder-v0"  # type: ignore[valid-type]
    algorithm: Choice(ALGORITHMS) = DEFAULT_ALGORITHM  # type: ignore[valid-type]
    time_feature: Flag = False  # 1 - t / T appended to the observation (agents.rl.time_feature)
    seed: Integer(0, MAX_SEED) = 0  # type: ignore[valid-type]
    n_envs: Integer(1) = 8  # type: ignore[valid-type]
    n_timesteps: Integer(1) = 10_000  # type: ignore[valid-type]
    policy: Choice(("MlpPolicy",)) = "MlpPolicy"  # type: ignore[valid-type]
    normalize: NormalizeOption = Normalize()
    checkpoint_freq: Integer(0) = 0  # type: ignore[valid-type]  # env steps (0: none)
    frame_stack: Integer(1) = 1  # type: ignore[valid-type]
    hyperparameters: PPOHyperparameters = PPOHyperparameters()
    policy_kwargs: PPOPolicyKwargs = PPOPolicyKwargs()
    env_kwargs: AnyMapping = {}  # the env's keywords: TaskSpec's schema, and the vector env's


class SACTrainConfig(TrainConfig):
    """A training file of ``algorithm: sac``."""

    hyperparameters: SACHyperparameters = SACHyperparameters()
    policy_kwargs: SACPolicyKwargs = SACPolicyKwargs()


class TQCTrainConfig(TrainConfig):
    """A training file of ``algorithm: tqc``."""

    hyperparameters: TQCHyperparameters = TQCHyperparameters()
    policy_kwargs: TQCPolicyKwargs = TQCPolicyKwargs()


#: The schema of a training file, by its ``algorithm``.
TRAIN_CONFIGS: dict[str, type[TrainConfig]] = {
    "ppo": TrainConfig, "sac": SACTrainConfig, "tqc": TQCTrainConfig,
}  # fmt: skip


def load_train_config(path: str | os.PathLike[str] | Mapping[str, Any]) -> dict[str, Any]:
    """The YAML config (or a mapping) checked against :class:`TrainConfig` and merged onto
    :data:`DEFAULTS` (only the keys given are passed on to PPO and the policy)."""
    if isinstance(path, Mapping):
        raw: Any = dict(path)
    else:
        with open(path) as f:
            raw = yaml.safe_load(f)
        raw = {} if raw is None else raw
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{path}: got {shown(raw)}; the config must be a mapping")
    algorithm = check_algorithm(raw.get("algorithm", DEFAULT_ALGORITHM), ConfigError)
    checked = validate(TRAIN_CONFIGS[algorithm], raw, ConfigError)
    hp = checked.hyperparameters
    if algorithm == "tqc":
        n = checked.policy_kwargs.n_quantiles
        if hp.top_quantiles_to_drop_per_net >= n:
            raise ConfigError(
                f"hyperparameters.top_quantiles_to_drop_per_net: got "
                f"{hp.top_quantiles_to_drop_per_net}; must be < policy_kwargs.n_quantiles = {n}"
            )
    if algorithm == "ppo" and hp.normalize_advantage:  # over a rollout and a minibatch
        if hp.n_steps * checked.n_envs < 2:
            raise ConfigError(
                f"hyperparameters.n_steps: n_steps x n_envs = {hp.n_steps} x {checked.n_envs}; "
                "must be > 1 with normalize_advantage"
            )
        if hp.batch_size < 2:
            raise ConfigError(f"hyperparameters.batch_size: got {hp.batch_size}; must be > 1 "
                              "with normalize_advantage")  # fmt: skip
    cfg = {**DEFAULTS, **{k: v for k, v in raw.items()}}
    for key in ("seed", "n_envs", "n_timesteps", "checkpoint_freq", "frame_stack", "env_id",
                "policy", "env_kwargs", "algorithm", "time_feature"):  # fmt: skip
        cfg[key] = getattr(checked, key) if key in raw else DEFAULTS[key]
    for key in ("hyperparameters", "policy_kwargs"):
        cfg[key] = getattr(checked, key).model_dump(exclude_unset=True)
        if "net_arch" in cfg[key]:
            cfg[key]["net_arch"] = list(cfg[key]["net_arch"])
    norm = checked.normalize if "normalize" in raw else DEFAULTS["normalize"]
    cfg["normalize"] = norm.model_dump(exclude_unset=True) if isinstance(norm, Normalize) else norm
    if cfg["normalize"] == {}:
        cfg["normalize"] = {"norm_obs": True, "norm_reward": True}
    _check_env_kwargs(task_kwargs(cfg), _is_medium_task(cfg["env_id"]))
    return cfg


def _is_medium_task(env_id: str) -> bool:
    """Whether ``env_id`` draws its medium per episode (UnknownMediumEnv's keywords apply)."""
    import gymnasium as gym

    import undulate_env  # noqa: F401  (registers the ids)

    return gym.spec(env_id).entry_point == MEDIUM_ENTRY_POINT


def task_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The env keywords a config's envs are made with: its ``env_id``'s registered defaults and
    episode limit, then its ``env_kwargs`` (what ``gym.make(env_id, **env_kwargs)`` gets)."""
    import gymnasium as gym

    import undulate_env  # noqa: F401  (registers the ids)

    spec = gym.spec(cfg.get("env_id", DEFAULTS["env_id"]))
    return {**spec.kwargs, "max_episode_steps": spec.max_episode_steps,
            **(cfg.get("env_kwargs") or {})}  # fmt: skip


def time_feature_steps(cfg: Mapping[str, Any]) -> int | None:
    """The episode limit T of a config's time feature (None: trained without it)."""
    return int(task_kwargs(cfg)["max_episode_steps"]) if cfg.get("time_feature") else None


def json_schema() -> dict[str, Any]:
    """JSON Schema of a training file: PPO's, with ``hyperparameters`` and ``policy_kwargs``
    checked by the schema of the file's ``algorithm`` (``if``/``then`` on its value)."""
    from dem_core.support.schema import json_schema as schema

    out = schema(TrainConfig, "undulate training file")
    defs = out.setdefault("$defs", {})
    branches = []
    for name, model in TRAIN_CONFIGS.items():
        sub = schema(model)
        defs.update(sub.get("$defs", {}))
        when: dict[str, Any] = {"properties": {"algorithm": {"const": name}}}
        if name != DEFAULT_ALGORITHM:
            when["required"] = ["algorithm"]
        then = {k: sub["properties"][k] for k in ("hyperparameters", "policy_kwargs")}
        branches.append({"if": when, "then": {"properties": then}})
    for key in ("hyperparameters", "policy_kwargs"):
        out["properties"][key] = {"type": "object", "description": f"the {key} of the "
                                  "file's algorithm (see allOf)"}  # fmt: skip
    out["allOf"] = branches
    return out


#: env_kwargs the vector env takes besides the task's (render options, its list capacity).
_VECTOR_ONLY = ("capacity_factor", "render_mode", "width", "height", "render_force_chains")


def _check_env_kwargs(env_kwargs: Mapping[str, Any], medium: bool = False) -> None:
    """Validate env_kwargs as the env will (names and ranges), before any env is built, so that a
    typo fails in a second with its name instead of after the SB3 and torch set-up. ``medium``:
    the env draws its medium per episode (``UnknownMediumEnv``, whose own keywords it takes and
    whose every medium's task is checked)."""
    from undulate_env.task import TaskSpec
    from undulate_env.unknown_medium import MEDIUM_KEYWORDS, medium_tasks

    accepted = set(TaskSpec.argument_names()) | (set(MEDIUM_KEYWORDS) if medium else set())
    unknown = sorted(set(env_kwargs) - accepted - set(_VECTOR_ONLY))
    if unknown:
        raise ConfigError(
            f"env_kwargs.{unknown[0]}: unknown key; accepted: {', '.join(sorted(accepted))}"
        )
    vector_types = {
        "capacity_factor": Integer(1), "render_mode": Choice(("rgb_array",), optional=True),
        "width": Integer(1), "height": Integer(1), "render_force_chains": Flag,
    }  # fmt: skip
    for key in _VECTOR_ONLY:
        if key in env_kwargs:
            validate(vector_types[key], env_kwargs[key], ConfigError, f"env_kwargs.{key}")
    try:
        given = {k: v for k, v in env_kwargs.items() if k in accepted}
        if medium:
            medium_tasks(**given)
        else:
            TaskSpec(**given)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"env_kwargs.{exc}") from None


#: What ``train`` writes into its directory (``eval/`` is agents.rl.evaluate's, of this model).
OUTPUTS = (MODEL_FILE, VECNORM_FILE, CONFIG_FILE, "checkpoints", "tb", "episodes.csv",
           "train_info.json", "learning_curves.png", "eval")  # fmt: skip


#: The list of what a training wrote into its folder: ``--overwrite`` touches only those.
MANIFEST_FILE = ".undulate-train.json"


def _written_by_train(out: Path) -> list[str]:
    """The outputs in ``out`` that a training wrote (its manifest, or a finished training's
    ``train_info.json`` for folders from before manifests); [] if none."""
    manifest = out / MANIFEST_FILE
    if manifest.is_file():
        try:
            names = json.loads(manifest.read_text())["outputs"]
        except (OSError, ValueError, KeyError, TypeError):
            return []
        return [n for n in names if n in OUTPUTS and (out / n).exists()]
    if (out / "train_info.json").is_file():
        return [n for n in OUTPUTS if (out / n).exists()]
    return []


def check_out_dir(out: str | os.PathLike[str], overwrite: bool = False) -> None:
    """Refuse (ConfigError) a training folder that holds outputs, unless ``overwrite``; with it,
    refuse one whose outputs no training wrote (no manifest): those files are not ours. Deletes
    nothing: :func:`set_aside` moves the old outputs once the new training is built."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: exists and is not a directory")
    present = [name for name in OUTPUTS if (out / name).exists()]
    if not present:
        return
    if not overwrite:
        raise ConfigError(
            f"--out {out}: holds a training already ({', '.join(present)}); use a new --out, or "
            "pass --overwrite to replace those outputs and train again"
        )
    ours = set(_written_by_train(out))
    foreign = [name for name in present if name not in ours]
    if foreign:
        raise ConfigError(
            f"--out {out}: holds {', '.join(foreign)}, not written by undulate train (no "
            f"{MANIFEST_FILE} lists them); --overwrite touches only a training's own outputs: "
            "use a new --out"
        )


def set_aside(out: str | os.PathLike[str]) -> Path | None:
    """Move the previous training's outputs (:func:`_written_by_train`) into a hidden folder of
    ``out``; returns it (None if there was nothing). :func:`drop_aside` deletes it once the new
    training has written its model; after a failed training the old outputs are still there."""
    out = Path(out)
    names = _written_by_train(out)
    if not names:
        return None
    aside = out / f".replaced-{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}"
    aside.mkdir()
    for name in names:
        os.replace(out / name, aside / name)
    with contextlib.suppress(FileNotFoundError):
        os.replace(out / MANIFEST_FILE, aside / MANIFEST_FILE)
    return aside


def drop_aside(aside: Path | None) -> None:
    """Delete what :func:`set_aside` moved (the new outputs are complete)."""
    import shutil

    if aside is not None:
        shutil.rmtree(aside, ignore_errors=True)


def _write_manifest(out: Path) -> None:
    from dem_core.support.files import write_text_atomic

    write_text_atomic(out / MANIFEST_FILE, json.dumps({"outputs": list(OUTPUTS)}, indent=1))


def make_venv(cfg: Mapping[str, Any], n_envs: int | None = None, timed: bool = False):
    """The SB3 vector env of the config (batched ``env_id``, VecMonitor, the time feature with
    ``time_feature``, and VecFrameStack when ``frame_stack`` > 1: the policy then sees the last
    ``frame_stack`` observations, hence its own recent force directions). With ``timed`` the raw
    env is wrapped by :func:`agents.rl.callbacks.timed_vec_env` (returned second)."""
    from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor

    from undulate_env.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs=int(n_envs or cfg["n_envs"]), env_id=cfg["env_id"],
                            **cfg["env_kwargs"])  # fmt: skip
    timer = None
    if timed:
        from .callbacks import timed_vec_env

        venv = timer = timed_vec_env(venv)
    venv = VecMonitor(venv)
    steps = time_feature_steps(cfg)
    if steps is not None:
        from .time_feature import VecTimeFeature

        venv = VecTimeFeature(venv, steps)
    stack = int(cfg.get("frame_stack", 1) or 1)
    if stack > 1:
        venv = VecFrameStack(venv, n_stack=stack)
    return (venv, timer) if timed else venv


def _check_resumable(
    cfg: Mapping[str, Any], out: Path
) -> tuple[Checkpoint | None, list[Path]]:
    """The checkpoint a resumed training continues from (None if ``out`` holds no training yet:
    it then starts) and the torn checkpoint files passed over to find it; ConfigError if ``out``
    holds a training without an intact checkpoint, or one of another config (anything but
    ``n_timesteps`` differing)."""
    if not any((out / name).exists() for name in OUTPUTS):
        return None, []
    off_policy = algorithm_of(cfg) in OFF_POLICY
    ck, skipped = find_checkpoint(out, need_vecnormalize=bool(cfg["normalize"]),
                                  need_replay_buffer=off_policy)  # fmt: skip
    if ck is None or not (out / CONFIG_FILE).exists():
        need = " with its ppo_vecnormalize_*_steps.pkl" if cfg["normalize"] else ""
        if off_policy:
            need += (" and" if need else " with its") + (" ppo_replay_buffer_*_steps.pkl and "
                                                         "ppo_random_state_*_steps.pkl")
        torn = f"; torn or incomplete: {', '.join(map(str, skipped))}" if skipped else ""
        raise ConfigError(f"--out {out}: no intact checkpoint to resume from (checkpoints/"
                          f"ppo_*_steps.zip{need}, and config.yaml){torn}; use --overwrite to "
                          "train again")  # fmt: skip
    saved = {**LATER_KEYS, **yaml.safe_load((out / CONFIG_FILE).read_text())}
    differ = sorted(k for k in set(saved) | set(cfg)
                    if k != "n_timesteps" and saved.get(k) != cfg.get(k))  # fmt: skip
    if differ:
        raise ConfigError(f"--out {out}: holds a training of another config ({', '.join(differ)} "
                          "differ); --resume continues the same one")  # fmt: skip
    return ck, skipped


def train(
    cfg: Mapping[str, Any],
    out: str | os.PathLike[str],
    *,
    verbose: int = 1,
    progress_bar: bool = False,
    overwrite: bool = False,
    resume: bool = False,
) -> dict[str, Any]:
    """Train the config's algorithm into ``out``; returns ``train_info`` (also in
    train_info.json).

    Raises :class:`ConfigError` if ``out`` holds a previous training, unless ``overwrite``; with
    ``resume`` the training continues from the newest checkpoint in ``out`` up to
    ``n_timesteps`` (the model, its optimiser and the VecNormalize statistics are restored, and
    for SAC and TQC the replay buffer and the random generators' states; the envs start new
    episodes, so PPO's result is not bitwise that of an uninterrupted run).
    """
    import stable_baselines3
    import torch
    from stable_baselines3.common.callbacks import CallbackList

    from dem_core.support.files import write_text_atomic

    from .callbacks import CheckpointCallback, PhysicsLoggerCallback, TimingCallback
    from .training_logs import (
        continue_logs,
        make_logger,
        plot_learning_curves,
        previous_segments,
        training_info,
    )

    torch.set_num_threads(1)  # the DEM (Numba) has the cores
    out = Path(out)
    cfg = dict(cfg)
    ck, skipped = _check_resumable(cfg, out) if resume else (None, [])
    if ck is not None and skipped:
        print(f"undulate train: passed over torn checkpoint file(s) {', '.join(map(str, skipped))}"
              f"; resuming from {ck.model}", file=sys.stderr)  # fmt: skip
    if ck is None:
        check_out_dir(out, overwrite)
    # Everything is built before a previous training is touched: a failure here leaves it as is.
    venv, timer = make_venv(cfg, timed=True)
    model, venv, extra = _build_model(cfg, venv, ck, verbose)
    off_policy = algorithm_of(cfg) in OFF_POLICY
    out.mkdir(parents=True, exist_ok=True)
    aside = set_aside(out) if ck is None else None
    _write_manifest(out)
    with open(out / CONFIG_FILE, "w") as f:
        yaml.safe_dump(cfg, f, sort_keys=False)
    done = 0 if ck is None else int(model.num_timesteps)
    if ck is not None:  # the logs go on from the checkpoint: rows after it are logged again
        continue_logs(out, done)
    earlier = previous_segments(out, done) if ck is not None else []
    model.set_logger(make_logger(out / "tb", verbose))
    physics = PhysicsLoggerCallback(out / "episodes.csv")
    timing = TimingCallback(timer)
    callbacks = [*extra, physics, timing]
    freq = int(cfg.get("checkpoint_freq") or 0)
    if freq > 0:  # the untrained model too, as ppo_0_steps, when the training starts
        callbacks.append(CheckpointCallback(max(freq // int(cfg["n_envs"]), 1),
                                            out / "checkpoints", initial=ck is None,
                                            at_loop_top=off_policy))  # fmt: skip
    t0 = time.perf_counter()
    try:
        model.learn(
            total_timesteps=max(int(cfg["n_timesteps"]) - done, 0),
            callback=CallbackList(callbacks), progress_bar=progress_bar,
            reset_num_timesteps=ck is None,
        )  # fmt: skip
    except OSError as exc:
        if exc.filename is None:  # SB3's logs and episodes.csv: say which training it was
            raise OSError(exc.errno, exc.strerror or str(exc), str(out)) from exc
        raise
    wall = time.perf_counter() - t0
    if cfg["normalize"]:
        save_vecnormalize(venv, out / VECNORM_FILE)
    save_model(model, out / MODEL_FILE)
    segment = {"resumed_from": done, "timesteps": int(model.num_timesteps), "wall_time_s": wall,
               "episodes": physics.n_episodes, **timing.summary()}  # fmt: skip
    info = training_info(out, segment, earlier, {
        "algorithm": algorithm_of(cfg),
        "n_envs": int(cfg["n_envs"]),
        "train_packings": list(range(int(cfg["env_kwargs"].get("n_packings", 8)))),
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "torch_threads": int(torch.get_num_threads()),
        "numba_threads": _numba_threads(),
    })  # fmt: skip
    write_text_atomic(out / "train_info.json", json.dumps(info, indent=2))
    venv.close()
    plot_learning_curves(out)
    drop_aside(aside)
    return info


def _build_model(cfg: Mapping[str, Any], venv: Any, ck: Checkpoint | None, verbose: int):
    """(model, venv, extra callbacks) of a training: built new (seeded; the action head zeroed
    with ``zero_init_action``), or loaded from checkpoint ``ck`` by the config's algorithm."""
    from stable_baselines3.common.vec_env import VecNormalize

    from .algorithms import (
        algorithm_class,
        load_random_state,
        model_kwargs,
        policy_kwargs,
        zero_action_head,
    )
    from .callbacks import NormalizeAfterReset

    cls = algorithm_class(algorithm_of(cfg))
    seed = int(cfg["seed"])
    if ck is None:
        if cfg["normalize"]:
            norm = {"gamma": cfg["hyperparameters"].get("gamma", 0.99), **cfg["normalize"]}
            venv = VecNormalize(venv, **norm)
        venv.seed(seed)
        model = cls(
            cfg["policy"], venv, seed=seed, device="cpu", verbose=verbose,
            policy_kwargs=policy_kwargs(cfg["policy_kwargs"]), **model_kwargs(cfg),
        )  # fmt: skip
        if cfg["policy_kwargs"].get("zero_init_action"):
            zero_action_head(model)
        return model, venv, []
    if ck.vecnormalize is not None:
        venv = VecNormalize.load(str(ck.vecnormalize), venv)
        venv.training = True
    if algorithm_of(cfg) not in OFF_POLICY:  # PPO: as it always resumed
        venv.seed(seed + ck.steps)  # new episodes, not the first run's again
        return cls.load(ck.model, env=venv, device="cpu", verbose=verbose), venv, []
    model = cls.load(ck.model, env=venv, device="cpu", verbose=verbose)
    venv.seed(seed + ck.steps)  # after loading, which seeds the envs with the first run's seed
    model.load_replay_buffer(ck.replay_buffer)
    load_random_state(model, ck.random_state)
    extra = []
    if ck.vecnormalize is not None:
        venv.training = False  # until learn() has reset the envs (NormalizeAfterReset)
        extra.append(NormalizeAfterReset(venv))
    return model, venv, extra


def _numba_threads() -> int:
    import numba

    return int(numba.get_num_threads())


def set_entry(cfg: dict[str, Any], assignment: str) -> None:
    """``--set a.b=value`` in ``cfg`` (value parsed as YAML), for every command that takes one."""
    key, sep, value = assignment.partition("=")
    if not sep or not key:
        raise ConfigError(f"--set {assignment!r}: expected KEY=VALUE")
    node = cfg
    parts = key.split(".")
    for n, p in enumerate(parts[:-1]):
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ConfigError(f"--set {assignment!r}: {'.'.join(parts[: n + 1])} is not a mapping")
    node[parts[-1]] = yaml.safe_load(value)


def build_parser() -> argparse.ArgumentParser:
    from ..common.cli_args import OneLineParser, integer

    p = OneLineParser(prog="undulate train", description=__doc__.splitlines()[0])
    p.add_argument("config", help="RL Zoo style YAML file, or a bundled config's name: "
                   + ", ".join(names("train")))
    p.add_argument("--out", default=None, help="output directory (default: runs/ppo/<config>)")
    p.add_argument("--n-timesteps", type=integer(1), default=None, help="override n_timesteps")
    p.add_argument("--seed", type=integer(0, MAX_SEED), default=None, help="override seed")
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="override a config entry, e.g. env_kwargs.max_episode_steps=100",
    )  # fmt: skip
    p.add_argument("--progress-bar", action="store_true", help="SB3's progress bar (rich)")
    p.add_argument("--quiet", action="store_true", help="no SB3 stdout table")
    p.add_argument("--resume", action="store_true",
                   help="continue the training in --out from its newest checkpoint up to "
                        "n_timesteps (the same config); start it if --out holds none")
    p.add_argument("--overwrite", action="store_true",
                   help="train into an --out that holds a training: its outputs are moved aside "
                        "once the new one is built and deleted once it has finished")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        with open(resolve(args.config, "train")) as f:
            raw = yaml.safe_load(f) or {}
        for a in args.set:
            set_entry(raw, a)
        if args.n_timesteps is not None:
            raw["n_timesteps"] = args.n_timesteps
        if args.seed is not None:
            raw["seed"] = args.seed
        cfg = load_train_config(raw)
        out = args.out or os.path.join("runs", "ppo", Path(args.config).stem)
        if args.resume:
            _check_resumable(cfg, Path(out))  # its errors before the env and torch set-up
        else:
            check_out_dir(out, args.overwrite)  # before the env and torch set-up, not after
    except (OSError, ConfigError, PresetError, yaml.YAMLError) as exc:
        print(f"undulate train: {exc}", file=sys.stderr)
        return 2
    try:
        info = train(cfg, out, verbose=0 if args.quiet else 1, progress_bar=args.progress_bar,
                     overwrite=args.overwrite, resume=args.resume)  # fmt: skip
    except OSError as exc:
        from dem_core.support.files import is_write_error, write_error_line

        if not is_write_error(exc):
            raise
        ck = latest_checkpoint(out)
        kept = (f"; the checkpoints in {out} are intact: rerun with --resume to go on from the "
                f"newest, {ck.model.name}" if ck is not None else "")  # fmt: skip
        print(f"undulate train: a write failed: {write_error_line(exc)}{kept}", file=sys.stderr)
        return 1
    print(
        f"trained {info['timesteps']} steps ({info['episodes']} episodes) in "
        f"{info['wall_time_s']:.1f} s ({info['steps_per_s']:.1f} steps/s); model in {out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
