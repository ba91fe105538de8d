"""Prepare (and cache) a packing for every packing fraction of a preset, timing each.

    python benchmarks/packings.py [--preset paper] [--seed 0]

Prints one Markdown row per packing fraction (preparation time, bodies, largest overlap, relaxation
steps, whether the relaxation met its kinetic-energy target) and, last, one JSON object.
"""

from __future__ import annotations

import argparse
import json
import time

from dem_core import load_config
from dem_core.preparation.cache import cache_path, cached_packing, packing_quality


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--preset", default="paper")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    cfg = load_config(args.preset)
    rows = []
    print(
        "| phi | bodies | prepared in (s) | cache hit (s) | max overlap (% of d_small) "
        "| relax steps | relaxed |"
    )
    print("|---|---|---|---|---|---|---|")
    for phi in sorted(cfg.packings):
        t0 = time.perf_counter()
        sim = cached_packing(cfg, phi, args.seed)
        cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        cached_packing(cfg, phi, args.seed)
        hit = time.perf_counter() - t0
        q = packing_quality(sim, cfg)
        meta = sim.system.metadata
        row = {
            "packing_fraction": phi,
            "n_bodies": sim.system.n,
            "prepare_s": cold,
            "cache_hit_s": hit,
            "max_overlap_fraction": q["max_overlap_fraction"],
            "relax_steps_used": meta.get("relax_steps_used"),
            "relaxed": meta.get("relaxed"),
            "file": str(cache_path(cfg, phi, args.seed)),
        }
        rows.append(row)
        print(
            f"| {phi} | {row['n_bodies']} | {cold:.1f} | {hit:.3f} | "
            f"{100 * row['max_overlap_fraction']:.2f} | {row['relax_steps_used']} | "
            f"{row['relaxed']} |",
            flush=True,
        )
    print(json.dumps({"preset": cfg.name, "seed": args.seed, "packings": rows}))


if __name__ == "__main__":
    main()
