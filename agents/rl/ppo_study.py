"""The PPO study: batched held-out evaluation of PPO checkpoints and baselines.

Every policy (a sinusoid of the omega grid, the constant push, a PPO checkpoint, deterministic
or stochastic) is replayed on the same held-out packings, all of them at once: one batched
vector env (:func:`undulate_env.sb3.make_sb3_vec_env`) with one env per packing, so that a
policy's 16 episodes cost one Numba call per control interval. Each finished episode becomes one
row of a CSV (:data:`ROW_FIELDS`: policy, train_seed, checkpoint, packing, omega,
mean_velocity, progress_per_energy, outcome, ...); :func:`evaluate_group` skips a group whose
rows are all present, and every write is atomic (:func:`dem_core.support.files.write_text_atomic`),
so a killed evaluation resumes where it stopped.

    python -m agents.rl.ppo_study baselines --out runs/ppo_study/eval.csv [--basal-rule stop]
    python -m agents.rl.ppo_study checkpoints RUN_DIR --label ppo_frequency --out runs/.../eval.csv

Held-out packings are 8 .. 23 (training uses 0 .. 7, the env's ``n_packings = 8``).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..common.outputs import append_rows as append_table_rows
from ..common.outputs import read_rows

#: The sinusoid grid of the Pareto figure (rad/s; 144 ~ omega_0 of the paper).
OMEGAS = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 144.0, 200.0, 300.0, 500.0, 1000.0)
#: Training packings are 0 .. N_TRAIN-1; held-out ones start at N_TRAIN.
N_TRAIN = 8
HELD_OUT = tuple(range(N_TRAIN, N_TRAIN + 16))
ROW_FIELDS = (
    "policy", "train_seed", "checkpoint", "timesteps", "deterministic", "basal_rule", "F0",
    "packing", "omega", "mean_velocity", "progress_per_energy", "outcome", "net_progress",
    "total_dissipated_energy", "transit_time", "episode_return", "elapsed_steps",
    "spectral_peak_omega", "mean_abs_sin_theta", "mean_drive_omega",
)  # fmt: skip
#: The columns that identify a row (resuming skips rows with these already present).
KEY_FIELDS = ("policy", "train_seed", "checkpoint", "deterministic", "basal_rule", "packing",
              "omega")  # fmt: skip

Actor = Callable[[np.ndarray], np.ndarray]


# ------------------------------------------------------------------------------ CSV
def _key(row: Mapping[str, Any]) -> tuple[str, ...]:
    return tuple(_norm(row.get(k)) for k in KEY_FIELDS)


def _norm(v: Any) -> str:
    if v is None or v == "":
        return ""
    if isinstance(v, bool):
        return str(v)
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return f"{f:.6g}"


def append_rows(path: str | os.PathLike[str], rows: Sequence[Mapping[str, Any]]) -> None:
    """Add ``rows`` to the CSV at ``path`` (rewritten atomically; same key: replaced)."""
    append_table_rows(path, rows, ROW_FIELDS, _key)


def done_keys(path: str | os.PathLike[str]) -> set[tuple[str, ...]]:
    return {_key(r) for r in read_rows(path)}


# ------------------------------------------------------------------------------ rollouts
def spectral_peak(signal: np.ndarray, dt: float) -> float:
    """Angular frequency (rad/s) of the largest non-zero FFT bin of ``signal`` (mean removed)."""
    s = np.asarray(signal, dtype=np.float64)
    if s.size < 4 or not np.any(np.abs(s - s.mean()) > 1e-12):
        return 0.0
    spec = np.abs(np.fft.rfft(s - s.mean())) ** 2
    freqs = 2.0 * math.pi * np.fft.rfftfreq(s.size, dt)
    return float(freqs[1 + int(np.argmax(spec[1:]))])


def make_eval_venv(env_kwargs: Mapping[str, Any], packings: Sequence[int], frame_stack: int = 1,
                   time_limit: int | None = None):  # fmt: skip
    """One SB3 vector env, env i on held-out packing ``packings[i]`` at its first reset; with
    ``time_limit`` T the remaining time 1 - t / T is appended (a model's ``time_feature``)."""
    from undulate_env.sb3 import make_sb3_vec_env

    kw = dict(env_kwargs)
    kw["n_packings"] = max(int(kw.get("n_packings", N_TRAIN)), max(packings) + 1)
    venv = make_sb3_vec_env(num_envs=len(packings), **kw)
    # env i is reset with seed packings[i] (the env maps seed -> packing seed % n_packings)
    venv.seed_each([int(p) for p in packings])
    if time_limit is not None:
        from .time_feature import VecTimeFeature

        venv = VecTimeFeature(venv, time_limit)
    if frame_stack > 1:
        from stable_baselines3.common.vec_env import VecFrameStack

        venv = VecFrameStack(venv, n_stack=int(frame_stack))
    return venv


def rollout(
    env_kwargs: Mapping[str, Any],
    packings: Sequence[int],
    actor: Actor,
    *,
    frame_stack: int = 1,
    record: bool = False,
    time_limit: int | None = None,
) -> tuple[list[dict[str, Any]], dict[str, np.ndarray]]:
    """One episode per packing, all envs stepped together; ``actor(obs) -> actions`` (batch).

    Returns one summary dict per packing (the env's ``episode_summary`` plus the raw return, the
    spectral peak of the force direction sin(theta) = F_y / F0, and the mean omega of the
    drive) and, with ``record``, per-step series of shape (n_packings, steps): action, fx, fy, x, y,
    omega. Series of an env after its episode ended are NaN.
    """
    venv = make_eval_venv(env_kwargs, packings, frame_stack, time_limit)
    n = len(packings)
    obs = venv.reset()
    done = np.zeros(n, dtype=bool)
    ret = np.zeros(n)
    summaries: list[dict[str, Any] | None] = [None] * n
    keys = ("action", "fx", "fy", "x", "y", "omega")
    series: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    fy_hist: list[np.ndarray] = []
    om_hist: list[np.ndarray] = []
    dt = float(venv.get_attr("task")[0].control_interval)
    F0 = float(venv.get_attr("task")[0].F0)
    while not done.all():
        actions = np.asarray(actor(obs), dtype=np.float32).reshape(n, 1)
        obs, rewards, dones, infos = venv.step(actions)
        live = ~done
        ret[live] += rewards[live]
        fy = np.array([float(i.get("drive_fy", 0.0)) for i in infos])
        om = np.array([float(i.get("drive_omega", 0.0)) for i in infos])
        fy_hist.append(np.where(live, fy, np.nan))
        om_hist.append(np.where(live, om, np.nan))
        if record:
            series["action"].append(np.where(live, actions[:, 0], np.nan))
            series["fx"].append(
                np.where(live, [float(i.get("drive_fx", 0.0)) for i in infos], np.nan)
            )
            series["fy"].append(fy_hist[-1])
            for k in ("x", "y"):
                series[k].append(
                    np.where(live, [float(i.get(f"{k}_position", np.nan)) for i in infos], np.nan)
                )
            series["omega"].append(om_hist[-1])
        for e in np.flatnonzero(dones & live):
            summaries[e] = dict(infos[e]["episode_summary"])
            done[e] = True
    venv.close()
    fyh = np.array(fy_hist).T / F0
    omh = np.array(om_hist).T
    out = []
    for e in range(n):
        s = summaries[e]
        valid = ~np.isnan(fyh[e])
        s["episode_return"] = float(ret[e])
        s["spectral_peak_omega"] = spectral_peak(fyh[e][valid], dt)
        s["mean_abs_sin_theta"] = float(np.mean(np.abs(fyh[e][valid])))
        s["mean_drive_omega"] = float(np.mean(omh[e][valid]))
        s["packing"] = int(packings[e])
        out.append(s)
    return out, {k: np.array(v).T for k, v in series.items()} if record else {}


def constant_actor(value: float) -> Actor:
    return lambda obs: np.full((obs.shape[0], 1), value, dtype=np.float32)


def omega_action(omega: float, omega_min: float = 1.0, omega_max: float = 1000.0) -> float:
    """The frequency-mode action a in [-1, 1] of a constant omega (the env's log map)."""
    from undulate_env.schedules import action_of_omega

    return action_of_omega(min(max(float(omega), omega_min), omega_max), omega_min, omega_max)


def ppo_actor(model, vecnorm, deterministic: bool = True, seed: int = 0) -> Actor:
    """``model.predict`` on observations normalised with the saved statistics."""
    import torch

    torch.manual_seed(int(seed))

    def act(obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float32)
        if vecnorm is not None:
            o = vecnorm.normalize_obs(o)
        action, _ = model.predict(o, deterministic=deterministic)
        return action

    return act


# ------------------------------------------------------------------------------ groups
def _rows(summaries, **fields) -> list[dict[str, Any]]:
    rows = []
    for s in summaries:
        rows.append({**fields, **{k: s.get(k) for k in ROW_FIELDS if k in s}, "packing":
                     s["packing"]})  # fmt: skip
    return rows


def evaluate_group(
    csv_path: str | os.PathLike[str],
    fields: Mapping[str, Any],
    env_kwargs: Mapping[str, Any],
    actor_factory: Callable[[], Actor],
    packings: Sequence[int] = HELD_OUT,
    *,
    frame_stack: int = 1,
    record: str | os.PathLike[str] | None = None,
    time_limit: int | None = None,
) -> bool:
    """Evaluate one policy on ``packings`` unless its rows are already in ``csv_path``.

    ``fields`` are the row's identifying columns (policy, train_seed, checkpoint, ...). With
    ``record`` the per-step series are saved there (npz). Returns True if it ran.
    """
    keys = done_keys(csv_path)
    base = {k: fields.get(k) for k in ROW_FIELDS if k in fields}
    missing = [p for p in packings if _key({**base, "packing": p}) not in keys]
    if not missing and (record is None or Path(record).exists()):
        return False
    todo = list(packings) if record is not None else missing
    summaries, series = rollout(env_kwargs, todo, actor_factory(), frame_stack=frame_stack,
                                record=record is not None, time_limit=time_limit)  # fmt: skip
    if record is not None:
        Path(record).parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(record).with_suffix(".tmp.npz")
        np.savez_compressed(tmp, packings=np.array(todo), **series)
        os.replace(tmp, record)
    append_rows(csv_path, _rows(summaries, **base))
    return True


def baseline_env_kwargs(basal_rule: str | None = None, F0: float | None = None,
                        max_episode_steps: int = 250) -> dict[str, Any]:  # fmt: skip
    kw: dict[str, Any] = {"n_packings": N_TRAIN, "max_episode_steps": max_episode_steps,
                          "reward_mode": "lagrangian", "energy_cost_weight": 0.1}  # fmt: skip
    if basal_rule is not None:
        kw["basal_rule"] = basal_rule
    if F0 is not None:
        kw["F0"] = F0
    return kw


def evaluate_baselines(
    csv_path: str | os.PathLike[str],
    *,
    omegas: Sequence[float] = OMEGAS,
    packings: Sequence[int] = HELD_OUT,
    basal_rule: str | None = None,
    F0: float | None = None,
    record_dir: str | os.PathLike[str] | None = None,
    verbose: bool = True,
) -> None:
    """The sinusoid grid (exact, frequency mode at constant omega) and the constant push."""
    import time

    kw = baseline_env_kwargs(basal_rule, F0)
    rule = basal_rule or "coulomb"
    f0 = 0.8 if F0 is None else float(F0)
    rec = Path(record_dir) if record_dir is not None else None
    jobs: list[tuple[str, float, dict[str, Any], float]] = [("constant", 0.0, {
        **kw, "action_mode": "angle"}, 0.0)]  # fmt: skip
    for w in omegas:
        jobs.append(("sinusoid", float(w), {**kw, "action_mode": "frequency", "omega": float(w)},
                     omega_action(w)))  # fmt: skip
    for name, w, ekw, a in jobs:
        t0 = time.perf_counter()
        fields = {"policy": name, "train_seed": "", "checkpoint": "", "timesteps": "",
                  "deterministic": True, "basal_rule": rule, "F0": f0, "omega": w}  # fmt: skip
        record = None
        if rec is not None and (name == "constant" or w in (10.0, 100.0, 144.0, 300.0)):
            record = rec / f"{name}_{w:g}_{rule}.npz"
        ran = evaluate_group(csv_path, fields, ekw, lambda a=a: constant_actor(a), packings,
                             record=record)  # fmt: skip
        if verbose and ran:
            print(f"{name} omega={w:g} rule={rule}: {time.perf_counter() - t0:.1f} s", flush=True)


def checkpoint_list(run_dir: str | os.PathLike[str]) -> list[tuple[int, Path, Path | None]]:
    """(timesteps, model zip, vecnormalize pkl) of ``run_dir/checkpoints`` and of the final
    ``model.zip`` (with ``vecnormalize.pkl``) when no checkpoint has its timesteps."""
    import re

    run = Path(run_dir)
    out = []
    for p in sorted((run / "checkpoints").glob("ppo_*_steps.zip")):
        m = re.match(r"ppo_(\d+)_steps\.zip$", p.name)
        if m is None:
            continue
        t = int(m.group(1))
        vn = run / "checkpoints" / f"ppo_vecnormalize_{t}_steps.pkl"
        out.append((t, p, vn if vn.exists() else None))
    # the final model is always evaluated: a run shorter than checkpoint_freq has no other
    final = run / "model.zip"
    if final.exists():
        t = final_timesteps(final)
        if t not in {c[0] for c in out}:
            vn = run / "vecnormalize.pkl"
            out.append((t, final, vn if vn.exists() else None))
    return sorted(out)


def final_timesteps(zip_path: Path) -> int:
    """``num_timesteps`` saved in an SB3 model zip (its ``data`` JSON)."""
    import json
    import zipfile

    with zipfile.ZipFile(zip_path) as z:
        data = json.loads(z.read("data"))
    return int(data["num_timesteps"])


def load_checkpoint(zip_path: Path, vecnorm_path: Path | None,
                    cfg: Mapping[str, Any] | None = None):  # fmt: skip
    """(model, VecNormalize or None) of a checkpoint, the model loaded by the algorithm of its
    training's config ``cfg`` (PPO without one)."""
    import pickle

    from .algorithms import load_algorithm

    vecnorm = None
    if vecnorm_path is not None:
        with open(vecnorm_path, "rb") as f:
            vecnorm = pickle.load(f)
        vecnorm.training = False
        vecnorm.norm_reward = False
    return load_algorithm(zip_path, cfg or {}), vecnorm


def evaluate_run(
    run_dir: str | os.PathLike[str],
    csv_path: str | os.PathLike[str],
    label: str,
    *,
    packings: Sequence[int] = HELD_OUT,
    checkpoints: Sequence[int] | None = None,
    stochastic: Sequence[int] = (),
    sub_packings: Sequence[int] | None = None,
    record_dir: str | os.PathLike[str] | None = None,
    min_step: int = 0,
    verbose: bool = True,
) -> None:
    """Evaluate the checkpoints of a training run on held-out packings (deterministic policy).

    ``checkpoints``: the timesteps to evaluate on all ``packings`` (default: every one);
    others get ``sub_packings`` if given (else skipped). ``stochastic``: timesteps also replayed
    with the stochastic policy (sampled actions, torch seed 0). The first and last checkpoints'
    episodes are recorded (npz) into ``record_dir``. Checkpoints before ``min_step`` are
    skipped.
    """
    import time

    import yaml

    from .train import time_feature_steps

    run = Path(run_dir)
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    env_kwargs = dict(cfg.get("env_kwargs") or {})
    stack = int(cfg.get("frame_stack", 1) or 1)
    limit = time_feature_steps(cfg)
    seed = int(cfg.get("seed", 0))
    rule = env_kwargs.get("basal_rule") or "coulomb"
    f0 = float(env_kwargs.get("F0", 0.8))
    cks = checkpoint_list(run)
    if not cks:
        raise FileNotFoundError(f"{run}: no checkpoints and no model.zip")
    first, last = cks[0][0], cks[-1][0]
    for t, zp, vn in cks:
        if t < min_step:
            continue
        full = checkpoints is None or t in checkpoints or t in (first, last)
        pk = packings if full else sub_packings
        if not pk:
            continue
        modes = [True] + ([False] if t in stochastic else [])
        for det in modes:
            fields = {"policy": label, "train_seed": seed, "checkpoint": t, "timesteps": t,
                      "deterministic": det, "basal_rule": rule, "F0": f0, "omega": ""}  # fmt: skip
            record = None
            if record_dir is not None and t in (first, last):
                kind = "det" if det else "stoch"
                record = Path(record_dir) / f"{label}_seed{seed}_{t}_{kind}.npz"
            t0 = time.perf_counter()
            ran = evaluate_group(
                csv_path, fields, env_kwargs,
                lambda zp=zp, vn=vn, det=det: ppo_actor(*load_checkpoint(zp, vn, cfg), det),
                pk, frame_stack=stack, record=record, time_limit=limit,
            )  # fmt: skip
            if verbose and ran:
                print(f"{label} seed {seed} step {t} det={det}: {time.perf_counter() - t0:.1f} s",
                      flush=True)  # fmt: skip


def evaluate_transfer(
    run_dirs: Sequence[str | os.PathLike[str]],
    csv_path: str | os.PathLike[str],
    *,
    preset: str = "paper",
    packing_fraction: float = 0.80,
    packings: Sequence[int] = (0,),
    omegas: Sequence[float] = (144.0, 500.0),
    max_episode_steps: int = 250,
    verbose: bool = True,
) -> None:
    """The final policies of ``run_dirs`` (deterministic and stochastic), the constant push and
    the sinusoids ``omegas`` on another preset (default: the paper's 400 x 400 mm box, at the
    small preset's phi = 0.80), to see whether what was learned on the reduced domain carries
    over. Rows go to their own CSV (packing numbers are the other preset's)."""
    import time

    import yaml

    over = {"preset": preset, "packing_fraction": float(packing_fraction),
            "max_episode_steps": int(max_episode_steps)}  # fmt: skip
    kw = {**baseline_env_kwargs(), **over}
    from .train import time_feature_steps

    jobs: list[tuple[dict[str, Any], dict[str, Any], Callable[[], Actor], int, int | None]] = []
    base = {"train_seed": "", "checkpoint": "", "timesteps": "", "deterministic": True,
            "basal_rule": "coulomb", "F0": 0.8}  # fmt: skip
    jobs.append(({**base, "policy": f"constant@{preset}", "omega": 0.0},
                 {**kw, "action_mode": "angle"}, lambda: constant_actor(0.0), 1, None))  # fmt: skip
    for w in omegas:
        jobs.append(({**base, "policy": f"sinusoid@{preset}", "omega": float(w)},
                     {**kw, "action_mode": "frequency", "omega": float(w)},
                     lambda w=w: constant_actor(omega_action(w)), 1, None))  # fmt: skip
    for run in run_dirs:
        run = Path(run)
        cfg = yaml.safe_load((run / "config.yaml").read_text())
        ekw = {**dict(cfg.get("env_kwargs") or {}), **over}
        t, zp, vn = checkpoint_list(run)[-1]
        label = f"ppo_{ekw.get('action_mode', 'angle')}@{preset}"
        for det in (True, False):
            fields = {"policy": label, "train_seed": int(cfg.get("seed", 0)), "checkpoint": t,
                      "timesteps": t, "deterministic": det, "basal_rule": "coulomb", "F0": 0.8,
                      "omega": ""}  # fmt: skip
            jobs.append((fields, ekw, lambda zp=zp, vn=vn, det=det, cfg=cfg: ppo_actor(
                *load_checkpoint(zp, vn, cfg), det), int(cfg.get("frame_stack", 1) or 1),
                time_feature_steps(cfg)))  # fmt: skip
    for fields, ekw, factory, stack, limit in jobs:
        t0 = time.perf_counter()
        ran = evaluate_group(csv_path, fields, ekw, factory, packings, frame_stack=stack,
                             time_limit=limit)  # fmt: skip
        if verbose and ran:
            print(f"{fields['policy']} {fields.get('omega')} det={fields['deterministic']}: "
                  f"{time.perf_counter() - t0:.1f} s", flush=True)  # fmt: skip


# ------------------------------------------------------------------------------ CLI
def main(argv: Sequence[str] | None = None) -> int:
    from dem_core.configuration.config import BASAL_RULES

    from ..common.cli_args import OneLineParser, integer, number

    p = OneLineParser(prog="python -m agents.rl.ppo_study",
                      description=__doc__.split("\n")[0])  # fmt: skip
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=OneLineParser)
    b = sub.add_parser("baselines")
    b.add_argument("--out", required=True)
    b.add_argument("--basal-rule", default=None, choices=BASAL_RULES)
    b.add_argument("--F0", type=number(0.0, lo_open=True, unit="N"), default=None)
    b.add_argument("--n-packings", type=integer(1), default=len(HELD_OUT))
    b.add_argument("--record-dir", default=None)
    c = sub.add_parser("checkpoints")
    c.add_argument("run_dir")
    c.add_argument("--label", required=True)
    c.add_argument("--out", required=True)
    c.add_argument("--n-packings", type=integer(1), default=len(HELD_OUT))
    c.add_argument("--full", type=integer(0), nargs="*", default=None,
                   help="checkpoints (timesteps) on all packings (default: all)")
    c.add_argument("--n-sub", type=integer(0), default=0,
                   help="packings for the other checkpoints")
    c.add_argument("--stochastic", type=integer(0), nargs="*", default=[])
    c.add_argument("--record-dir", default=None)
    c.add_argument("--min-step", type=integer(0), default=0, help="skip earlier checkpoints")
    tr = sub.add_parser("transfer", help="final policies and baselines on another preset")
    tr.add_argument("run_dirs", nargs="+")
    tr.add_argument("--out", required=True)
    tr.add_argument("--preset", default="paper")
    tr.add_argument("--packing-fraction", type=number(0.0, lo_open=True, hi=1.0), default=0.80)
    tr.add_argument("--packings", type=integer(0), nargs="+", default=[0])
    args = p.parse_args(argv)
    from ..common.cli_args import run_with_one_line_errors

    return run_with_one_line_errors(f"python -m agents.rl.ppo_study {args.cmd}", lambda: _run(args))


def _run(args: argparse.Namespace) -> int:
    if args.cmd == "transfer":
        evaluate_transfer(args.run_dirs, args.out, preset=args.preset,
                          packing_fraction=args.packing_fraction, packings=args.packings)
        return 0
    pk = HELD_OUT[: args.n_packings] if args.n_packings <= len(HELD_OUT) else tuple(
        range(N_TRAIN, N_TRAIN + args.n_packings))  # fmt: skip
    if args.cmd == "baselines":
        evaluate_baselines(args.out, packings=pk, basal_rule=args.basal_rule, F0=args.F0,
                           record_dir=args.record_dir)  # fmt: skip
    else:
        evaluate_run(
            args.run_dir, args.out, args.label, packings=pk, checkpoints=args.full,
            stochastic=args.stochastic, sub_packings=pk[: args.n_sub] if args.n_sub else None,
            record_dir=args.record_dir, min_step=args.min_step,
        )  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
