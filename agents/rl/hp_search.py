"""A small, resumable optuna search of the learned controllers' hyperparameters on the
unknown-force task's TRAINING packings (docs/leaderboard.md, "GranularIntruderUnknownForce-v0:
the evaluation plan": "Hyperparameters from a small optuna search on training packings").

    python -m agents.rl.hp_search run --config configs/ppo/ppo_unknown_force.yaml --out DIR \\
        --trials N [--steps 30000] [--seed K] [--packings 0 ... 7] [--set KEY=VALUE] [--workers W]
    python -m agents.rl.hp_search report --out DIR

Each trial draws a few hyperparameters of the recipe (:data:`SPACES`: PPO's learning rate,
initial log std, epochs, gamma; TQC's learning rate, initial log std, gradient steps per env
step, tau, initial entropy weight; both the residual's scale) with optuna's TPE sampler (seeded
by ``--seed``), trains the recipe so changed with the project's own :func:`agents.rl.train.train`
for ``--steps`` env steps (training seed ``--seed`` for every trial: the trials differ only in
their hyperparameters) into ``DIR/trial_NNN``, then plays its final model deterministically on
the training packings 0-7 under each of the three forces, every episode as the leaderboard plays
it (:func:`agents.rl.force_entries.play_job`: ``reset(seed=k, options={"F0": f})`` of the
registered task, the task's reward, so the return is the progress per energy). The trial's score
is the mean over packings of each packing's mean return over the forces. Trial 0 is the recipe's
own hyperparameters (enqueued). The zero-action start (the residual's base schedule, which every
``zero_init_action`` recipe plays before training) is played once on the same episodes, in
``DIR/zero_action``: the reference a trial must beat. Validation (8-23) and test (100-163)
packings are never played here.

Outputs (each rewritten atomically after every trial, by :mod:`agents.rl.hp_search_report`):
``DIR/trials.csv`` (one row per finished trial: its parameters, score, env steps and wall time)
and ``DIR/best.json`` (the best trial's parameters and config entries, its score and its paired
difference from the zero-action reference, the budget in env steps and wall time); ``report``
prints them as Markdown. A trial that raises stays unfinished: rerunning retries it.

Resuming: the study lives in ``DIR/study.db`` (SQLite) and rerunning the same command continues
it. Finished trials are kept. A trial cut short is continued with the same parameters: its
training resumes from its newest checkpoint (``undulate train --resume``: for TQC the same
learning, with its replay buffer and random states; for PPO a faithful, not bitwise,
continuation), or starts again if it has no intact checkpoint; its episodes already played
(``trial_NNN/training_episodes.csv``) are not played again. The sampler is pickled after every
draw (``DIR/sampler.pkl``), so the next trials are drawn as in the uninterrupted search, as long
as the finished trials' scores are the same (a PPO trial resumed mid-training may score
differently, and TPE then draws differently from there on). A kill between a draw and the
pickle leaves an older sampler: that is detected and said on stderr and in ``best.json``
(``sampler_resumes``), never silent. ``--seed``, ``--steps``, ``--packings``, the config and its
``--set`` overrides are those of the study: another value is refused (a new ``--out`` is a new
search); ``--trials`` may grow. One process per ``DIR`` (a lock file).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import pickle
import shutil
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dem_core.support.files import write_bytes_atomic, write_text_atomic

from ..common.outputs import read_rows
from ..common.stats import mean_ci
from .force_entries import FORCES, N_TRAINING, ROW_FIELDS, EntrySpec, canonical

#: The packings a search may play: the task's training packings, 0-7.
TRAINING = tuple(range(N_TRAINING))
DEFAULT_STEPS = 30_000
MAX_STEPS = 10_000_000
MAX_TRIALS = 1000
#: TPE's random trials before it models the scores (the recipe's trial 0 among them).
N_STARTUP = 8
STUDY_NAME = "hp_search"
STORAGE_FILE = "study.db"
SAMPLER_FILE = "sampler.pkl"
LOCK_FILE = ".hp_search.lock"
TRIALS_CSV = "trials.csv"
BEST_JSON = "best.json"
REFERENCE_DIR = "zero_action"
EPISODES_FILE = "training_episodes.csv"
RESULT_FILE = "result.json"
EPISODE_FIELDS = (*ROW_FIELDS, "wall_s")


# ------------------------------------------------------------------------------ the spaces
@dataclass(frozen=True)
class Param:
    """One searched hyperparameter: its optuna name, its place in the training config
    (``section.key``), and its distribution: ``log`` or ``uniform`` over [low, high], or one of
    ``choices``. ``auto`` (TQC's ``ent_coef``): the config holds ``"auto_<value>"``."""

    name: str
    path: str
    low: float = 0.0
    high: float = 0.0
    log: bool = False
    choices: tuple[Any, ...] = ()
    auto: bool = False

    def suggest(self, trial: Any) -> Any:
        """The trial's value (optuna's define-by-run ``suggest_*``)."""
        if self.choices:
            return trial.suggest_categorical(self.name, list(self.choices))
        return trial.suggest_float(self.name, self.low, self.high, log=self.log)

    def to_config(self, value: Any) -> Any:
        return f"auto_{float(value):.6g}" if self.auto else value

    def from_config(self, value: Any) -> Any:
        """The parameter of a config value (None if the space does not hold it)."""
        if self.auto:
            if not (isinstance(value, str) and value.startswith("auto_")):
                return None
            value = float(value[len("auto_"):])
        if self.choices:
            return value if value in self.choices else None
        ok = isinstance(value, (int, float)) and self.low <= float(value) <= self.high
        return float(value) if ok else None

    def describe(self) -> str:
        if self.choices:
            return f"{self.path} in {{{', '.join(map(str, self.choices))}}}"
        how = "log-uniform" if self.log else "uniform"
        return f"{self.path} {how} [{self.low:g}, {self.high:g}]"


_RESIDUAL = Param("residual_scale", "env_kwargs.residual_scale", choices=(0.25, 0.5))
_LR = Param("learning_rate", "hyperparameters.learning_rate", 1e-4, 1e-3, log=True)
#: The searched hyperparameters by algorithm (TQC's ``train_freq`` is held at 1: one training
#: per env step, ``gradient_steps`` gradient steps each).
SPACES: dict[str, tuple[Param, ...]] = {
    "ppo": (
        _LR,
        Param("log_std_init", "policy_kwargs.log_std_init", -2.0, -0.5),
        Param("n_epochs", "hyperparameters.n_epochs", choices=(5, 10, 20)),
        Param("gamma", "hyperparameters.gamma", choices=(0.99, 0.995, 0.999)),
        _RESIDUAL,
    ),
    "tqc": (
        _LR,
        Param("log_std_init", "policy_kwargs.log_std_init", -3.0, -1.0),
        Param("gradient_steps", "hyperparameters.gradient_steps", choices=(1, 2, 4)),
        Param("tau", "hyperparameters.tau", 0.002, 0.02, log=True),
        Param("ent_coef_init", "hyperparameters.ent_coef", 0.01, 0.5, log=True, auto=True),
        _RESIDUAL,
    ),
}
#: Config entries a search holds fixed whatever its overrides say.
FIXED: dict[str, dict[str, Any]] = {"ppo": {}, "tqc": {"hyperparameters.train_freq": 1}}


def space_of(cfg: Mapping[str, Any]) -> tuple[Param, ...]:
    """The searched parameters of a training config's algorithm (ValueError for another)."""
    algorithm = str(cfg.get("algorithm") or "ppo")
    if algorithm not in SPACES:
        raise ValueError(f"--config: algorithm {algorithm!r} has no search space; one of "
                         f"{', '.join(SPACES)}")  # fmt: skip
    return SPACES[algorithm]


def _get(cfg: Mapping[str, Any], path: str) -> Any:
    section, key = path.split(".")
    return (cfg.get(section) or {}).get(key)


def _put(cfg: dict[str, Any], path: str, value: Any) -> None:
    section, key = path.split(".")
    cfg[section] = {**(cfg.get(section) or {}), key: value}


def trial_config(base: Mapping[str, Any], params: Mapping[str, Any], steps: int,
                 seed: int) -> dict[str, Any]:  # fmt: skip
    """The training config of a trial: ``base`` with the trial's parameters, the search's fixed
    entries, ``steps`` env steps and training seed ``seed``, checked by
    :func:`agents.rl.train.load_train_config`."""
    from .train import load_train_config

    cfg = json.loads(json.dumps(dict(base)))  # a deep copy of plain data
    algorithm = str(cfg.get("algorithm") or "ppo")
    for p in space_of(cfg):
        _put(cfg, p.path, p.to_config(params[p.name]))
    for path, value in FIXED[algorithm].items():
        _put(cfg, path, value)
    cfg.update(n_timesteps=int(steps), seed=int(seed))
    return load_train_config(cfg)


def recipe_params(base: Mapping[str, Any]) -> dict[str, Any] | None:
    """The recipe's own values of the searched parameters (None if one is outside the space)."""
    out = {}
    for p in space_of(base):
        value = p.from_config(_get(base, p.path))
        if value is None:
            return None
        out[p.name] = value
    return out


# ------------------------------------------------------------------------------ the checks
def check_packings(packings: Sequence[int]) -> list[int]:
    """The packings as ints, each once, all training packings (0-7); else a ValueError."""
    ps = [int(p) for p in packings]
    if not ps or len(set(ps)) != len(ps):
        raise ValueError(f"--packings: got {ps}; need at least one, each once")
    if bad := [p for p in ps if p not in TRAINING]:
        raise ValueError(f"--packings: got {bad[0]}; the search plays the task's training "
                         f"packings only, 0-{N_TRAINING - 1} (8-23 are validation, 100-163 "
                         "test: never used by a hyperparameter search)")  # fmt: skip
    return ps


def check_budget(cfg: Mapping[str, Any], trials: int, steps: int) -> None:
    """ValueError naming ``--trials`` or ``--steps`` and the accepted range: at least one
    update of the config's algorithm (PPO: a rollout of n_steps x n_envs; TQC: past
    ``learning_starts``)."""
    if isinstance(trials, bool) or not 1 <= int(trials) <= MAX_TRIALS:
        raise ValueError(f"--trials: got {trials}; must be an integer in [1, {MAX_TRIALS}]")
    hp = cfg.get("hyperparameters") or {}
    if str(cfg.get("algorithm") or "ppo") == "ppo":
        low = int(hp.get("n_steps", 2048)) * int(cfg.get("n_envs", 8))
        why = "one PPO rollout, n_steps x n_envs"
    else:
        low = int(hp.get("learning_starts", 100)) + int(cfg.get("n_envs", 1))
        why = "past learning_starts"
    if isinstance(steps, bool) or not low <= int(steps) <= MAX_STEPS:
        raise ValueError(f"--steps: got {steps}; must be an integer in [{low}, {MAX_STEPS}] "
                         f"env steps for this config (at least {why})")  # fmt: skip


def base_config(config: str | os.PathLike[str], sets: Sequence[str] = (),
                task_overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
    """The search's base config: the training file, its ``--set KEY=VALUE`` overrides (none of a
    searched or fixed entry) and ``task_overrides`` (tests only: task keywords, e.g. shorter
    episodes, which the episodes played are given too) in its ``env_kwargs``."""
    import yaml

    from dem_core.configuration.presets import resolve

    from .train import set_entry

    with open(resolve(config, "train")) as f:
        raw = yaml.safe_load(f) or {}
    space = space_of(raw)
    held = {p.path for p in space} | set(FIXED[str(raw.get("algorithm") or "ppo")])
    for a in sets:
        key = a.partition("=")[0]
        if key in held:
            raise ValueError(f"--set {a!r}: {key} is searched or held by the search; set "
                             "another entry")  # fmt: skip
        set_entry(raw, a)
    if raw.get("env_id") != "GranularIntruderUnknownForce-v0":
        raise ValueError(f"--config {config}: env_id {raw.get('env_id')!r}; the search is of "
                         "the unknown-force task, GranularIntruderUnknownForce-v0")  # fmt: skip
    raw["env_kwargs"] = {**(raw.get("env_kwargs") or {}), **(task_overrides or {})}
    return raw


# ------------------------------------------------------------------------------ episodes
def play_run(run: Path, kind: str, packings: Sequence[int],
             overrides: Mapping[str, Any] | None, workers: int = 0,
             verbose: bool = True) -> list[dict[str, str]]:  # fmt: skip
    """The deterministic episodes of a training folder's final model (``kind`` ``learned``) or
    of its zero action (``zero_action``) on ``packings`` x :data:`FORCES`, those
    ``run/training_episodes.csv`` lacks played (each row written as it finishes); all rows."""
    from .force_entries import row_key
    from .force_leaderboard import RowFile, run_jobs

    rows = RowFile(run / EPISODES_FILE, EPISODE_FIELDS, row_key)
    name = run.name
    spec = EntrySpec(name, kind, str(run), "final" if kind == "learned" else None)
    jobs = [(spec, 0, p, f, dict(overrides or {})) for f in FORCES for p in packings
            if row_key({"policy": name, "train_seed": _seed_of(run), "packing": p, "F0": f})
            not in rows.rows]  # fmt: skip
    t0 = [time.perf_counter()]

    def record(res: dict[str, Any]) -> None:
        r = {**res["row"], "split": "training", "wall_s": time.perf_counter() - t0[0]}
        t0[0] = time.perf_counter()
        rows.add(r)
        if verbose:
            print(f"  {name} packing {r['packing']} F0 {r['F0']:g}: return {r['return']:.4f}",
                  flush=True)  # fmt: skip

    run_jobs(jobs, record, workers)
    keys = {(str(p), f"{f:g}") for p in packings for f in FORCES}
    return [r for r in read_rows(run / EPISODES_FILE) if (r["packing"], f"{float(r['F0']):g}")
            in keys]  # fmt: skip


def _seed_of(run: Path) -> int:
    from .force_entries import run_config

    return int(run_config(run).get("seed", 0))


def score(rows: Sequence[Mapping[str, Any]], packings: Sequence[int]) -> dict[str, Any]:
    """The score of a policy's episodes: the mean over ``packings`` of each packing's mean
    return over the forces, its 95% t half-width, the per-packing values, the mean per force,
    the env steps played and the episodes' wall time."""
    got = {(int(r["packing"]), f"{float(r['F0']):g}"): float(r["return"]) for r in rows}
    missing = [(p, f) for p in packings for f in FORCES if (p, f"{f:g}") not in got]
    if missing:
        raise ValueError(f"score: no episode of packing {missing[0][0]} at F0 {missing[0][1]:g}")
    per = [float(np.mean([got[(p, f"{f:g}")] for f in FORCES])) for p in packings]
    m, h, _ = mean_ci(per)
    return {"score": m, "ci95": None if not math.isfinite(h) else h,
            "per_packing": dict(zip(map(str, packings), per, strict=True)),
            "per_force": {f"{f:g}": float(np.mean([got[(p, f"{f:g}")] for p in packings]))
                          for f in FORCES},
            "eval_env_steps": int(sum(int(float(r["elapsed_steps"])) for r in rows)),
            "eval_wall_s": float(sum(float(r.get("wall_s") or 0.0) for r in rows))}  # fmt: skip


# ------------------------------------------------------------------------------ trials
def train_trial(cfg: Mapping[str, Any], run: Path, verbose: bool = True) -> dict[str, Any]:
    """Train (or resume, or find finished) a trial's training in ``run``; its train_info."""
    from .algorithms import OFF_POLICY, algorithm_of
    from .checkpoints import find_checkpoint
    from .train import OUTPUTS, train

    info_path = run / "train_info.json"
    if info_path.is_file() and (run / "model.zip").is_file():
        info = json.loads(info_path.read_text())
        if int(info["timesteps"]) >= int(cfg["n_timesteps"]):
            return info
    if run.is_dir() and any((run / n).exists() for n in OUTPUTS):
        ck, _ = find_checkpoint(run, need_vecnormalize=bool(cfg["normalize"]),
                                need_replay_buffer=algorithm_of(cfg) in OFF_POLICY)  # fmt: skip
        if ck is None:  # killed before its first checkpoint: start it again
            print(f"hp_search: {run} holds no intact checkpoint; training it again",
                  file=sys.stderr)  # fmt: skip
            shutil.rmtree(run)
        elif verbose:
            print(f"  resuming {run.name} from {ck.model.name}", flush=True)
    return train(cfg, run, verbose=0, resume=True)


def run_trial(number: int, params: Mapping[str, Any], base: Mapping[str, Any], out: Path, *,
              steps: int, seed: int, packings: Sequence[int],
              overrides: Mapping[str, Any] | None, workers: int = 0,
              verbose: bool = True) -> dict[str, Any]:  # fmt: skip
    """One trial (train, play, score) in ``out/trial_NNN``; its result, also in result.json."""
    run = out / f"trial_{number:03d}"
    done = run / RESULT_FILE
    if done.is_file():
        return json.loads(done.read_text())
    cfg = trial_config(base, params, steps, seed)
    info = train_trial(cfg, run, verbose)
    rows = play_run(run, "learned", packings, overrides, workers, verbose)
    res = {"number": int(number), "params": dict(params), **score(rows, packings),
           "env_steps": int(info["timesteps"]), "train_wall_s": float(info["wall_time_s"])}
    res["wall_s"] = res["train_wall_s"] + res["eval_wall_s"]
    for old in (run / "checkpoints").glob("ppo_replay_buffer_*_steps.pkl"):
        old.unlink()  # only a resumed training needs it (TQC: ~45 MB a trial)
    write_text_atomic(done, json.dumps(res, indent=2) + "\n")
    return res


def reference(base: Mapping[str, Any], out: Path, *, seed: int, packings: Sequence[int],
              overrides: Mapping[str, Any] | None, workers: int = 0,
              verbose: bool = True) -> dict[str, Any]:  # fmt: skip
    """The zero-action start (the residual's base schedule) on the search's episodes, played
    once into ``out/zero_action``."""
    import yaml

    run = out / REFERENCE_DIR
    run.mkdir(parents=True, exist_ok=True)
    cfg = trial_config(base, recipe_params(base) or _any_params(base), 1, seed)
    if not (run / "config.yaml").is_file():
        write_text_atomic(run / "config.yaml", yaml.safe_dump(cfg, sort_keys=False))
    rows = play_run(run, "zero_action", packings, overrides, workers, verbose)
    return score(rows, packings)


def _any_params(base: Mapping[str, Any]) -> dict[str, Any]:
    return {p.name: p.choices[0] if p.choices else p.low for p in space_of(base)}


# ------------------------------------------------------------------------------ the study
@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    import fcntl

    with open(out / LOCK_FILE, "a") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise ValueError(f"--out {out}: another hp_search process is running on it") from None
        yield


def _save_sampler(out: Path, sampler: Any, seed: int, asked: int) -> None:
    write_bytes_atomic(out / SAMPLER_FILE, pickle.dumps({"seed": int(seed), "asked": int(asked),
                                                         "sampler": sampler}))  # fmt: skip


def _sampler(out: Path, seed: int, n_trials: int) -> tuple[Any, str | None]:
    """The pickled sampler (or a new seeded TPE) and a note if it is not the state after the
    study's last draw (``n_trials``: the trials drawn so far)."""
    import optuna

    path = out / SAMPLER_FILE
    fresh = optuna.samplers.TPESampler(seed=int(seed), n_startup_trials=N_STARTUP)
    if not path.is_file():
        note = None if n_trials == 0 else (f"{path} is missing: the next trials are drawn by a "
                                           "new sampler of the same seed, and may differ from "
                                           "the uninterrupted search's")  # fmt: skip
        return fresh, note
    try:
        saved = pickle.loads(path.read_bytes())
    except Exception as exc:
        raise ValueError(f"{path}: unreadable ({type(exc).__name__}); delete it to go on with a "
                         "new sampler (the next trials then differ)") from None
    if int(saved.get("asked", -1)) != n_trials:
        return saved["sampler"], (f"{path} is the sampler after {saved.get('asked')} draws, the "
                                  f"study holds {n_trials} trials (killed between a draw and "
                                  "its save): the next trials may differ from the "
                                  "uninterrupted search's")  # fmt: skip
    return saved["sampler"], None


def _settings(base: Mapping[str, Any], steps: int, seed: int,
              packings: Sequence[int]) -> dict[str, Any]:  # fmt: skip
    return {"config": canonical(base), "steps": int(steps), "seed": int(seed),
            "packings": list(packings)}  # fmt: skip


def search(config: str | os.PathLike[str], out: str | os.PathLike[str], *, trials: int,
           steps: int = DEFAULT_STEPS, seed: int = 0, packings: Sequence[int] = TRAINING,
           sets: Sequence[str] = (), workers: int = 0,
           task_overrides: Mapping[str, Any] | None = None,
           verbose: bool = True) -> dict[str, Any]:  # fmt: skip
    """Run (or continue) the search in ``out`` until it has ``trials`` finished trials; returns
    best.json's content. ``task_overrides`` (tests only) change the task's keywords (shorter
    episodes) for the trainings and the episodes alike."""
    import optuna

    from .hp_search_report import write_outputs

    packings = check_packings(packings)
    base = base_config(config, sets, task_overrides)
    check_budget(base, trials, steps)
    trial_config(base, recipe_params(base) or _any_params(base), steps, seed)  # errors now
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    kw = {"seed": seed, "packings": packings, "overrides": task_overrides, "workers": workers,
          "verbose": verbose}  # fmt: skip
    with _locked(out):
        storage = storage_url(out)
        try:
            study = optuna.load_study(study_name=STUDY_NAME, storage=storage)
        except KeyError:
            study = None
        settings = _settings(base, steps, seed, packings)
        sampler, note = _sampler(out, seed, _drawn(study) if study is not None else 0)
        study = optuna.create_study(study_name=STUDY_NAME, storage=storage, sampler=sampler,
                                    direction="maximize", load_if_exists=True)  # fmt: skip
        if "settings" not in study.user_attrs:
            study.set_user_attr("settings", settings)
            if (start := recipe_params(base)) is not None:
                study.enqueue_trial(start)  # trial 0: the recipe as written
        else:
            _refuse_other(study.user_attrs["settings"], settings, out)
        if note:
            print(f"hp_search: {note}", file=sys.stderr)
            study.set_user_attr("sampler_resumes", [*study.user_attrs.get("sampler_resumes",
                                                                          []), note])
        ref = reference(base, out, **kw)
        if verbose:
            print(f"zero-action start: {ref['score']:.4f}", flush=True)
        running = optuna.trial.TrialState.RUNNING
        names = {p.name for p in space_of(base)}
        for t in study.get_trials(deepcopy=False, states=(running,)):  # cut short: go on
            if set(t.params) != names:  # killed while its parameters were drawn
                study.tell(t.number, state=optuna.trial.TrialState.FAIL)
                continue
            if verbose:
                print(f"trial {t.number} (cut short, continued): {t.params}", flush=True)
            res = run_trial(t.number, t.params, base, out, steps=steps, **kw)
            study.tell(t.number, res["score"])
            write_outputs(out)
        while _n_complete(study) < int(trials):
            trial = study.ask()
            params = {p.name: p.suggest(trial) for p in space_of(base)}
            _save_sampler(out, study.sampler, seed, _drawn(study))
            if verbose:
                print(f"trial {trial.number}: {params}", flush=True)
            res = run_trial(trial.number, params, base, out, steps=steps, **kw)
            study.tell(trial.number, res["score"])
            if verbose:
                print(f"trial {trial.number}: score {res['score']:.4f} ({res['wall_s']:.0f} s)",
                      flush=True)  # fmt: skip
            write_outputs(out)
        return write_outputs(out)


def _refuse_other(saved: Mapping[str, Any], now: Mapping[str, Any], out: Path) -> None:
    names = {"config": "--config / --set", "steps": "--steps", "seed": "--seed",
             "packings": "--packings"}  # fmt: skip
    for key, option in names.items():
        if saved.get(key) != now.get(key):
            shown = "" if key == "config" else f" (it was {saved.get(key)}, now {now.get(key)})"
            raise ValueError(f"{option}: the search in {out} was started with another value"
                             f"{shown}; give the same to resume it, or a new --out")


def storage_url(out: Path) -> str:
    """The study's SQLite storage in ``out``."""
    return f"sqlite:///{(out / STORAGE_FILE).resolve()}"


def _drawn(study: Any) -> int:
    """The study's trials asked for (every state but WAITING: an enqueued trial not yet run)."""
    import optuna

    return len([t for t in study.get_trials(deepcopy=False)
                if t.state != optuna.trial.TrialState.WAITING])  # fmt: skip


def _n_complete(study: Any) -> int:
    import optuna

    return len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)))


