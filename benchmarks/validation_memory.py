"""Resident memory and the validation-adapter cache over 1,000 ``Simulation.run`` calls and
5,000 single-env steps (``tests/test_validation_types.py`` runs the same loops and asserts both
stay flat).

    NUMBA_NUM_THREADS=1 python benchmarks/validation_memory.py [--cache-dir DIR]

Each loop is warmed first (first-call allocations are not growth), then the resident set size
(``VmRSS``, Linux) and the number of cached pydantic adapters are read before and after it. A
call that built a new validation type per call grew both (5000 per-step adapters took about
45 MB); flat means the adapters come from the cache. Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def rss_mb() -> float | None:
    """The resident set size of this process in MB (Linux), or None where /proc is missing."""
    status = Path("/proc/self/status")
    if not status.exists():
        return None
    for line in status.read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return None


def adapters() -> int:
    """How many validation adapters the schema has built and cached."""
    from dem_core.support import schema

    return schema.adapter.cache_info().currsize


def _measured(loop, n: int) -> dict:
    before, rss0 = adapters(), rss_mb()
    loop(n)
    rss1 = rss_mb()
    growth = None if rss0 is None or rss1 is None else rss1 - rss0
    return {"calls": n, "rss_start_mb": rss0, "rss_end_mb": rss1, "rss_growth_mb": growth,
            "adapters_added": adapters() - before}  # fmt: skip


def simulation_runs(n: int = 1000) -> dict:
    """``run(1)``, ``strips`` and ``set_external_force`` ``n`` times on a 20-body system."""
    import numpy as np

    import dem_core

    cfg = dem_core.load_config("small")
    radius = [0.5 * cfg.intruder.diameter] + [0.002 if i % 3 else 0.0025 for i in range(19)]
    kind = [dem_core.INTRUDER] + [dem_core.GRAIN] * 19
    xs = [cfg.intruder.start[0]] + [-0.015 + 0.007 * (i % 5) for i in range(19)]
    ys = [cfg.intruder.start[1]] + [-0.025 + 0.012 * (i // 5) for i in range(19)]
    sim = dem_core.Simulation(dem_core.system_from_config(cfg, np.array(radius), np.array(kind)),
                              xs, ys)  # fmt: skip
    sim.set_drive(F0=0.8, omega=100.0, phase=0.0)

    def loop(count: int) -> None:
        for i in range(count):
            sim.run(1)
            sim.strips = 1 + i % 3
            sim.set_external_force(1 + i % 5, 0.0, 0.0)

    loop(10)  # warm
    return _measured(loop, n)


def env_steps(cache_dir: str, n: int = 5000) -> dict:
    """``n`` steps of ``GranularIntruderEnv`` (one packing, frame_skip 1, a reset every 500)."""
    import numpy as np

    from undulate_env.granular_intruder import GranularIntruderEnv

    env = GranularIntruderEnv(n_packings=1, frame_skip=1, cache_dir=cache_dir)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)

    def loop(count: int) -> None:
        for i in range(count):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated or i % 500 == 499:
                env.reset(seed=i)

    loop(500)  # warm, as the test does
    out = _measured(loop, n)
    env.close()
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cache-dir", help="the packing cache (default: a temporary directory)")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        result = {"simulation_run": simulation_runs(),
                  "env_step": env_steps(args.cache_dir or tmp)}  # fmt: skip
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
