"""The learning algorithms a training file may name (``algorithm: ppo | sac | tqc``).

* ``ppo``: stable-baselines3's PPO (on-policy; the default, and the algorithm of every earlier
  config and model);
* ``sac``: stable-baselines3's SAC (off-policy, a replay buffer);
* ``tqc``: sb3-contrib's TQC (SAC with a distributional critic whose top quantiles are dropped).

Each has its own schema of ``hyperparameters`` and ``policy_kwargs`` (:data:`HYPERPARAMETERS`,
:data:`POLICY_KWARGS`): a key of another algorithm is an unknown key there, named with the
accepted ones. :func:`algorithm_class` is the one place where a name becomes a class: training and
every loader (``undulate evaluate``, the leaderboard, the PPO study) go through
:func:`load_algorithm` with the training's saved config.

The off-policy classes are SB3's own with one addition: :func:`on_loop_top` registers a function
called at the top of each iteration of ``learn``'s loop (before a rollout is collected, after the
previous gradient steps), the one point where the model, its replay buffer and the random
generators describe the same moment of training; the checkpoints of an off-policy training are
written there (:mod:`agents.rl.checkpoints`), with the random generators' states, so that
``--resume`` continues the same learning.
"""

from __future__ import annotations

import io
import pickle
import random
import weakref
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BeforeValidator

from dem_core.support.schema import (
    Choice,
    Flag,
    Integer,
    List,
    Number,
    Strict,
    invalid,
    validate,
)
from dem_core.support.validation import parse_number

ALGORITHMS = ("ppo", "sac", "tqc")
#: The algorithms with a replay buffer (saved with every checkpoint).
OFF_POLICY = ("sac", "tqc")
DEFAULT_ALGORITHM = "ppo"

_POSITIVE = Number(0.0, lo_open=True)
_FRACTION = Number(0.0, 1.0, lo_open=True)


# ------------------------------------------------------------------------------ PPO
class PPOHyperparameters(Strict):
    """The PPO keyword arguments a config may set (defaults: SB3's)."""

    learning_rate: _POSITIVE = 3e-4
    n_steps: Integer(1) = 2048  # type: ignore[valid-type]
    batch_size: Integer(1) = 64  # type: ignore[valid-type]
    n_epochs: Integer(1) = 10  # type: ignore[valid-type]
    gamma: _FRACTION = 0.99  # type: ignore[valid-type]
    gae_lambda: Number(0.0, 1.0) = 0.95  # type: ignore[valid-type]
    clip_range: _POSITIVE = 0.2
    clip_range_vf: Number(0.0, lo_open=True, optional=True) = None  # type: ignore[valid-type]
    normalize_advantage: Flag = True
    ent_coef: Number(0.0) = 0.0  # type: ignore[valid-type]
    vf_coef: Number(0.0) = 0.5  # type: ignore[valid-type]
    max_grad_norm: _POSITIVE = 0.5
    use_sde: Flag = False
    sde_sample_freq: Integer(-1) = -1  # type: ignore[valid-type]
    target_kl: Number(0.0, lo_open=True, optional=True) = None  # type: ignore[valid-type]
    stats_window_size: Integer(1) = 100  # type: ignore[valid-type]


#: ``policy_kwargs.activation_fn`` by name.
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")


class PPOPolicyKwargs(Strict):
    """The ActorCriticPolicy options a config may set; ``zero_init_action``: the last layer of
    the action mean (``action_net``) starts at zero, so that the deterministic action is 0 for
    every observation before training (in ``"schedule_residual"`` mode: the base schedule)."""

    net_arch: List(Integer(1), min_length=0) = (64, 64)  # type: ignore[valid-type]
    activation_fn: Choice(ACTIVATIONS) = "tanh"  # type: ignore[valid-type]
    log_std_init: Number() = 0.0  # type: ignore[valid-type]
    ortho_init: Flag = True
    full_std: Flag = True
    squash_output: Flag = False
    share_features_extractor: Flag = True
    zero_init_action: Flag = False


# ------------------------------------------------------------------------------ SAC and TQC
def _ent_coef(value: Any) -> float | str:
    problem = "must be a number > 0, 'auto' or 'auto_X' (learned, starting from X > 0)"
    if isinstance(value, str) and value.startswith("auto"):
        if value == "auto":
            return value
        start, bad = parse_number(value[len("auto_"):], 0.0, lo_open=True)
        if value.startswith("auto_") and bad is None and start is not None:
            return value
        raise invalid(problem)
    number, bad = parse_number(value, 0.0, lo_open=True)
    if bad is not None:
        raise invalid(problem)
    return number


def _target_entropy(value: Any) -> float | str:
    if value == "auto":
        return value
    number, bad = parse_number(value)
    if bad is not None:
        raise invalid("must be a number or 'auto' (minus the action size)")
    return number


