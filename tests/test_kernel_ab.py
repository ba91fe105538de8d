"""benchmarks/kernel_ab.py runs two variants from one snapshot and prints a line per variant."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from dem_core.preparation.packing import PackingProtocol, prepare_packing
from dem_core.storage.snapshot import save_snapshot

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow  # ~15 s: compiles the kernel in a fresh process for a benchmark tool
def test_kernel_ab_times_each_variant(tmp_path):
    sim = prepare_packing(
        "small", 0.8, seed=1, protocol=PackingProtocol(growth_stages=10, steps_per_stage=100,
                                                       relax_steps=500)
    )  # fmt: skip
    sim.set_drive(F0=0.8, omega=100.0, phase=0.0)
    sim.run(200)
    snap = tmp_path / "warm.h5"
    save_snapshot(sim, snap)
    out = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "kernel_ab.py"), "--snapshot", str(snap),
         "--steps", "50", "--rounds", "2", "--base", "dem_core:1:1", "dem_core:1:1",
         "dem_core:4:2"],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    lines = [ln for ln in out.stdout.splitlines() if "ns per particle-step" in ln]
    # one line per variant and clock (wall, then CPU time): "<variant> <clock> best T median T"
    assert [ln.split()[:2] for ln in lines] == [
        ["dem_core:1:1", "wall"], ["dem_core:1:1", "cpu"],
        ["dem_core:4:2", "wall"], ["dem_core:4:2", "cpu"],
    ]  # fmt: skip
    assert all(float(ln.split()[3]) > 0.0 and float(ln.split()[5]) > 0.0 for ln in lines)
    # --base: the other variant's per-round ratio, median [min, max], positive
    ratio = lines[2].split("dem_core:1:1/this")[1].split()
    assert float(ratio[0]) > 0.0 and ratio[1].startswith("[")