# ------------------------------------------------------------------------------ CLI
def build_parser() -> argparse.ArgumentParser:
    from dem_core.support.schema import MAX_SEED

    from ..common.cli_args import OneLineParser, integer

    p = OneLineParser(prog="python -m agents.rl.hp_search", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run or continue the search")
    r.add_argument("--config", required=True, help="the recipe (a training file or bundled name)")
    r.add_argument("--out", required=True, help="the search's folder (rerun: it continues)")
    r.add_argument("--trials", type=integer(1, MAX_TRIALS), required=True,
                   help="finished trials to reach")
    r.add_argument("--steps", type=integer(1, MAX_STEPS), default=DEFAULT_STEPS,
                   help="env steps per trial's training")
    r.add_argument("--seed", type=integer(0, MAX_SEED), default=0,
                   help="the sampler's seed and every trial's training seed")
    r.add_argument("--packings", type=integer(0), nargs="+", default=list(TRAINING),
                   help="training packings played (default 0-7; only 0-7 accepted)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override an entry of the recipe that the search does not draw")
    r.add_argument("--workers", type=integer(0), default=0,
                   help="spawned processes for the episodes (0: this one)")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    s = sub.add_parser("report", help="a Markdown summary of a search")
    s.add_argument("--out", required=True, help="the search's folder")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    from dem_core.configuration.config import ConfigError
    from dem_core.configuration.presets import PresetError

    from ..common.cli_args import run_with_one_line_errors

    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    prog = f"python -m agents.rl.hp_search {args.command}"
    return run_with_one_line_errors(prog, lambda: _run(args),
                                    (ValueError, ConfigError, PresetError))  # fmt: skip


def _run(args: argparse.Namespace) -> int:
    if args.command == "run":
        best = search(args.config, args.out, trials=args.trials, steps=args.steps,
                      seed=args.seed, packings=args.packings, sets=args.set,
                      workers=args.workers, verbose=not args.quiet)  # fmt: skip
        b = best["best"]
        print(f"best trial {b['number']}: score {b['score']:.4f} (zero-action start "
              f"{best['zero_action']['score']:.4f}); {args.out}/{BEST_JSON}")
    else:
        from .hp_search_report import report

        print(report(args.out), end="")
    return 0


__all__ = ["SPACES", "TRAINING", "Param", "base_config", "check_budget", "check_packings",
           "main", "play_run", "recipe_params", "reference", "run_trial", "score", "search",
           "space_of", "storage_url", "train_trial", "trial_config"]  # fmt: skip

if __name__ == "__main__":
    sys.exit(main())