def _train_freq(value: Any) -> int | list:
    problem = "must be an integer >= 1 (env steps) or a pair [n, 'step' | 'episode']"
    if isinstance(value, (list, tuple)):
        if len(value) != 2 or value[1] not in ("step", "episode"):
            raise invalid(problem)
        n = value[0]
    else:
        n = value
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise invalid(problem)
    return [n, value[1]] if isinstance(value, (list, tuple)) else n


EntCoef = Annotated[float | str, BeforeValidator(_ent_coef)]
TargetEntropy = Annotated[float | str, BeforeValidator(_target_entropy)]
TrainFrequency = Annotated[int | list[int | str], BeforeValidator(_train_freq)]


class SACHyperparameters(Strict):
    """The SAC keyword arguments a config may set (defaults: SB3's). ``train_freq``: env steps
    (per env) between trainings, or ``[n, "episode"]``; ``gradient_steps``: per training (-1: as
    many as env steps collected); ``ent_coef``: a fixed entropy weight or ``"auto"``/
    ``"auto_X"`` (learned towards ``target_entropy``, from X)."""

    learning_rate: _POSITIVE = 3e-4
    buffer_size: Integer(1) = 1_000_000  # type: ignore[valid-type]
    learning_starts: Integer(0) = 100  # type: ignore[valid-type]
    batch_size: Integer(1) = 256  # type: ignore[valid-type]
    tau: Number(0.0, 1.0, lo_open=True) = 0.005  # type: ignore[valid-type]
    gamma: _FRACTION = 0.99  # type: ignore[valid-type]
    train_freq: TrainFrequency = 1
    gradient_steps: Integer(-1) = 1  # type: ignore[valid-type]
    ent_coef: EntCoef = "auto"
    target_update_interval: Integer(1) = 1  # type: ignore[valid-type]
    target_entropy: TargetEntropy = "auto"
    use_sde: Flag = False
    sde_sample_freq: Integer(-1) = -1  # type: ignore[valid-type]
    use_sde_at_warmup: Flag = False
    stats_window_size: Integer(1) = 100  # type: ignore[valid-type]


class TQCHyperparameters(SACHyperparameters):
    """TQC's keyword arguments: SAC's and the quantiles dropped from each critic's top."""

    top_quantiles_to_drop_per_net: Integer(0) = 2  # type: ignore[valid-type]


class SACPolicyKwargs(Strict):
    """The SAC policy options a config may set (defaults: SB3's); ``zero_init_action``: the last
    layer of the actor's mean (``actor.mu``) starts at zero (the deterministic action is 0)."""

    net_arch: List(Integer(1), min_length=0) = (256, 256)  # type: ignore[valid-type]
    activation_fn: Choice(ACTIVATIONS) = "relu"  # type: ignore[valid-type]
    log_std_init: Number() = -3.0  # type: ignore[valid-type]
    use_expln: Flag = False
    clip_mean: Number(0.0) = 2.0  # type: ignore[valid-type]
    n_critics: Integer(1) = 2  # type: ignore[valid-type]
    share_features_extractor: Flag = False
    zero_init_action: Flag = False


class TQCPolicyKwargs(SACPolicyKwargs):
    """TQC's policy options: SAC's and the quantiles of each critic."""

    n_quantiles: Integer(1) = 25  # type: ignore[valid-type]


HYPERPARAMETERS: dict[str, type[Strict]] = {
    "ppo": PPOHyperparameters, "sac": SACHyperparameters, "tqc": TQCHyperparameters,
}  # fmt: skip
POLICY_KWARGS: dict[str, type[Strict]] = {
    "ppo": PPOPolicyKwargs, "sac": SACPolicyKwargs, "tqc": TQCPolicyKwargs,
}  # fmt: skip


def check_algorithm(name: Any, error: Callable[[str], Exception]) -> str:
    """``name`` if it is one of :data:`ALGORITHMS`, else ``error("algorithm: got ...")``."""
    return validate(Choice(ALGORITHMS), name, error, "algorithm")


# ------------------------------------------------------------------------------ the classes
#: model -> the function :class:`LoopTop` calls before each rollout (see :func:`on_loop_top`).
_LOOP_TOP: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def on_loop_top(model: Any, fn: Callable[[], None] | None) -> None:
    """Call ``fn()`` at the top of each iteration of ``model.learn``'s loop (None: stop)."""
    if fn is None:
        _LOOP_TOP.pop(model, None)
    else:
        _LOOP_TOP[model] = fn


class LoopTop:
    """Mixin of the off-policy classes: :func:`on_loop_top`'s function before each rollout."""

    def collect_rollouts(self, *args: Any, **kwargs: Any) -> Any:
        fn = _LOOP_TOP.get(self)
        if fn is not None:
            fn()
        return super().collect_rollouts(*args, **kwargs)  # type: ignore[misc]


_CLASSES: dict[str, type] = {}


