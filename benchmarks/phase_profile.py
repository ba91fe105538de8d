"""Where a step's time goes: each phase of the kernel timed on its own, and the env's own work.

    python benchmarks/phase_profile.py [--rounds 5] [--steps 2000] [--envs 8 16] [--json FILE]

Systems: ``small`` (the state of ``GranularIntruder-v1`` at its defaults after 20 env steps of
its tuned-best-free random actions: the small preset, 489 bodies) and ``paper`` (the cached paper
packing at phi = 0.807, 8416 bodies, the paper's drive F0 = 0.8 N, omega = 100 rad/s, after
``--warmup`` steps). One thread, one strip. For each, the ns per particle-step of

- ``step``: the whole kernel (:func:`dem_core.engine.integrator.advance`), every phase;
- ``pair_contacts`` and ``wall_contacts``: the force loops alone, repeated on a frozen state (the
  forces are recomputed from the same positions; only the springs' elongations move);
- ``forces``: :func:`~dem_core.engine.forces.strip_forces` (zeroing, pairs, walls);
- ``update``: :func:`~dem_core.engine.integrator.strip_update` alone (partner shares, drive,
  basal friction, integration, ledger, guards), on a copy of the state that it moves under the
  last forces;
- ``rebuild``: the neighbour list and its tables (:func:`rebuild_neighbour_list`,
  :func:`list_tables`) per rebuild, times the rebuilds per step seen in ``step``;
- ``other``: ``step`` minus the phases above (the drive's trigonometry, the step's sums and
  the driven body's log).

Then the env: the wall time of ``env.step`` and of the kernel call inside it (timed within each
step; no episode ends within a window), for the single env and
``gym.make_vec(..., num_envs=N)`` (all threads), so the env's own work (observation kernels,
reward, info, Python) is visible. Each figure is the median of ``--rounds`` interleaved rounds,
with [min, max]. Run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import gymnasium as gym  # noqa: E402
import numba  # noqa: E402
import numpy as np  # noqa: E402

import dem_core  # noqa: E402
import undulate_env  # noqa: E402, F401  (registration)
from dem_core.engine import forces as fo  # noqa: E402
from dem_core.engine import integrator as ig  # noqa: E402
from dem_core.engine import layout  # noqa: E402
from dem_core.engine.kernel import BodyArrays, StateArrays  # noqa: E402
from dem_core.engine.kernel import advance_batch as kernel_advance_batch  # noqa: E402
from dem_core.support.jit import njit  # noqa: E402
from undulate_env import vector  # noqa: E402


@njit
def _loop_pairs(state, bodies, work, dt, n):
    b1 = np.uint64(state.x.shape[0])
    for s in range(n):
        fo.pair_contacts(np.uint64(0), b1, state, bodies, work, dt, s, work.err_i, work.err_f)


@njit
def _loop_walls(state, bodies, params, work, n):
    for s in range(n):
        fo.wall_contacts(0, work.n_near[0], state, bodies, params, work, s, work.err_i, work.err_f)


@njit
def _loop_forces(state, bodies, params, work, n):
    bounds = fo.strip_bounds(state.x.shape[0], 1)
    near_bounds = np.zeros(2, dtype=np.int64)
    fo.list_tables(state, bodies, params, work, bounds, near_bounds)
    for s in range(n):
        fo.strip_forces(0, bounds, near_bounds, state, bodies, params, work, s)


@njit
def _loop_update(state, bodies, params, work, n):
    bounds = fo.strip_bounds(state.x.shape[0], 1)
    for s in range(n):
        ig.strip_update(0, bounds, state, bodies, params, work, 0.5, 0.1, s)


@njit
def _loop_rebuild(state, bodies, params, work, n):
    bounds = fo.strip_bounds(state.x.shape[0], 1)
    near_bounds = np.zeros(2, dtype=np.int64)
    for _ in range(n):
        fo.rebuild_neighbour_list(state, bodies, params, work)
        fo.list_tables(state, bodies, params, work, bounds, near_bounds)


def small_system() -> dem_core.Simulation:
    env = gym.make("GranularIntruder-v1")
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(20):
        env.step(env.action_space.sample())
    sim = env.unwrapped.sim.copy()
    env.close()
    return sim


def paper_system(warmup: int) -> dem_core.Simulation:
    from dem_core.preparation.cache import cached_packing

    sim = cached_packing(dem_core.load_config("paper"), 0.807, 0)
    sim.set_drive(F0=0.8, omega=100.0, phase=0.0)
    sim.run(warmup)
    return sim


def kernel_phases(base: dem_core.Simulation, steps: int) -> dict[str, float]:
    """One round: ns per particle-step of each phase (rebuild amortised per step)."""
    n = base.system.n
    scale = 1e9 / (n * steps)
    out: dict[str, float] = {}

    sim = base.copy()
    r0 = int(sim.workspace.stats[layout.N_REBUILDS])
    t0 = time.perf_counter()
    sim.run(steps)
    out["step"] = (time.perf_counter() - t0) * scale
    rebuilds_per_step = (int(sim.workspace.stats[layout.N_REBUILDS]) - r0) / steps

    def bundles(s):
        return StateArrays.of(s.state), BodyArrays.of(s.system.bodies), s.parameters(), s.workspace

    for name, loop in (("pair_contacts", "pairs"), ("wall_contacts", "walls"),
                       ("forces", "forces"), ("update", "update")):  # fmt: skip
        sim = base.copy()
        st, bo, pa, wo = bundles(sim)
        t0 = time.perf_counter()
        if loop == "pairs":
            _loop_pairs(st, bo, wo, pa.dt, steps)
        elif loop == "walls":
            _loop_walls(st, bo, pa, wo, steps)
        elif loop == "forces":
            _loop_forces(st, bo, pa, wo, steps)
        else:
            _loop_update(st, bo, pa, wo, steps)
        out[name] = (time.perf_counter() - t0) * scale
    sim = base.copy()
    st, bo, pa, wo = bundles(sim)
    n_rebuild = max(4, steps // 100)
    t0 = time.perf_counter()
    _loop_rebuild(st, bo, pa, wo, n_rebuild)
    per_rebuild_s = (time.perf_counter() - t0) / n_rebuild
    out["rebuild"] = per_rebuild_s * rebuilds_per_step * 1e9 / n
    out["other"] = out["step"] - out["forces"] - out["update"] - out["rebuild"]
    out["rebuild_ms"] = per_rebuild_s * 1e3
    out["steps_per_rebuild"] = 1.0 / rebuilds_per_step if rebuilds_per_step else float("inf")
    return out


def env_round(num_envs: int | None, env_steps: int) -> dict[str, float]:
    """ms per env step of the whole ``step`` and of the kernel call inside it, one round (the
    kernel call is timed inside each step, so the split does not drift with the machine)."""
    kernel = [0.0]

    def timed(call):
        def wrapper(*args, **kwargs):
            t = time.perf_counter()
            out = call(*args, **kwargs)
            kernel[0] += time.perf_counter() - t
            return out

        return wrapper

    if num_envs is None:
        env = gym.make("GranularIntruder-v1")
        env.reset(seed=0)
        env.action_space.seed(0)
        env.step(env.action_space.sample())
        sim = env.unwrapped.sim  # the env steps this object until the next reset
        sim.run = timed(sim.run)
        n_envs = 1
    else:
        env = gym.make_vec("GranularIntruder-v1", num_envs=num_envs)
        env.reset(seed=0)
        env.action_space.seed(0)
        env.step(env.action_space.sample())
        vector.advance_batch = timed(kernel_advance_batch)  # the batched kernel call of a step
        n_envs = num_envs
    kernel[0] = 0.0
    t0 = time.perf_counter()
    try:
        for _ in range(env_steps):
            env.step(env.action_space.sample())
    finally:
        vector.advance_batch = kernel_advance_batch
    total = time.perf_counter() - t0
    env.close()
    return {
        "env_steps_per_s": n_envs * env_steps / total,
        "step_ms": 1e3 * total / env_steps,
        "kernel_ms": 1e3 * kernel[0] / env_steps,
        "env_own_ms": 1e3 * (total - kernel[0]) / env_steps,
        "env_own_share": (total - kernel[0]) / total,
    }


def median_range(values: list[float]) -> list[float]:
    return [statistics.median(values), min(values), max(values)]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--steps", type=int, default=2000, help="DEM steps per kernel window")
    p.add_argument("--warmup", type=int, default=20_000, help="paper system warm-up steps")
    p.add_argument("--env-steps", type=int, default=20)
    p.add_argument("--envs", type=int, nargs="*", default=[8, 16])
    p.add_argument("--systems", nargs="*", default=["small", "paper"])
    p.add_argument("--json", help="also write the result to this file")
    args = p.parse_args()

    numba.set_num_threads(1)
    systems = {"small": small_system, "paper": lambda: paper_system(args.warmup)}
    bases = {name: systems[name]() for name in args.systems}
    for base in bases.values():  # compile every loop first
        kernel_phases(base, 50)
    kernel: dict[str, list[dict]] = {name: [] for name in bases}
    for r in range(args.rounds if bases else 0):
        names = list(bases)
        for name in names[r % len(names) :] + names[: r % len(names)]:
            kernel[name].append(kernel_phases(bases[name], args.steps))
    result: dict = {"load_average": os.getloadavg()[0], "rounds": args.rounds, "kernel": {}}
    for name, rounds in kernel.items():
        result["kernel"][name] = {
            "bodies": bases[name].system.n,
            "listed_pairs_per_body": int(bases[name].state.nbr_start[-1]) / bases[name].system.n,
            **{k: median_range([r[k] for r in rounds]) for k in rounds[0]},
        }

    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    variants: list[int | None] = [None, *args.envs]
    for v in variants:  # compile and warm
        env_round(v, 2)
    env: dict[str, list[dict]] = {str(v): [] for v in variants}
    for r in range(args.rounds):
        for v in variants[r % len(variants) :] + variants[: r % len(variants)]:
            env[str(v)].append(env_round(v, args.env_steps))
    result["env"] = {
        ("single" if k == "None" else f"vec{k}"): {
            m: median_range([r[m] for r in rounds]) for m in rounds[0]
        }
        for k, rounds in env.items()
    }
    result["load_average_end"] = os.getloadavg()[0]
    line = json.dumps(result)
    print(line)
    if args.json:
        Path(args.json).write_text(line + "\n")


if __name__ == "__main__":
    main()
