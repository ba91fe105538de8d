"""``undulate evaluate MODEL``: a trained model vs the sinusoid baselines, held-out packings.

    undulate evaluate runs/ppo/small_angle [--n-seeds 4] [--omegas 10 30 100 300 1000]
                      [--max-episode-steps N] [--out DIR] [--save-episodes] [--gif]

MODEL is a training directory (``model.zip``, ``config.yaml``, ``vecnormalize.pkl``) or a model
zip next to them. The evaluation packings are held out: training uses packings 0 .. n_packings-1
(the env's ``seed % n_packings``), so evaluation builds the env with ``n_packings`` large enough
and resets it with seeds ``n_packings, n_packings + 1, ...`` (by default), which the env maps to
packing numbers never seen in training (built and cached on first use).

On every seed the model (PPO, SAC or TQC: its training config's ``algorithm``) is replayed
deterministically (observations normalised with the saved statistics, with the remaining time
appended when it was trained with ``time_feature``), then each sinusoid
F = |F0 cos wt| i + F0 sin wt j of the omega grid, run in the env's ``"frequency"`` mode at
constant omega, which integrates the phase exactly (the paper's Eq. 3, not a piecewise-constant
approximation), and the constant push F = F0 i (omega = 0, ``"angle"`` mode), the simplest
schedule of all. Episodes have the training config's length unless
``--max-episode-steps`` is given.

Written (atomically) to ``--out`` (default ``MODEL_DIR/eval``): ``episodes.csv`` (one row per
policy and seed), ``summary.csv`` and ``summary.md`` (per policy over the seeds: the episode
return, the sum of the env's rewards, as mean with a 95% Student t interval, mean velocity,
progress per energy, transit time, outcomes). Policies are ranked by return, the leaderboard's
criterion (docs/leaderboard.md); the best baseline is the one with the highest mean return, and
PPO beats it when the paired per-seed difference of returns has a 95% t interval above zero.
``--save-episodes`` writes each PPO episode as HDF5
(:class:`dem_core.storage.trajectory.TrajectoryWriter` plus the per-step actions and rewards);
``--gif`` renders the first PPO episode to a GIF (matplotlib + pillow; skipped if unavailable).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import math
import os
import pickle
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dem_core.measurement.jam import EPISODE_OUTCOMES, JAMMED, REACHED, TIME_CAP
from dem_core.support.files import write_text_atomic

from .checkpoints import checkpoint_steps, checkpoint_vecnormalize
from .train import CONFIG_FILE, MODEL_FILE, VECNORM_FILE, task_kwargs, time_feature_steps

DEFAULT_OMEGAS = (10.0, 30.0, 100.0, 300.0, 1000.0)
EPISODE_FIELDS = (
    "policy", "omega", "seed", "packing", "outcome", "return", "mean_velocity",
    "progress_per_energy",
    "transit_time", "net_progress", "total_dissipated_energy", "elapsed_steps",
)  # fmt: skip
SUMMARY_FIELDS = (
    "policy", "omega", "n", "return", "return_ci", "mean_velocity", "mean_velocity_std",
    "progress_per_energy",
    "progress_per_energy_std", "transit_time", "net_progress", "total_dissipated_energy",
    *EPISODE_OUTCOMES,  # episode counts per outcome (dem_core.measurement.jam)
)  # fmt: skip


# ------------------------------------------------------------------------------ loading
def resolve_model(path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """(model zip, its directory) from a training directory or a zip path."""
    p = Path(path)
    if p.is_dir():
        return p / MODEL_FILE, p
    if p.suffix != ".zip" and p.with_suffix(".zip").exists():
        p = p.with_suffix(".zip")
    return p, p.parent


def load_model(path: str | os.PathLike[str]):
    """(model, training config, VecNormalize or None) of a training directory or zip, the model
    loaded by the config's algorithm; a checkpoint (``DIR/checkpoints/ppo_N_steps.zip``) comes
    with the training's config and the checkpoint's own VecNormalize statistics."""
    from .algorithms import load_algorithm

    zip_path, directory = resolve_model(path)
    if not zip_path.exists():
        raise FileNotFoundError(f"{zip_path}: no such model")
    vn_path = directory / VECNORM_FILE
    steps = checkpoint_steps(zip_path)
    if steps is not None and directory.name == "checkpoints":
        vn_path = checkpoint_vecnormalize(zip_path, steps)
        directory = directory.parent
    cfg_path = directory / CONFIG_FILE
    cfg = yaml.safe_load(cfg_path.read_text()) if cfg_path.exists() else {}
    vecnorm = None
    if vn_path.exists():
        with open(vn_path, "rb") as f, _saved_with_numpy_2(vn_path):
            vecnorm = pickle.load(f)  # what VecNormalize.load does, without a venv
        vecnorm.training = False
        vecnorm.norm_reward = False
    with _saved_with_numpy_2(zip_path):
        model = load_algorithm(zip_path, cfg)
    return model, cfg, vecnorm


@contextlib.contextmanager
def _saved_with_numpy_2(path: Path):
    """A clear error for a model pickled under NumPy 2 and read under NumPy 1 (which has no
    ``numpy._core``: NumPy 2 reads NumPy 1's pickles, not the other way round)."""
    try:
        yield
    except ModuleNotFoundError as e:
        if not (e.name or "").startswith("numpy._core"):
            raise
        raise RuntimeError(
            f"{path}: saved with NumPy 2, which NumPy {np.__version__} cannot read; install "
            f"numpy>=2 (pip install 'numpy>=2') to load this model") from e  # fmt: skip


# ------------------------------------------------------------------------------ episodes
def held_out_seeds(env_kwargs: Mapping[str, Any], n: int, start: int | None = None) -> list[int]:
    """``n`` seeds from ``start`` (default: the training ``n_packings``), disjoint from training."""
    first = int(env_kwargs.get("n_packings", 8)) if start is None else int(start)
    return list(range(first, first + int(n)))


def make_eval_env(env_kwargs: Mapping[str, Any], seeds: Sequence[int],
                  env_id: str | None = None, **overrides: Any):  # fmt: skip
    """A single env of ``env_id``'s class (default GranularIntruderEnv) whose ``n_packings``
    covers ``seeds`` (seed = packing; on the unknown-medium and unknown-force tasks the seed also
    draws the medium, the same for every policy replayed on it)."""
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    from undulate_env.granular_intruder import GranularIntruderEnv

    cls = GranularIntruderEnv if env_id is None else load_env_creator(gym.spec(env_id).entry_point)
    kw = {**env_kwargs, **overrides}
    kw["n_packings"] = max(int(kw.get("n_packings", 8)), max(seeds) + 1)
    return cls(**kw)


def run_episode(
    env, act, seed: int, *, trajectory: str | os.PathLike[str] | None = None, frames=None
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """One episode from ``env.reset(seed=seed)`` with ``act(obs, info) -> action``.

    Returns the episode summary and per-step series (action, reward, x, time, dissipated energy).
    With ``trajectory`` the intruder and ledger are recorded every control interval and the full
    state every 10 (:class:`dem_core.storage.trajectory.TrajectoryWriter`); ``frames`` (a list)
    collects rgb_array renders.
    """
    from contextlib import nullcontext

    from dem_core.storage.trajectory import TrajectoryWriter

    obs, info = env.reset(seed=int(seed))
    sim = env.unwrapped.sim
    fs = env.unwrapped.task.frame_skip
    series: dict[str, list[float]] = {k: [] for k in ("time", "x", "action", "reward", "w_diss")}
    ctx = (
        TrajectoryWriter(
            trajectory,
            sim,
            intruder_every=fs,
            frames_every=10 * fs,
            attrs={"packing_seed": int(seed)},
        )  # fmt: skip
        if trajectory is not None
        else nullcontext()
    )
    with ctx as tw:
        if frames is not None:
            frames.append(env.render())
        while True:
            action = np.asarray(act(obs, info), dtype=np.float32).reshape(env.action_space.shape)
            obs, reward, terminated, truncated, info = env.step(action)
            if tw is not None:
                tw.record(sim)
            if frames is not None:
                frames.append(env.render())
            series["time"].append(info["time"])
            series["x"].append(info["x_position"])
            series["action"].append(float(action[0]))
            series["reward"].append(float(reward))
            series["w_diss"].append(info["dissipated_energy"])
            if terminated or truncated:
                break
    summary = info.get("episode_summary") or env.unwrapped.episode_summary()
    return summary, {k: np.asarray(v) for k, v in series.items()}


def ppo_actor(model, vecnorm, n_stack: int = 1):
    """The deterministic policy on one env's observations; with ``n_stack`` > 1 the last
    ``n_stack`` observations are stacked as SB3's VecFrameStack does (zeros before the first
    observation of an episode, newest last), for a model trained with ``frame_stack``."""
    n_stack = int(n_stack)
    stack: list[np.ndarray] = []

    def act(obs, info):
        o = np.asarray(obs, dtype=np.float32)
        if n_stack > 1:
            if int(info.get("elapsed_steps", 0)) == 0 or not stack:
                stack[:] = [np.zeros_like(o)] * n_stack
            stack[:] = [*stack[1:], o]
            o = np.concatenate(stack)
        o = o[None]
        if vecnorm is not None:
            o = vecnorm.normalize_obs(o)
        action, _ = model.predict(o, deterministic=True)
        return action[0]

    return act


def constant_actor(env):
    """The constant push F = F0 i (omega = 0), in the env's ``"angle"`` mode."""
    from ..sweeps.policies import ConstantAnglePolicy

    policy = ConstantAnglePolicy(env.unwrapped.task.F0, angle=0.0)
    return lambda obs, info: policy.act(env, info)


def sinusoid_actor(env, omega: float):
    from ..sweeps.policies import SinusoidPolicy

    policy = SinusoidPolicy(float(omega), env.unwrapped.task.F0)
    return lambda obs, info: policy.act(env, info)


# ------------------------------------------------------------------------------ tables
def _row(policy: str, omega: float | None, seed: int, summary: Mapping[str, Any],
         series: Mapping[str, np.ndarray]) -> dict[str, Any]:  # fmt: skip
    return {
        "policy": policy,
        "omega": omega,
        "seed": int(seed),
        "packing": int(seed),
        **{k: summary[k] for k in EPISODE_FIELDS if k in summary},
        "return": float(np.sum(series["reward"])),
    }


def t_interval(values: Sequence[float]) -> tuple[float, float]:
    """(mean, 95% half-width) with the Student t quantile of ``scipy.stats`` (nan if n < 2)."""
    from scipy import stats

    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return (float(v.mean()) if v.size else float("nan")), float("nan")
    half = float(stats.t.ppf(0.975, v.size - 1)) * float(v.std(ddof=1)) / math.sqrt(v.size)
    return float(v.mean()), half


def summarise(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Mean (and std) over seeds per (policy, omega), in the order first seen."""
    groups: dict[tuple[str, float | None], list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["policy"], r["omega"]), []).append(r)
    out = []
    for (policy, omega), rs in groups.items():

        def col(k, rs=rs):
            return np.array([float(r[k]) for r in rs])

        ret, ret_ci = t_interval(col("return"))
        out.append({
            "policy": policy, "omega": omega, "n": len(rs),
            "return": ret, "return_ci": ret_ci,
            "mean_velocity": col("mean_velocity").mean(),
            "mean_velocity_std": col("mean_velocity").std(),
            "progress_per_energy": col("progress_per_energy").mean(),
            "progress_per_energy_std": col("progress_per_energy").std(),
            "transit_time": col("transit_time").mean(),
            "net_progress": col("net_progress").mean(),
            "total_dissipated_energy": col("total_dissipated_energy").mean(),
            **{o: sum(r["outcome"] == o for r in rs) for o in EPISODE_OUTCOMES},
        })  # fmt: skip
    return out


def _paired(rows: Sequence[Mapping[str, Any]], a: tuple, b: tuple) -> dict[str, Any]:
    """Mean and 95% t half-width of return(a) - return(b) over the seeds both have."""
    ra = {r["seed"]: float(r["return"]) for r in rows if (r["policy"], r["omega"]) == a}
    rb = {r["seed"]: float(r["return"]) for r in rows if (r["policy"], r["omega"]) == b}
    common = sorted(set(ra) & set(rb))
    mean, half = t_interval([ra[s] - rb[s] for s in common])
    better = bool(len(common) >= 2 and math.isfinite(half) and mean - half > 0)
    return {"diff": mean, "ci": half, "n": len(common), "better": better}


def verdict(summary: Sequence[Mapping[str, Any]],
            rows: Sequence[Mapping[str, Any]] = ()) -> dict[str, Any]:  # fmt: skip
    """The best sinusoid and the best baseline (sinusoid or constant push) by mean return, and
    whether PPO beats them: a paired per-seed difference of returns whose 95% t interval is
    above zero (``rows``: the episodes, for the pairing)."""
    sins = [r for r in summary if r["policy"] == "sinusoid"]
    bases = [r for r in summary if r["policy"] in ("sinusoid", "constant")]
    ppo = next((r for r in summary if r["policy"] == "ppo"), None)
    best = max(sins, key=lambda r: r["return"]) if sins else None
    base = max(bases, key=lambda r: r["return"]) if bases else None
    out: dict[str, Any] = {
        "best_sinusoid_omega": None if best is None else best["omega"],
        "best_baseline": None if base is None else (base["policy"], base["omega"]),
    }
    if base is not None and ppo is not None and rows:
        d = _paired(rows, ("ppo", None), (base["policy"], base["omega"]))
        out.update(ppo_minus_best=d["diff"], ppo_minus_best_ci=d["ci"], ppo_better=d["better"])
    push = next((r for r in summary if r["policy"] == "constant"), None)
    if push is not None and ppo is not None and rows:
        d = _paired(rows, ("ppo", None), ("constant", push["omega"]))
        out["ppo_better_than_constant"] = d["better"]
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return f"{v:.4g}"
    return str(v)


def markdown_table(summary: Sequence[Mapping[str, Any]], meta: Mapping[str, Any],
                   rows: Sequence[Mapping[str, Any]] = ()) -> str:  # fmt: skip
    best = verdict(summary, rows)
    head = (
        "| rank | policy | omega (rad/s) | n | return ± 95% CI | mean velocity (mm/s) | "
        "progress per energy | transit time (s) | net progress (mm) | E_diss (mJ) | "
        "reached / jammed / time cap |"
    )
    lines = [head, "|" + "---|" * 11]
    ranked = sorted(summary, key=lambda r: -r["return"])
    for i, r in enumerate(ranked):
        is_best = r["policy"] == "sinusoid" and r["omega"] == best["best_sinusoid_omega"]
        mark = " **(best sinusoid)**" if is_best else ""
        omega = "-" if r["policy"] == "ppo" else _fmt(r["omega"]) + mark
        ci = "" if not math.isfinite(r["return_ci"]) else f" ± {r['return_ci']:.3g}"
        lines.append(
            f"| {i + 1} | {r['policy']} | {omega} | {r['n']} | {r['return']:.4g}{ci} | "
            f"{1e3 * r['mean_velocity']:.3g} ± {1e3 * r['mean_velocity_std']:.2g} | "
            f"{r['progress_per_energy']:.3g} ± {r['progress_per_energy_std']:.2g} | "
            f"{r['transit_time']:.3g} | {1e3 * r['net_progress']:.3g} | "
            f"{1e3 * r['total_dissipated_energy']:.3g} | "
            f"{r[REACHED]} / {r[JAMMED]} / {r[TIME_CAP]} |"
        )
    lines.append("")
    lines.append(
        f"Held-out packings (seeds) {meta.get('seeds')}, {meta.get('max_episode_steps')} control "
        f"intervals max per episode; model `{meta.get('model')}`. Ranked by mean episode return "
        "(the sum of the env's rewards); ± is the 95% Student t interval over the seeds."
    )
    if best["best_sinusoid_omega"] is not None:
        lines.append(f"Best sinusoid (by return): omega = {best['best_sinusoid_omega']:g}")
    if best.get("best_baseline") is not None:
        lines.append(f"Best baseline (by return): {best['best_baseline'][0]} "
                     f"(omega = {_fmt(best['best_baseline'][1])})")  # fmt: skip
    if "ppo_better" in best:
        ci = best["ppo_minus_best_ci"]
        ci_txt = "n < 2, no interval" if not math.isfinite(ci) else f"± {ci:.3g}"
        lines.append(
            f"PPO - best baseline, paired over seeds: {best['ppo_minus_best']:+.4g} ({ci_txt}); "
            "PPO beats it (interval above zero): "
            + ("**yes**" if best["ppo_better"] else "**no**")
        )
    if "ppo_better_than_constant" in best:
        lines.append(
            "PPO beats the constant push F = F0 i (omega = 0) by the same criterion: "
            + ("**yes**" if best["ppo_better_than_constant"] else "**no**")
        )
    return "\n".join(lines) + "\n"


def _csv_text(rows: Sequence[Mapping[str, Any]], fields: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(fields), extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k) for k in fields})
    return buf.getvalue()


def save_gif(frames: Sequence[np.ndarray], path: Path, fps: int = 25) -> bool:
    """Frames -> GIF via matplotlib's pillow writer; False (and nothing written) if unavailable."""
    try:
        import matplotlib.animation as animation
    except ImportError:
        return False
    from ..common.figures import figure

    frames = [f for f in frames if f is not None]
    if not frames or not animation.writers.is_available("pillow"):
        return False
    h, w = frames[0].shape[:2]
    fig = figure(figsize=(w / 100, h / 100), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.axis("off")
    im = ax.imshow(frames[0])
    anim = animation.FuncAnimation(
        fig, lambda i: (im.set_data(frames[i]), [im])[1], frames=len(frames), blit=False
    )
    anim.save(str(path), writer=animation.PillowWriter(fps=fps))
    return True


# ------------------------------------------------------------------------------ evaluate
def evaluate(
    model_path: str | os.PathLike[str],
    *,
    seeds: Sequence[int] | None = None,
    n_seeds: int = 4,
    omegas: Sequence[float] = DEFAULT_OMEGAS,
    max_episode_steps: int | None = None,
    out: str | os.PathLike[str] | None = None,
    save_episodes: bool = False,
    gif: bool = False,
    constant_push: bool = True,
) -> dict[str, Any]:
    """Replay the model, the sinusoids and (``constant_push``) F = F0 i on held-out seeds.

    Writes and returns the tables; the verdict compares PPO with the best sinusoid.
    """
    model, cfg, vecnorm = load_model(model_path)
    env_kwargs = task_kwargs(cfg)  # the env_id's defaults and episode limit, then the config's
    if seeds is None:
        seeds = held_out_seeds(env_kwargs, n_seeds)
    seeds = [int(s) for s in seeds]
    train_packings = int(env_kwargs.get("n_packings", 8))
    if any(s < train_packings for s in seeds):
        print(
            f"undulate evaluate: warning: seeds below {train_packings} are training packings",
            file=sys.stderr,
        )
    over: dict[str, Any] = {}
    if max_episode_steps is not None:
        over["max_episode_steps"] = int(max_episode_steps)
    steps = over.get("max_episode_steps", env_kwargs.get("max_episode_steps"))
    _, directory = resolve_model(model_path)
    out = Path(out) if out is not None else directory / "eval"
    out.mkdir(parents=True, exist_ok=True)

    render = {"render_mode": "rgb_array", "width": 256, "height": 192} if gif else {}
    env_id = cfg.get("env_id")
    ppo_env = make_eval_env(env_kwargs, seeds, env_id, **over, **render)
    limit = time_feature_steps(cfg)  # the training's episode limit, whatever the replay's
    if limit is not None:
        from .time_feature import wrap_env

        ppo_env = wrap_env(ppo_env, limit)
    sin_env = make_eval_env(env_kwargs, seeds, env_id, **over, action_mode="frequency")
    push_env = make_eval_env(env_kwargs, seeds, env_id, **over, action_mode="angle")
    rows: list[dict[str, Any]] = []
    act = ppo_actor(model, vecnorm, int(cfg.get("frame_stack", 1) or 1))
    for i, s in enumerate(seeds):
        traj = out / f"ppo_seed{s}.h5" if save_episodes else None
        frames = [] if (gif and i == 0) else None
        summary, series = run_episode(ppo_env, act, s, trajectory=traj, frames=frames)
        rows.append(_row("ppo", None, s, summary, series))
        if save_episodes:
            import h5py

            with h5py.File(traj, "a") as f:
                g = f.require_group("agent")
                for k, v in series.items():
                    g.create_dataset(k, data=v)
        if frames is not None and not save_gif(frames, out / f"ppo_seed{s}.gif"):
            print("undulate evaluate: GIF skipped (matplotlib/pillow unavailable)", file=sys.stderr)
    for omega in omegas:
        for s in seeds:
            summary, series = run_episode(sin_env, sinusoid_actor(sin_env, omega), s)
            rows.append(_row("sinusoid", float(omega), s, summary, series))
    if constant_push:
        for s in seeds:
            summary, series = run_episode(push_env, constant_actor(push_env), s)
            rows.append(_row("constant", 0.0, s, summary, series))
    ppo_env.close()
    sin_env.close()
    push_env.close()

    summary = summarise(rows)
    meta = {"seeds": seeds, "max_episode_steps": steps, "model": str(model_path)}
    md = markdown_table(summary, meta, rows)
    write_text_atomic(out / "episodes.csv", _csv_text(rows, EPISODE_FIELDS))
    write_text_atomic(out / "summary.csv", _csv_text(summary, SUMMARY_FIELDS))
    write_text_atomic(out / "summary.md", md)
    return {"rows": rows, "summary": summary, "markdown": md, "out": out,
            **verdict(summary, rows)}  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    from ..common.cli_args import OneLineParser, integer, number

    p = OneLineParser(prog="undulate evaluate", description=__doc__.splitlines()[0])
    p.add_argument("model", help="training directory or model zip")
    p.add_argument(
        "--seeds",
        type=integer(0),
        nargs="+",
        default=None,
        help="evaluation seeds = packing numbers (default: n_packings, +1, ...)",
    )
    p.add_argument("--n-seeds", type=integer(1), default=4,
                   help="number of held-out seeds (default 4)")  # fmt: skip
    p.add_argument(
        "--omegas",
        type=number(0, unit="rad/s"),
        nargs="+",
        default=list(DEFAULT_OMEGAS),
        help="sinusoid omega grid, rad/s",
    )
    p.add_argument("--max-episode-steps", type=integer(1), default=None,
                   help="episode length in control intervals (default: the training's)")
    p.add_argument("--out", default=None, help="output directory (default: MODEL_DIR/eval)")
    p.add_argument("--save-episodes", action="store_true", help="PPO episodes as HDF5")
    p.add_argument("--gif", action="store_true", help="render the first PPO episode to a GIF")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))  # fmt: skip
    try:
        res = evaluate(
            args.model, seeds=args.seeds, n_seeds=args.n_seeds, omegas=args.omegas,
            max_episode_steps=args.max_episode_steps, out=args.out,
            save_episodes=args.save_episodes, gif=args.gif,
        )  # fmt: skip
    except FileNotFoundError as exc:
        print(f"undulate evaluate: {exc}", file=sys.stderr)
        return 2
    print(res["markdown"])
    print(f"tables in {res['out']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
