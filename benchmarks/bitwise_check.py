"""Bit-for-bit comparison of two kernel versions: the same snapshot run under every basal rule,
with 1 strip, 2 strips and 2 strips on 2 threads, and every array of the state compared exactly.

    python benchmarks/bitwise_check.py pack  runs/bitwise/packing.h5       # once
    python benchmarks/bitwise_check.py run   runs/bitwise/packing.h5 new.npz --steps 4000
    python benchmarks/bitwise_check.py compare ref.npz new.npz

``run`` uses whichever ``dem_core`` is first on ``sys.path``: run it from another checkout (or
with ``PYTHONPATH`` set to it) to record that version's arrays. The drive acts on the intruder
and a constant external force on one grain, so that every branch of every rule is taken (the
``coulomb_before_drive`` creep and the hold of a grain with an external force included).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

#: What is compared: the state's arrays, the last forces and the driven body's log.
STATE_FIELDS = ("x", "y", "vx", "vy", "omega", "held", "wall_xi", "counters", "nbr_start",
                "nbr_j", "nbr_xi", "ledger")  # fmt: skip
WORK_FIELDS = ("fx", "fy", "tz", "stats", "driven_log")
RULES = ("coulomb", "stop", "stop_end_of_step", "coulomb_before_drive")
#: (strips, threads, spin_torque): 1 and 2 strips, serial and threaded, and the basal torque.
LAYOUTS = ((1, 1, False), (2, 1, False), (2, 2, False), (1, 1, True))


def pack(path: Path) -> None:
    from dem_core.preparation.packing import PackingProtocol, prepare_packing
    from dem_core.storage.snapshot import save_snapshot

    sim = prepare_packing(
        "small", 0.8, seed=7,
        protocol=PackingProtocol(growth_stages=20, steps_per_stage=200, relax_steps=2000),
    )  # fmt: skip
    path.parent.mkdir(parents=True, exist_ok=True)
    save_snapshot(sim, path)


def run(snapshot: Path, out: Path, steps: int) -> None:
    import importlib

    import numba

    import dem_core

    Simulation = dem_core.Simulation
    try:  # the grouped layout, or an older checkout's flat one (the reference run)
        load_snapshot = importlib.import_module("dem_core.storage.snapshot").load_snapshot
    except ModuleNotFoundError:
        load_snapshot = importlib.import_module("dem_core.snapshot").load_snapshot
    print(f"dem_core from {Path(dem_core.__file__).parent}", flush=True)
    arrays = {}
    for rule in RULES:
        for strips, threads, spin in LAYOUTS:
            base = load_snapshot(snapshot)
            system = dataclasses.replace(base.system, basal_rule=rule, spin_torque=spin)
            sim = Simulation(system, None, None, state=base.state, strips=strips)
            sim.set_drive(F0=0.8, omega=100.0, phase=0.3)
            grain = system.n // 2 if system.intruder != system.n // 2 else 0
            sim.set_external_force(grain, 0.01, -0.004)
            numba.set_num_threads(threads)
            for _ in range(4):  # several calls: a run split in calls is the same run
                sim.run(steps // 4)
            key = f"{rule}/{strips}x{threads}" + ("/spin_torque" if spin else "")
            for name in STATE_FIELDS:
                arrays[f"{key}/{name}"] = np.array(getattr(sim.state, name))
            for name in WORK_FIELDS:
                arrays[f"{key}/{name}"] = np.array(getattr(sim.workspace, name))
            held = int(sim.workspace.stats[3])  # held bodies on the last step: the rules act
            print(f"{key}: step {sim.state.step}, held {held}, ledger {sim.state.ledger}",
                  flush=True)  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez(out, **arrays)


def compare(a: Path, b: Path) -> int:
    ra, rb = np.load(a), np.load(b)
    if sorted(ra.files) != sorted(rb.files):
        print("different keys:", sorted(set(ra.files) ^ set(rb.files)))
        return 1
    bad = 0
    for key in sorted(ra.files):
        x, y = ra[key], rb[key]
        # bitwise: the bytes, so that -0.0 vs 0.0 and NaN payloads count as differences
        same = x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()
        if not same:
            bad += 1
            print(f"DIFFERENT {key}")
    print(f"{len(ra.files) - bad} of {len(ra.files)} arrays bitwise identical")
    return 1 if bad else 0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("what", choices=("pack", "run", "compare"))
    p.add_argument("paths", nargs="+", type=Path)
    p.add_argument("--steps", type=int, default=4000)
    args = p.parse_args()
    if args.what == "pack":
        pack(args.paths[0])
    elif args.what == "run":
        run(args.paths[0], args.paths[1], args.steps)
    else:
        sys.exit(compare(args.paths[0], args.paths[1]))


if __name__ == "__main__":
    main()
