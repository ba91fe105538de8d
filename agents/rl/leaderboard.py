"""Schedule baselines and the leaderboard of GranularIntruder-v1 (docs/leaderboard.md).

    python -m agents.rl.leaderboard tune --out runs/leaderboard/tune [--trials 36]
                                      [--packings 0 1 2] [--workers 1]
                                      [--scheduler tcp://HOST:8786]
    python -m agents.rl.leaderboard evaluate --tune runs/leaderboard/tune --csv EPISODES.csv
    python -m agents.rl.leaderboard learned --model runs/ppo/DIR --name NAME --csv EPISODES.csv
    python -m agents.rl.leaderboard report --csv EPISODES.csv --out docs/leaderboard.md

``tune`` searches the open-loop schedule family of :mod:`undulate_env.schedules` (omega, swing
A, bias, waveform) with optuna's CMA-ES sampler on training packings, maximising the mean
episode return of ``GranularIntruder-v1`` with its keyword defaults (the return is the episode's
progress per energy). Trials are evaluated on the sweep engine's executors (local processes by
default, a Dask scheduler with ``--scheduler``); the study lives in an SQLite file, its
sampler's state in ``sampler.pkl`` and every finished episode in ``trials.csv``, so a killed
search resumes as the same seed's uninterrupted search goes on: finished trials are kept, trials
cut short are re-evaluated with the same parameters, the next trials drawn as they would have
been.

``evaluate`` replays the constant push, the paper's sinusoids, the tuned best and a few
hand-picked schedules on held-out packings (one row per episode, appended atomically, resumed
by key). ``learned`` replays a model trained with ``undulate train`` on
``env_id: GranularIntruder-v1`` (deterministic, its own action mode, everything else the
leaderboard's) as rows of family ``learned``. ``report`` writes the tables.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dem_core.support.files import write_bytes_atomic, write_text_atomic

from ..common.outputs import append_rows as append_table_rows
from ..common.outputs import read_rows

ENV_ID = "GranularIntruder-v1"
#: Training packings of the registered task are 0 .. 7 (n_packings = 8); held out from 8.
TRAIN_PACKINGS = (0, 1, 2, 3)
HELD_OUT = tuple(range(8, 24))
#: The paper's sinusoids on the leaderboard (rad/s): >= 3 periods in a 0.5 s episode, <= 500
#: so that the 2 ms angle hold resolves a period (>= 6 intervals).
SINUSOID_OMEGAS = (40.0, 50.0, 70.0, 100.0, 144.0, 200.0, 250.0, 300.0, 400.0, 500.0)
FAMILIES = ("constant", "sinusoid", "schedule", "learned")
ROW_FIELDS = (
    "policy", "family", "train_seed", "packing", "return", "mean_velocity",
    "progress_per_energy", "outcome", "env_id", "waveform", "omega", "amplitude_deg",
    "bias_deg", "net_progress", "episode_time", "total_positive_work", "total_charged_energy",
    "total_dissipated_energy", "resting_power", "elapsed_steps", "F0",
)  # fmt: skip
KEY_FIELDS = ("policy", "train_seed", "packing")


# ------------------------------------------------------------------------------ CSV rows
def _key(row: Mapping[str, Any]) -> tuple[str, ...]:
    return tuple(str(row.get(k, "")) for k in KEY_FIELDS)


def append_rows(path: str | os.PathLike[str], rows: Sequence[Mapping[str, Any]],
                fields: Sequence[str] = ROW_FIELDS) -> None:  # fmt: skip
    """Add ``rows`` to the CSV (rewritten atomically; a row with the same key is replaced)."""
    append_table_rows(path, rows, fields, _key)


# ------------------------------------------------------------------------------ rollouts
def run_schedules(
    schedules: Sequence[Any], packings: Sequence[int], env_kwargs: Mapping[str, Any] | None = None,
    env_id: str = ENV_ID,
) -> list[dict[str, Any]]:  # fmt: skip
    """One episode of ``schedules[i]`` on packing ``packings[i]`` for every i, all stepped in one
    batched vector env (``gym.make_vec(env_id, ...)``, angle mode); the episode summaries, each
    with its ``return`` (the sum of the rewards) and ``packing``."""
    if len(schedules) != len(packings):
        raise ValueError("schedules and packings: need the same, non-zero length")

    def actions(task, k: int, obs: np.ndarray) -> np.ndarray:
        if task.action_mode != "angle":
            raise ValueError(f"action_mode = {task.action_mode!r}: schedules need 'angle'")
        dt = task.control_interval
        return np.array([[s.action_at_step(k, dt)] for s in schedules], dtype=np.float32)

    return run_episodes(actions, packings, env_kwargs, env_id)


def run_episodes(
    actions: Callable[[Any, int, np.ndarray], np.ndarray], packings: Sequence[int],
    env_kwargs: Mapping[str, Any] | None = None, env_id: str = ENV_ID,
) -> list[dict[str, Any]]:  # fmt: skip
    """One episode on each of ``packings``, all stepped in one batched vector env, the actions
    of step k given by ``actions(task, k, observations)``; the episode summaries, each with its
    ``return`` (the sum of the rewards), ``packing``, ``F0`` and ``packing_fraction``."""
    import gymnasium as gym

    import undulate_env  # noqa: F401  (registers the ids)

    if not packings:
        raise ValueError("packings: need at least one")
    kw = dict(env_kwargs or {})
    n_packings = max(int(kw.get("n_packings", 8)), max(packings) + 1)
    venv = gym.make_vec(env_id, num_envs=len(packings), **{**kw, "n_packings": n_packings})
    try:
        task = venv.unwrapped.task
        obs, _ = venv.reset(seed=[int(p) for p in packings])
        n = len(packings)
        returns = np.zeros(n)
        done = np.zeros(n, dtype=bool)
        out: list[dict[str, Any] | None] = [None] * n
        k = 0
        while not done.all():
            obs, rew, term, trunc, info = venv.step(actions(task, k, obs))
            returns += np.where(done, 0.0, rew)
            for e in np.flatnonzero((term | trunc) & ~done):
                summ = {k: (v[e].item() if hasattr(v[e], "item") else v[e])
                        for k, v in info["episode_summary"].items() if not k.startswith("_")}
                out[e] = {**summ, "return": float(returns[e]), "packing": int(packings[e]),
                          "F0": task.F0, "packing_fraction": task.packing_fraction}  # fmt: skip
                done[e] = True
            k += 1  # a finished env is autoreset and stepped on; its new episode is ignored
        return [o for o in out if o is not None]
    finally:
        venv.close()


def episode_row(policy: str, family: str, schedule: Any, summary: Mapping[str, Any],
                train_seed: Any = "", env_id: str = ENV_ID) -> dict[str, Any]:  # fmt: skip
    """A leaderboard row (:data:`ROW_FIELDS`) from an episode summary of :func:`run_schedules`."""
    return {
        "policy": policy, "family": family, "train_seed": train_seed,
        "packing": int(summary["packing"]), "return": summary["return"],
        "mean_velocity": summary["mean_velocity"],
        "progress_per_energy": summary["progress_per_energy"], "outcome": summary["outcome"],
        "env_id": env_id,
        "waveform": "" if schedule is None else schedule.waveform,
        "omega": "" if schedule is None else schedule.omega,
        "amplitude_deg": "" if schedule is None else math.degrees(schedule.amplitude),
        "bias_deg": "" if schedule is None else math.degrees(schedule.bias),
        "net_progress": summary["net_progress"], "episode_time": summary["episode_time"],
        "total_positive_work": summary["total_positive_work"],
        "total_charged_energy": summary["total_charged_energy"],
        "total_dissipated_energy": summary["total_dissipated_energy"],
        "resting_power": summary["resting_power"], "elapsed_steps": summary["elapsed_steps"],
        "F0": summary.get("F0", ""),
    }  # fmt: skip


# ------------------------------------------------------------------------------ search
#: The optimiser's box: u in [0, 1]^4 -> (log omega, A, bias, waveform index floor(3 u)).
def trial_schedule(params: Mapping[str, float]):
    """The schedule of a trial's parameters (``u_omega``, ``u_amplitude``, ``u_bias``,
    ``u_waveform`` in [0, 1]; the waveform is ``WAVEFORMS[min(int(3 u), 2)]``)."""
    from undulate_env.schedules import WAVEFORMS, schedule_from_vector

    w = WAVEFORMS[min(int(3.0 * float(params["u_waveform"])), len(WAVEFORMS) - 1)]
    return schedule_from_vector(
        (params["u_omega"], params["u_amplitude"], params["u_bias"]), w
    )


@dataclass(frozen=True)
class SearchFamily:
    """What :func:`tune` searches: a point of the unit box (``x0``'s keys, each in [0, 1]) ->
    a policy, and how that policy plays a batch of episodes. Its functions are module-level
    (they travel to the sweep engine's worker processes by name)."""

    name: str  # the optuna study's name
    x0: Mapping[str, float]  # where the search starts
    policy: Callable[[Mapping[str, float]], Any]  # params -> policy (label(), as_dict())
    play: Callable[[Any, list[int], dict[str, Any]], list[dict[str, Any]]]  # summaries


def play_schedule(sched: Any, packings: list[int], env_kwargs: dict[str, Any]) -> list[dict]:
    """One episode of ``sched`` (anything with ``action_at_step``) on each of ``packings``."""
    return run_schedules([sched] * len(packings), packings, env_kwargs)


#: The open-loop schedule family of :mod:`undulate_env.schedules` (the leaderboard's search):
#: it starts at the centre of the box's omega/bias and a moderate swing.
SCHEDULE_FAMILY = SearchFamily(
    name="schedules",
    x0={"u_omega": 0.7, "u_amplitude": 0.4, "u_bias": 0.5, "u_waveform": 0.5},
    policy=trial_schedule, play=play_schedule,
)  # fmt: skip


def _evaluate_trial(number: int, params: dict[str, float], packings: list[int],
                    env_kwargs: dict[str, Any] | None = None,
                    conditions: Sequence[Mapping[str, Any]] = ({},),
                    family: SearchFamily = SCHEDULE_FAMILY) -> dict:  # fmt: skip
    """Worker task: one trial's episodes (the return per condition and packing)."""
    policy = family.policy(params)
    t0 = time.perf_counter()
    summaries = []
    for cond in conditions:  # one batch per condition: its packings share a body count
        summaries += family.play(policy, packings, {**(env_kwargs or {}), **cond})
    return {"number": number, "params": params, "summaries": summaries,
            "wall": time.perf_counter() - t0}  # fmt: skip


def trial_fields(family: SearchFamily = SCHEDULE_FAMILY) -> tuple[str, ...]:
    """The columns of a search's ``trials.csv``."""
    return ("trial", *ROW_FIELDS, *family.x0, "wall_s", "packing_fraction")


TRIAL_FIELDS = trial_fields()


def tune(
    out: str | os.PathLike[str], *, trials: int = 24, packings: Sequence[int] = TRAIN_PACKINGS,
    workers: int = 1, scheduler: str | None = None, seed: int = 0, verbose: bool = True,
    env_kwargs: Mapping[str, Any] | None = None,
    conditions: Sequence[Mapping[str, Any]] | None = None,
    family: SearchFamily = SCHEDULE_FAMILY, x0: Mapping[str, float] | None = None,
    try_start: bool = False,
) -> dict[str, Any]:  # fmt: skip
    """CMA-ES search of a policy family (optuna; default the schedules); resumable. Returns the
    best trial.

    ``env_kwargs`` are passed to ``gym.make_vec`` (the leaderboard's search uses the registered
    defaults). With ``conditions`` (a list of further env keywords, e.g. one packing fraction
    each) every trial plays each packing under each condition and scores the mean return over
    all of them: the search for one schedule robust to a mixture of media. ``x0`` (default the
    family's) is where the search starts; with ``try_start`` it is also played as trial 0."""
    ekw = dict(env_kwargs or {})
    conds = [dict(c) for c in (conditions or [{}])]
    if not conds:
        raise ValueError("conditions: need at least one (None: the env keywords alone)")
    import optuna

    from ..sweeps.sweep import make_executor

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    packings = [int(p) for p in packings]
    trials_csv = out / "trials.csv"
    storage = f"sqlite:///{(out / 'study.db').resolve()}"
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    x0 = dict(family.x0 if x0 is None else x0)
    if set(x0) != set(family.x0):
        raise ValueError(f"x0: needs the keys {sorted(family.x0)}, got {sorted(x0)}")
    fields = trial_fields(family)
    sampler = _load_sampler(out / SAMPLER_FILE, seed) or optuna.samplers.CmaEsSampler(
        x0=x0, sigma0=0.25, seed=seed, n_startup_trials=0, warn_independent_sampling=False)
    study = optuna.create_study(study_name=family.name, storage=storage, direction="maximize",
                                sampler=sampler, load_if_exists=True)  # fmt: skip
    started = study.user_attrs.get("seed")
    if started is None:
        study.set_user_attr("seed", int(seed))
        if try_start:  # the start itself is trial 0, so the best is never below it
            study.enqueue_trial(x0)
    elif int(started) != int(seed):
        raise ValueError(f"--seed: got {seed}; the search in {out} was started with seed "
                         f"{started} (give that seed to resume it, or a new --out)")  # fmt: skip
    rows = read_rows(trials_csv)
    have: dict[int, list[dict[str, str]]] = {}
    for r in rows:
        have.setdefault(int(r["trial"]), []).append(r)
    running = [t for t in study.get_trials(deepcopy=False)
               if t.state == optuna.trial.TrialState.RUNNING]  # fmt: skip
    dist = optuna.distributions.FloatDistribution(0.0, 1.0)

    def record(res: dict) -> None:
        num, params = res["number"], res["params"]
        sched = family.policy(params)
        rs = []
        for s in res["summaries"]:
            row = episode_row(f"trial_{num}", "schedule", sched, s)
            rs.append({**row, "trial": num, **params, "wall_s": res["wall"],
                       "packing_fraction": s.get("packing_fraction", "")})  # fmt: skip
        append_trial_rows(trials_csv, rs, fields)
        value = float(np.mean([s["return"] for s in res["summaries"]]))
        study.tell(num, value)
        if verbose:
            print(f"trial {num}: {sched.label()} mean return {value:.4f} "
                  f"({res['wall']:.0f} s)", flush=True)  # fmt: skip

    with make_executor(workers, scheduler) as ex:
        # trials cut short by a kill: their rows if all written, else evaluate them again
        pending = []
        for t in running:
            params = {k: float(v) for k, v in t.params.items()}
            got = have.get(t.number, [])
            if len(got) >= len(packings) * len(conds):
                study.tell(t.number, float(np.mean([float(r["return"]) for r in got])))
            else:
                pending.append(ex.submit(_evaluate_trial, t.number, params, packings, ekw,
                                         conds, family))  # fmt: skip
        for f in pending:
            record(f.result())
        batch = max(1, int(workers))
        while True:
            n_done = len([t for t in study.get_trials(deepcopy=False)
                          if t.state == optuna.trial.TrialState.COMPLETE])  # fmt: skip
            if n_done >= trials:
                break
            asked = []
            for _ in range(min(batch, trials - n_done)):
                t = study.ask({k: dist for k in x0})
                asked.append(t)
            _save_sampler(out / SAMPLER_FILE, study.sampler, seed)  # its state after these asks
            futs = [ex.submit(_evaluate_trial, t.number, dict(t.params), packings, ekw, conds,
                              family) for t in asked]  # fmt: skip
            for f in futs:
                record(f.result())
    best = study.best_trial
    res = {"number": best.number, "value": best.value, "params": dict(best.params),
           "schedule": family.policy(best.params).as_dict()}  # fmt: skip
    import json

    write_text_atomic(out / "best.json", json.dumps(res, indent=2) + "\n")
    return res


#: The search's sampler, pickled after every ask (optuna's documented way to resume a study
#: with its sampler's state): a resumed search draws what the uninterrupted one would have.
SAMPLER_FILE = "sampler.pkl"


def _save_sampler(path: Path, sampler: Any, seed: int) -> None:
    import pickle

    write_bytes_atomic(path, pickle.dumps({"seed": int(seed), "sampler": sampler}))


def _load_sampler(path: Path, seed: int) -> Any:
    """The sampler saved in ``path`` by a search of ``seed`` (None if there is none)."""
    import pickle

    if not path.is_file():
        return None
    try:
        saved = pickle.loads(path.read_bytes())
    except Exception as exc:  # a torn or foreign file: the search cannot go on as it was
        raise ValueError(f"{path}: unreadable ({type(exc).__name__}); delete it to resume "
                         "with a fresh sampler (the trials will then differ)") from None
    if not isinstance(saved, dict) or saved.get("seed") != int(seed):
        return None  # another seed: the study's own check names it
    return saved["sampler"]


def append_trial_rows(path: Path, rows: Sequence[Mapping[str, Any]],
                      fields: Sequence[str] = TRIAL_FIELDS) -> None:  # fmt: skip
    """Add per-packing trial rows to the CSV (same trial and packing: replaced)."""
    append_table_rows(path, rows, fields,
                      lambda r: (str(r["trial"]), str(r.get("packing_fraction") or ""),
                                 str(r["packing"])))  # fmt: skip


def tuned_entries(tune_dir: str | os.PathLike[str]) -> list[tuple[str, Any]]:
    """(policy name, schedule) of the tuned best (``tuned_best``) and of the best trial of each
    other waveform (``tuned_<waveform>``), by mean training return in ``trials.csv``."""
    rows = read_rows(Path(tune_dir) / "trials.csv")
    by: dict[int, list[dict[str, str]]] = {}
    for r in rows:
        by.setdefault(int(r["trial"]), []).append(r)
    n = max((len(v) for v in by.values()), default=0)
    scored = []
    for num, rs in by.items():
        if len(rs) < n:
            continue
        params = {k: float(rs[0][k]) for k in ("u_omega", "u_amplitude", "u_bias", "u_waveform")}
        scored.append((float(np.mean([float(r["return"]) for r in rs])), num, params))
    if not scored:
        raise FileNotFoundError(f"{tune_dir}/trials.csv: no finished trial")
    scored.sort(reverse=True)
    best = trial_schedule(scored[0][2])
    out = [("tuned_best", best)]
    seen = {best.waveform}
    for _, _, params in scored:
        s = trial_schedule(params)
        if s.waveform not in seen:
            out.append((f"tuned_{s.waveform}", s))
            seen.add(s.waveform)
    return out


# ------------------------------------------------------------------------------ evaluate
def leaderboard_entries(tune_dir: str | os.PathLike[str] | None) -> list[tuple[str, str, Any]]:
    """(policy, family, schedule) in evaluation order: the tuned best first (the bar), the
    constant push, the sinusoids, the hand-picked triangles, the other waveforms' best."""
    from undulate_env.schedules import Schedule

    tuned = tuned_entries(tune_dir) if tune_dir is not None else []
    out: list[tuple[str, str, Any]] = [(n, "schedule", s) for n, s in tuned[:1]]
    out.append(("constant_push", "constant", Schedule.constant_push()))
    out += [(f"sinusoid_w{w:g}", "sinusoid", Schedule.paper_sinusoid(w)) for w in SINUSOID_OMEGAS]
    for a, w in ((30.0, 300.0), (45.0, 300.0)):
        s = Schedule(omega=w, amplitude=math.radians(a), waveform="triangle")
        out.append((f"triangle_w{w:g}_A{a:g}", "schedule", s))
    out += [(n, "schedule", s) for n, s in tuned[1:]]
    return out


def _same_schedule(row: Mapping[str, Any] | None, sched: Any) -> bool:
    if row is None:
        return False
    try:
        return (row["waveform"] == sched.waveform
                and math.isclose(float(row["omega"]), sched.omega, rel_tol=1e-9, abs_tol=1e-12)
                and math.isclose(float(row["amplitude_deg"]), math.degrees(sched.amplitude),
                                 rel_tol=1e-9, abs_tol=1e-9)
                and math.isclose(float(row["bias_deg"]), math.degrees(sched.bias),
                                 rel_tol=1e-9, abs_tol=1e-9))  # fmt: skip
    except (KeyError, TypeError, ValueError):
        return False


def evaluate(
    csv_path: str | os.PathLike[str], tune_dir: str | os.PathLike[str] | None, *,
    packings: Sequence[int] = HELD_OUT, verbose: bool = True,
    env_kwargs: Mapping[str, Any] | None = None,
) -> None:  # fmt: skip
    """Every entry of :func:`leaderboard_entries` on ``packings``; skips complete entries
    (``env_kwargs``, tests only, go to ``gym.make_vec``; the leaderboard uses the defaults)."""
    n_train = int((env_kwargs or {}).get("n_packings", HELD_OUT[0]))
    check_held_out(packings, n_train, "the task's training packings")
    have = {_key(r): r for r in read_rows(csv_path)}
    for policy, family, sched in leaderboard_entries(tune_dir):
        # a row counts if it is of this schedule (a longer search may change the tuned best)
        todo = [p for p in packings
                if not _same_schedule(have.get((policy, "", str(p))), sched)]  # fmt: skip
        if not todo:
            continue
        t0 = time.perf_counter()
        summaries = run_schedules([sched] * len(todo), todo, env_kwargs)
        append_rows(csv_path, [episode_row(policy, family, sched, s) for s in summaries])
        if verbose:
            m = np.mean([s["return"] for s in summaries])
            print(f"{policy}: mean return {m:.4f} on {len(todo)} packings "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)  # fmt: skip


# ------------------------------------------------------------------------------ learned
def model_actions(model_path: str | os.PathLike[str]):
    """``(actions, env_kwargs, cfg)`` of a trained model (``undulate train``'s directory or
    zip): the deterministic policy on a batch of observations (normalised by the training's
    VecNormalize statistics; the remaining time appended, at step k of the batch's episodes,
    for a model trained with ``time_feature``), and the env keywords it was trained with (its
    action mode)."""
    from .evaluate import load_model
    from .time_feature import time_feature
    from .train import task_kwargs, time_feature_steps

    model, cfg, vecnorm = load_model(model_path)
    if cfg.get("env_id") != ENV_ID:
        raise ValueError(f"{model_path}: trained on {cfg.get('env_id')!r}; the leaderboard is "
                         f"{ENV_ID}")  # fmt: skip
    if int(cfg.get("frame_stack", 1) or 1) != 1:
        raise ValueError(f"{model_path}: frame_stack > 1 is not supported by the leaderboard")
    kw = task_kwargs(cfg)
    for key in ("n_packings", "render_mode", "width", "height"):  # the leaderboard's own
        kw.pop(key, None)
    limit = time_feature_steps(cfg)

    def actions(task, k: int, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float32)
        if limit is not None:  # every env of the batch is at step k of its episode
            o = np.concatenate((o, np.full((len(o), 1), time_feature(k, limit, o.dtype))), axis=1)
        if vecnorm is not None:
            o = vecnorm.normalize_obs(o)
        # one env at a time: a batched matrix product may round differently with the batch's
        # size, and the medium amplifies a last-bit change of an action (docs/leaderboard.md),
        # so a packing's episode must not depend on which packings are evaluated with it
        rows = [model.predict(o[e : e + 1], deterministic=True)[0][0] for e in range(len(o))]
        return np.asarray(rows, dtype=np.float32)

    return actions, kw, cfg


def check_held_out(packings: Sequence[int], n_train: int, whose: str) -> None:
    """ValueError unless every packing is held out (>= ``n_train``: packings 0 .. n_train - 1
    are ``whose``), so that a score on the leaderboard is never one on a training packing."""
    seen = [int(p) for p in packings if int(p) < n_train]
    if seen:
        raise ValueError(
            f"--packings: got {seen[0]}; packings 0-{n_train - 1} are {whose}, the leaderboard "
            f"scores held-out packings only (>= {n_train})"
        )


def _training_packings(cfg: Mapping[str, Any]) -> int:
    """How many packings a trained model's config trained on (0 .. n - 1)."""
    import dataclasses

    from undulate_env.task import TaskSpec

    from .train import task_kwargs

    default = next(f.default for f in dataclasses.fields(TaskSpec) if f.name == "n_packings")
    return int(task_kwargs(cfg).get("n_packings", default))


def evaluate_model(
    csv_path: str | os.PathLike[str], model_path: str | os.PathLike[str], policy: str, *,
    packings: Sequence[int] = HELD_OUT, env_kwargs: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:  # fmt: skip
    """A trained model's deterministic episodes on ``packings``, as leaderboard rows of family
    ``learned`` (``train_seed`` = the training seed), added to the CSV; returns the rows."""
    actions, kw, cfg = model_actions(model_path)
    check_held_out(packings, _training_packings(cfg), f"{model_path}'s training packings")
    summaries = run_episodes(actions, packings, {**kw, **(env_kwargs or {})})
    rows = [episode_row(policy, "learned", None, s, train_seed=int(cfg.get("seed", 0)))
            for s in summaries]  # fmt: skip
    append_rows(csv_path, rows)
    return rows


# ------------------------------------------------------------------------------ CLI
def build_parser() -> argparse.ArgumentParser:
    from dem_core.support.schema import MAX_SEED

    from ..common.cli_args import OneLineParser, integer

    p = OneLineParser(prog="python -m agents.rl.leaderboard", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("tune", help="CMA-ES search of the schedule family")
    t.add_argument("--out", required=True)
    t.add_argument("--trials", type=integer(1), default=24)
    t.add_argument("--packings", type=integer(0), nargs="+", default=list(TRAIN_PACKINGS))
    t.add_argument("--workers", type=integer(0), default=1)
    t.add_argument("--scheduler", default=None, help="address of a Dask scheduler")
    t.add_argument("--seed", type=integer(0, MAX_SEED), default=0)
    e = sub.add_parser("evaluate", help="the leaderboard's episodes on held-out packings")
    e.add_argument("--tune", default=None, help="a tune --out directory")
    e.add_argument("--csv", required=True)
    e.add_argument("--packings", type=integer(0), nargs="+", default=list(HELD_OUT))
    m = sub.add_parser("learned", help="a trained model's episodes on held-out packings")
    m.add_argument("--model", required=True, help="an `undulate train` directory or model zip")
    m.add_argument("--name", required=True, help="the policy's name on the leaderboard")
    m.add_argument("--csv", required=True)
    m.add_argument("--packings", type=integer(0), nargs="+", default=list(HELD_OUT))
    r = sub.add_parser("report", help="docs/leaderboard.md from the episodes CSV")
    r.add_argument("--csv", required=True)
    r.add_argument("--out", required=True)
    r.add_argument("--tune", default=None)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    from ..common.cli_args import run_with_one_line_errors
    from ..common.outputs import ReplaceError

    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    prog = f"python -m agents.rl.leaderboard {args.command}"
    return run_with_one_line_errors(prog, lambda: _run(args), (ReplaceError, ValueError))


def _run(args: argparse.Namespace) -> int:
    if args.command == "tune":
        best = tune(args.out, trials=args.trials, packings=args.packings, workers=args.workers,
                    scheduler=args.scheduler, seed=args.seed)  # fmt: skip
        print(f"best trial {best['number']}: mean return {best['value']:.4f} {best['schedule']}")
    elif args.command == "evaluate":
        evaluate(args.csv, args.tune, packings=args.packings)
    elif args.command == "learned":
        rows = evaluate_model(args.csv, args.model, args.name, packings=args.packings)
        print(f"{args.name}: mean return {np.mean([r['return'] for r in rows]):.4f} on "
              f"{len(rows)} packings")  # fmt: skip
    else:
        from .leaderboard_report import write_report

        write_report(args.csv, args.out, tune_dir=args.tune)
    return 0


if __name__ == "__main__":
    sys.exit(main())
