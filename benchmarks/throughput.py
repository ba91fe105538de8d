"""Throughput of the DEM core: particle-steps per second, compile excluded.

    python benchmarks/throughput.py [--preset small] [--packing-fraction 0.807] [--steps 20000]

Protocol (as in ../shared/notes/peer_engines.md): prepare a relaxed packing, drive the intruder with
the paper's force (F0 = 0.8 N, omega = 100 rad/s), warm up (which also compiles), then time
``--steps`` steps of the driven, contacting state with all physics on (basal friction included).
The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numba


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--preset", default="small")
    p.add_argument("--packing-fraction", type=float, default=None)
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--warmup", type=int, default=20_000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    from dem_core import load_config
    from dem_core.packing import prepare_packing

    cfg = load_config(args.preset)
    t0 = time.perf_counter()
    sim = prepare_packing(cfg, args.packing_fraction, args.seed)
    prep = time.perf_counter() - t0
    sim.set_drive(F0=0.8, omega=100.0, phase=0.0)
    sim.run(args.warmup)
    t0 = time.perf_counter()
    sim.run(args.steps)
    wall = time.perf_counter() - t0
    n = sim.system.n
    contacts = sim.stats().contacts
    result = {
        "preset": cfg.name,
        "n_bodies": n,
        "packing_fraction": sim.system.metadata["packing_fraction"],
        "steps": args.steps,
        "contacts_per_body": 2.0 * contacts / n,
        "threads": numba.get_num_threads(),
        "kernel": "serial",
        "ours_1t": n * args.steps / wall,
        "ns_per_particle_step": 1e9 * wall / (n * args.steps),
        "preparation_s": prep,
        "cpu": os.uname().machine,
    }
    print(
        f"{n} bodies, {args.steps} steps in {wall:.2f} s: {result['ours_1t']:.3g} particle-steps/s"
    )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
