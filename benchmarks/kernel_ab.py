"""A/B timing of kernel variants in one process, alternating, on the same warmed-up state.

    python benchmarks/kernel_ab.py dem_core:1:1 dem_core:8:2
    python benchmarks/kernel_ab.py --other /path/to/old/dem_core dem_core:1:1 old:1:1 --rounds 5

Each variant is ``PACKAGE:STRIPS:THREADS``. ``dem_core`` is this checkout's package; ``--other DIR``
(repeatable) copies another ``dem_core`` directory (a second checkout, an edited copy) into a
temporary folder under the name of its parent directory, so two versions of the kernel run side by
side. Every round runs every variant once from a copy of the same snapshot, so slow spells of a
shared machine hit all variants alike; the best of the rounds is printed, with all rounds.

The snapshot (``--snapshot``, default ``runs/bench/warm_paper.h5``) is made on first use: the
cached paper packing at phi = 0.807, the paper's drive (F0 = 0.8 N, omega = 100 rad/s) and
``--warmup`` steps. This is how the README's "what made it fast" steps were measured; use
``benchmarks/throughput.py`` for the reported figures.
"""

from __future__ import annotations

import argparse
import copy
import importlib
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numba  # noqa: E402

import dem_core  # noqa: E402  (before any set_num_threads: it selects the OpenMP layer)


def warm_snapshot(path: Path, warmup: int) -> None:
    from dem_core.preparation.cache import cached_packing
    from dem_core.storage.snapshot import save_snapshot

    sim = cached_packing(dem_core.load_config("paper"), 0.807, 0)
    sim.set_drive(F0=0.8, omega=100.0, phase=0.0)
    sim.run(warmup)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_snapshot(sim, path)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("variants", nargs="+", help="PACKAGE:STRIPS:THREADS")
    p.add_argument("--other", action="append", default=[], help="another dem_core directory")
    p.add_argument("--snapshot", default=str(ROOT / "runs" / "bench" / "warm_paper.h5"))
    p.add_argument("--warmup", type=int, default=20_000)
    p.add_argument("--steps", type=int, default=4_000)
    p.add_argument("--rounds", type=int, default=4)
    p.add_argument("--base", help="a variant to report per-round speed ratios against")
    args = p.parse_args()

    snapshot = Path(args.snapshot)
    if not snapshot.exists():
        print(f"making {snapshot} ({args.warmup} warm-up steps)", flush=True)
        warm_snapshot(snapshot, args.warmup)
    scratch = Path(tempfile.mkdtemp(prefix="kernel-ab-"))
    for other in args.other:
        src = Path(other).resolve()
        shutil.copytree(src, scratch / src.parent.name)
    sys.path.insert(0, str(scratch))

    bases = {}
    specs = []
    for v in args.variants:
        name, strips, threads = v.split(":")
        if name not in bases:
            io = None  # the snapshot module of this layout, or of an older version's
            for module in (".storage.snapshot", ".storage.io", ".io"):
                try:
                    io = importlib.import_module(name + module)
                    break
                except ModuleNotFoundError:
                    continue
            if io is None:
                raise SystemExit(f"{name}: no snapshot module (storage.snapshot or io)")
            bases[name] = io.load_snapshot(snapshot)
        specs.append((v, name, int(strips), int(threads)))

    def run(name: str, strips: int, threads: int) -> tuple[float, float]:
        """Wall and CPU ns per particle-step of one window."""
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        sim = copy.deepcopy(bases[name])
        sim.strips = strips
        c0, t0 = time.process_time(), time.perf_counter()
        sim.run(args.steps)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        scale = 1e9 / (sim.system.n * args.steps)
        return wall * scale, cpu * scale

    for _, name, strips, threads in specs:  # compile and warm every variant first
        run(name, strips, threads)
    rounds: dict[str, list[tuple[float, float]]] = {v: [] for v, *_ in specs}
    for r in range(args.rounds):
        order = specs[r % len(specs) :] + specs[: r % len(specs)]  # rotate who runs first
        for v, name, strips, threads in order:
            rounds[v].append(run(name, strips, threads))
    for v, times in rounds.items():
        for label, col in (("wall", 0), ("cpu", 1)):
            ts = [t[col] for t in times]
            line = (
                f"{v:24s} {label:4s} best {min(ts):6.1f}  median {statistics.median(ts):6.1f} "
                f"ns per particle-step   rounds {[round(t, 1) for t in ts]}"
            )
            if args.base and v != args.base:
                ratios = [b[col] / t[col] for b, t in zip(rounds[args.base], times, strict=True)]
                line += (
                    f"   {args.base}/this {statistics.median(ratios):.3f} "
                    f"[{min(ratios):.3f}, {max(ratios):.3f}]"
                )
            print(line)
    shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
