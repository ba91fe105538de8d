"""How far the intruder moves in the ``small`` preset under the paper's forcing, per phi.

    PYTHONPATH=. python benchmarks/small_mobility.py [--time 0.5] [--seeds 0 1]

For every packing fraction of ``configs/small.yaml``'s table and F0 in (0.8, 1.5) N at
omega = 100 rad/s, runs a cached packing for ``--time`` seconds of physical time and prints one
JSON line per run (dx, dy, path length) and a summary. Used to choose the preset's default
packing fraction (the highest phi at which the intruder still makes clear progress).
"""

from __future__ import annotations

import argparse
import json
import math
import time

from dem_core import load_config
from dem_core.preparation.cache import cached_packing


def measure(phi: float, F0: float, seed: int, t_phys: float, omega: float = 100.0) -> dict:
    sim = cached_packing("small", phi, seed)
    sim.set_drive(F0=F0, omega=omega, phase=0.0)
    x0, y0 = sim.intruder_position
    n_steps = int(round(t_phys / sim.system.dt))
    chunk = 625
    path = 0.0
    px, py = x0, y0
    done = 0
    t0 = time.perf_counter()
    while done < n_steps:
        k = min(chunk, n_steps - done)
        sim.run(k)
        done += k
        x, y = sim.intruder_position
        path += math.hypot(x - px, y - py)
        px, py = x, y
        if x >= sim.system.target_x:
            break
    x, y = sim.intruder_position
    return {
        "phi": phi,
        "F0": F0,
        "omega": omega,
        "seed": seed,
        "t": done * sim.system.dt,
        "dx_mm": 1e3 * (x - x0),
        "dy_mm": 1e3 * (y - y0),
        "path_mm": 1e3 * path,
        "reached": bool(x >= sim.system.target_x),
        "wall_s": time.perf_counter() - t0,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--time", type=float, default=0.5, help="physical time per run, s")
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--F0", type=float, nargs="+", default=[0.8, 1.5])
    p.add_argument("--phi", type=float, nargs="+", default=None)
    args = p.parse_args()
    phis = args.phi or sorted(load_config("small").packings)
    rows = []
    for phi in phis:
        for F0 in args.F0:
            for seed in args.seeds:
                row = measure(phi, F0, seed, args.time)
                rows.append(row)
                print(json.dumps(row), flush=True)
    print(json.dumps({"summary": rows}))


if __name__ == "__main__":
    main()