def algorithm_class(name: str) -> type:
    """The SB3 class of an algorithm's name (``ppo``, ``sac``, ``tqc``)."""
    if name not in ALGORITHMS:
        raise ValueError(f"algorithm: got {name!r}; must be one of {', '.join(ALGORITHMS)}")
    if name not in _CLASSES:
        if name == "ppo":
            from stable_baselines3 import PPO as cls
        elif name == "sac":
            from stable_baselines3 import SAC as base

            cls = type("SAC", (LoopTop, base), {"__module__": __name__})
        else:
            from sb3_contrib import TQC as base

            cls = type("TQC", (LoopTop, base), {"__module__": __name__})
        _CLASSES[name] = cls
    return _CLASSES[name]


def algorithm_of(cfg: Mapping[str, Any]) -> str:
    """The algorithm of a training's config (``ppo`` for configs written before the key)."""
    return str(cfg.get("algorithm") or DEFAULT_ALGORITHM)


def load_algorithm(zip_path: str | Path, cfg: Mapping[str, Any], **kwargs: Any) -> Any:
    """The model in ``zip_path`` loaded by the class of its training config's algorithm."""
    return algorithm_class(algorithm_of(cfg)).load(zip_path, device="cpu", **kwargs)


def model_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The config's hyperparameters as the algorithm's class takes them."""
    out = dict(cfg.get("hyperparameters") or {})
    if isinstance(out.get("train_freq"), list):  # SB3 takes the pair as a tuple
        out["train_freq"] = tuple(out["train_freq"])
    return out


def policy_kwargs(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """YAML-friendly policy kwargs as SB3 takes them: ``activation_fn`` by name (``tanh``,
    ``relu``); ``zero_init_action`` is not a policy argument (:func:`zero_action_head`)."""
    import torch.nn as nn

    out = {k: v for k, v in kwargs.items() if k != "zero_init_action"}
    act = out.get("activation_fn")
    if isinstance(act, str):  # one of ACTIVATIONS: the schema checked it
        names = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
        out["activation_fn"] = names[act]
    return out


def action_head(model: Any) -> Any:
    """The last linear layer of the actor's mean: PPO's ``policy.action_net``, SAC's and TQC's
    ``actor.mu`` (its first module when gSDE clips the mean)."""
    import torch.nn as nn

    head = model.policy.action_net if hasattr(model.policy, "action_net") else model.actor.mu
    if isinstance(head, nn.Sequential):
        head = head[0]
    if not isinstance(head, nn.Linear):
        raise TypeError(f"the actor's mean ends with {type(head).__name__}, not a linear layer")
    return head


def zero_action_head(model: Any) -> None:
    """Zero the weights and bias of :func:`action_head`: the deterministic action is then 0 for
    every observation (tanh(0) = 0 for SAC and TQC), until training moves them."""
    import torch

    head = action_head(model)
    with torch.no_grad():
        head.weight.zero_()
        head.bias.zero_()


# ------------------------------------------------------------------------------ resume state
def random_state(model: Any) -> dict[str, Any]:
    """The states of the generators a training draws from: torch's (actions, gSDE noise),
    NumPy's global one (the replay buffer's samples), Python's, and the action space's (the
    random actions before ``learning_starts``)."""
    import torch

    return {
        "torch": torch.get_rng_state(), "numpy": np.random.get_state(),
        "random": random.getstate(),
        "action_space": model.action_space.np_random.bit_generator.state,
    }  # fmt: skip


def set_random_state(model: Any, state: Mapping[str, Any]) -> None:
    """Restore what :func:`random_state` returned (after the model is loaded: loading seeds)."""
    import torch

    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["random"])
    model.action_space.np_random.bit_generator.state = state["action_space"]


def random_state_bytes(model: Any) -> bytes:
    return pickle.dumps(random_state(model), protocol=pickle.HIGHEST_PROTOCOL)


def replay_buffer_bytes(model: Any) -> bytes:
    """What ``model.save_replay_buffer`` writes, in memory (written atomically by the caller)."""
    buffer = io.BytesIO()
    model.save_replay_buffer(buffer)
    return buffer.getvalue()


def load_random_state(model: Any, path: str | Path) -> None:
    with open(path, "rb") as f:
        set_random_state(model, pickle.load(f))


__all__ = [
    "ACTIVATIONS", "ALGORITHMS", "DEFAULT_ALGORITHM", "HYPERPARAMETERS", "OFF_POLICY",
    "POLICY_KWARGS", "LoopTop", "PPOHyperparameters", "PPOPolicyKwargs", "SACHyperparameters",
    "SACPolicyKwargs", "TQCHyperparameters", "TQCPolicyKwargs", "action_head", "algorithm_class",
    "algorithm_of", "check_algorithm", "load_algorithm", "load_random_state", "model_kwargs",
    "on_loop_top", "policy_kwargs", "random_state", "random_state_bytes", "replay_buffer_bytes",
    "set_random_state", "zero_action_head",
]  # fmt: skip
