"""Env throughput of GranularIntruder-v0 and render frame times; prints one JSON line.

    PYTHONPATH=. python benchmarks/env_throughput.py [--steps 40] [--vec-steps 4] [--sizes 2 8 32]

- ``single_env_steps_per_s``: ``gym.make("GranularIntruder-v0")`` (small preset, its default
  packing fraction, angle mode, random actions; one env step = 625 DEM steps = 2 ms), JIT
  compilation and the first reset excluded.
- ``batched[N]``: ``gym.make_vec("GranularIntruder-v0", num_envs=N)`` (one parallel Numba call
  steps all N systems), total env steps per second over the N envs.
- ``frame_ms``: ``render_mode="rgb_array"`` at 512 x 512, small preset and paper system, with and
  without force chains (best of ``--frames``). The paper frame uses the cached paper packing when
  present, else the paper's body count (Table III, phi = 0.807) on a jittered lattice, which costs
  the same to draw (``paper_frame_source`` says which).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import gymnasium as gym
import numba
import numpy as np

import undulate_env  # noqa: F401  (registration)
from dem_core import load_config, system_from_config
from dem_core.configuration.system import GRAIN, INTRUDER
from dem_core.engine.simulation import Simulation
from dem_core.preparation.cache import cache_path, cached_packing
from undulate_env.render import render_frame


def single_env(steps: int, seed: int = 0) -> dict:
    env = gym.make("GranularIntruder-v0")
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(3):  # compile and warm up
        env.step(env.action_space.sample())
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    wall = time.perf_counter() - t0
    n = env.unwrapped.sim.system.n
    env.close()
    return {"steps": steps, "wall_s": wall, "env_steps_per_s": steps / wall, "bodies": n}


def batched(num_envs: int, steps: int, seed: int = 0) -> dict:
    envs = gym.make_vec("GranularIntruder-v0", num_envs=num_envs)
    envs.reset(seed=seed)
    envs.action_space.seed(seed)
    envs.step(envs.action_space.sample())  # compile and warm up
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(envs.action_space.sample())
    wall = time.perf_counter() - t0
    envs.close()
    return {
        "num_envs": num_envs,
        "vector_steps": steps,
        "wall_s": wall,
        "env_steps_per_s": num_envs * steps / wall,
    }


def _paper_sim() -> tuple[Simulation, str]:
    cfg = load_config("paper")
    phi = 0.807
    if cache_path(cfg, phi, 0).exists():
        return cached_packing(cfg, phi, 0), "cached packing phi=0.807 seed=0"
    counts = cfg.packings[phi].counts
    radii = [0.5 * cfg.intruder.diameter]
    for name, sp in cfg.grains.species.items():
        radii += [0.5 * sp.diameter] * counts[name]
    radius = np.array(radii)
    kind = np.full(radius.size, GRAIN)
    kind[0] = INTRUDER
    n = radius.size
    side = int(np.ceil(np.sqrt(n)))
    half = 0.5 * cfg.box.length_x - 0.003
    g = np.linspace(-half, half, side)
    gx, gy = np.meshgrid(g, g)
    rng = np.random.default_rng(0)
    x = gx.ravel()[:n] + rng.uniform(-2e-4, 2e-4, n)
    y = gy.ravel()[:n] + rng.uniform(-2e-4, 2e-4, n)
    x[0], y[0] = cfg.intruder.start
    system = system_from_config(cfg, radius, kind)
    sim = Simulation(system, x, y)
    sim.set_drive(F0=cfg.drive.F0, omega=cfg.drive.omega, phase=0.3)
    return sim, f"synthetic lattice with the Table III counts ({n} bodies)"


def frame_ms(sim: Simulation, frames: int, force_chains: bool) -> float:
    render_frame(sim, 512, 512, force_chains=force_chains)  # compile
    best = np.inf
    for _ in range(frames):
        t0 = time.perf_counter()
        render_frame(sim, 512, 512, force_chains=force_chains)
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=40, help="single-env steps timed")
    p.add_argument("--vec-steps", type=int, default=4, help="vector steps timed per size")
    p.add_argument("--sizes", type=int, nargs="+", default=[2, 8, 32])
    p.add_argument("--frames", type=int, default=10)
    args = p.parse_args()

    out: dict = {
        "machine": {
            "cpus": os.cpu_count(),
            "numba_threads": numba.get_num_threads(),
            "python": platform.python_version(),
            "numba": numba.__version__,
        }
    }
    out["single"] = single_env(args.steps)
    out["batched"] = {str(n): batched(n, args.vec_steps) for n in args.sizes}
    small = gym.make("GranularIntruder-v0", render_mode="rgb_array")
    small.reset(seed=0)
    sim_small = small.unwrapped.sim
    paper, source = _paper_sim()
    out["frame_ms"] = {
        "small_512": frame_ms(sim_small, args.frames, False),
        "small_512_force_chains": frame_ms(sim_small, args.frames, True),
        "paper_512": frame_ms(paper, args.frames, False),
        "paper_512_force_chains": frame_ms(paper, args.frames, True),
    }
    out["paper_frame_source"] = source
    out["paper_bodies"] = paper.system.n
    print(json.dumps(out))


if __name__ == "__main__":
    main()
