"""A/B of the batched env's throughput: this checkout against another version of the package.

    git -C /path/to/repo archive e026b55 | tar -x -C /tmp/old     # an export of an older commit
    python benchmarks/env_ab.py --other /tmp/old [--rounds 7] [--vector-steps 40]

Times ``gym.make_vec("GranularIntruder-v1", num_envs=8)`` at its registered defaults (random
actions, seeded) for both versions: every round runs each version once, in its own Python
process started in that version's folder (so it imports that version's ``undulate_env`` and
``dem_core``), one process at a time, on all cores, the order alternating between rounds. A
process builds the env, resets it, steps it 3 times untimed (JIT compilation, first use), then
times ``--vector-steps`` steps. Before the rounds each version runs once untimed, so that its
packings and compiled kernels are cached on disk. The ratio (this / other) is formed within each
round, so the drift of a machine over minutes cancels out of it.

Prints one JSON line: ``env_ratio_median``, ``env_ratio_rounds``, ``env_steps_per_s`` of each
version (median and rounds), the load average before and after, and both commit ids. Run it on a
quiet machine: another job on the cores shows as a slower round.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: The worker: imports from its working folder, prints env steps per second as JSON.
WORKER = r"""
import json, sys, time
sys.path.insert(0, ".")
import gymnasium as gym
import numpy as np
import undulate_env  # noqa: F401
n_envs, steps = int(sys.argv[1]), int(sys.argv[2])
envs = gym.make_vec("GranularIntruder-v1", num_envs=n_envs)
envs.reset(seed=0)
envs.action_space.seed(0)
for _ in range(3):
    envs.step(envs.action_space.sample())
t0 = time.perf_counter()
for _ in range(steps):
    envs.step(envs.action_space.sample())
wall = time.perf_counter() - t0
envs.close()
print(json.dumps({"env_steps_per_s": n_envs * steps / wall, "wall_s": wall}))
"""


def commit_of(folder: Path) -> str | None:
    """The git commit of ``folder`` (with ``+dirty`` for uncommitted changes), None if unknown."""
    try:
        rev = subprocess.run(["git", "-C", str(folder), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
        top = subprocess.run(["git", "-C", str(folder), "rev-parse", "--show-toplevel"],
                             capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return None
    if Path(top).resolve() != folder.resolve():
        return None  # an export inside another repository: its commit is not that one's
    dirty = subprocess.run(["git", "-C", str(folder), "status", "--porcelain", "-uno"],
                           capture_output=True, text=True).stdout.strip()  # fmt: skip
    return rev + ("+dirty" if dirty else "")


def run_once(folder: Path, n_envs: int, steps: int) -> float:
    """Env steps per second of one worker process in ``folder``."""
    env = {**os.environ, "PYTHONPATH": str(folder), "UNDULATE_QUIET": "1"}
    out = subprocess.run([sys.executable, "-c", WORKER, str(n_envs), str(steps)], cwd=folder,
                         env=env, capture_output=True, text=True)  # fmt: skip
    if out.returncode != 0:
        raise RuntimeError(f"worker in {folder} failed:\n{out.stderr[-2000:]}")
    return float(json.loads(out.stdout.strip().splitlines()[-1])["env_steps_per_s"])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--other", required=True, help="the other version's folder (an export)")
    p.add_argument("--other-commit", help="its commit id, if the folder is not a git checkout")
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--vector-steps", type=int, default=40)
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--json", help="also write the JSON line to this file")
    args = p.parse_args()
    if args.rounds < 1:
        p.error("--rounds: must be >= 1")
    other = Path(args.other).resolve()
    if not (other / "undulate_env").is_dir():
        p.error(f"--other {other}: no undulate_env package there")
    versions = {"this": ROOT, "other": other}
    load_before = os.getloadavg()[0]
    for folder in versions.values():  # packings and kernels cached, outside any timed window
        run_once(folder, args.num_envs, 1)
    rates: dict[str, list[float]] = {"this": [], "other": []}
    for r in range(args.rounds):
        order = ["this", "other"] if r % 2 == 0 else ["other", "this"]
        for name in order:
            rates[name].append(run_once(versions[name], args.num_envs, args.vector_steps))
    ratios = [a / b for a, b in zip(rates["this"], rates["other"], strict=True)]
    result = {
        "env_id": "GranularIntruder-v1",
        "num_envs": args.num_envs,
        "vector_steps": args.vector_steps,
        "rounds": args.rounds,
        "env_ratio_median": statistics.median(ratios),
        "env_ratio_rounds": ratios,
        "env_steps_per_s": {
            name: {"median": statistics.median(v), "rounds": v} for name, v in rates.items()
        },
        "commit": {"this": commit_of(ROOT), "other": args.other_commit or commit_of(other)},
        "load_average": {"before": load_before, "after": os.getloadavg()[0]},
        "cpus": os.cpu_count(),
    }
    line = json.dumps(result)
    print(line)
    if args.json:
        Path(args.json).write_text(line + "\n")


if __name__ == "__main__":
    main()
