"""Smoke tests of the `undulate` command line: sweep, plot, run, omega0."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from agents.cli import main
from agents.sweeps.run import load_run
from dem_core.preparation.cache import cached_packing
from dem_core.preparation.packing import PackingProtocol

ROOT = Path(__file__).resolve().parent.parent

@pytest.fixture(scope="module")
def cache(quick_protocol_overrides, tmp_path_factory) -> str:
    d = tmp_path_factory.mktemp("packings")
    for phi in (0.76, 0.807):
        cached_packing("small", phi, 0, PackingProtocol(**quick_protocol_overrides), cache_dir=d)
    return str(d)


def test_help_runs_as_a_module() -> None:
    out = subprocess.run([sys.executable, "-m", "agents.cli", "--help"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout  # fmt: skip
    for cmd in ("sweep", "plot", "run", "omega0", "train", "evaluate"):
        assert cmd in out


def test_omega0(capsys) -> None:
    assert main(["omega0"]) == 0
    assert "omega_0 = sqrt(k_eff / m_int) = 143.82 rad/s" in capsys.readouterr().out


def test_sweep_then_plot(quick_protocol_overrides, tmp_path: Path, cache: str, capsys) -> None:
    cfg = tmp_path / "s.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": "smoke", "preset": "small", "packing_fractions": [0.76, 0.807],
        "omegas": [20, 125], "F0": 0.8, "time_cap": 0.01,
        "packing_protocol": quick_protocol_overrides,
    }))  # fmt: skip
    out = tmp_path / "out"
    args = ["sweep", str(cfg), "--out", str(out), "--workers", "0", "--cache-dir", cache]
    assert main([*args, "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "REDUCED DOMAIN" in text and "4 of 4 runs ended by the cap" in text
    assert "<V> peaks at omega" in text and "omega_0" in text
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert len(rows) == 4 and all(r["time_capped"] == "True" for r in rows)
    assert all("reduced domain" in r["label"] for r in rows)
    assert len(list(out.glob("*.h5"))) == 4
    assert main([*args, "--no-progress"]) == 0  # a rerun: everything skipped
    assert "0 run(s) computed, 4 skipped" in capsys.readouterr().out
    assert main(["plot", str(out)]) == 0
    figs = {p.name for p in (out / "figures").glob("*.png")}
    assert figs == {"displacement.png", "powers.png", "drag.png", "velocity.png",
                    "trajectories.png", "contacts.png"}  # fmt: skip
    assert all((out / "figures" / f).stat().st_size > 10_000 for f in figs)


def test_single_run(quick_protocol_overrides, tmp_path: Path, cache: str, capsys) -> None:
    path = tmp_path / "one.h5"
    argv = ["run", "--phi", "0.807", "--omega", "100", "--time-cap", "0.005", "--policy",
            "constant", "--cache-dir", cache, "--out", str(path),
            "--packing-protocol", json.dumps(quick_protocol_overrides)]  # fmt: skip
    assert main(["run", "--phi", "0.5", "--out", str(path)]) == 2  # not a packings key
    assert "packing_fraction" in capsys.readouterr().err
    assert main(argv) == 0
    run = load_run(path)
    assert run["attrs"]["policy"] == "constant" and run["attrs"]["omega"] == 0.0
    assert "outcome" in capsys.readouterr().out
