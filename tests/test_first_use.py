"""First use says what it is doing: the cold compile and a packing's preparation get a line on
stderr, a warm start says nothing; `undulate run` prints its summary as a table with units, then
the basal rule that ran and where to read how it compares with the paper."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

from agents.cli import main, summary_table
from dem_core.preparation.cache import cached_packing
from dem_core.preparation.packing import PackingProtocol
from dem_core.support import notices


def test_cold_kernel_is_detected_and_announced_once(tmp_path) -> None:
    """A real cache=True kernel in a fresh module: cold before its first call, warm after, and
    warm in a second process (where nothing is printed)."""
    (tmp_path / "tiny_kernel.py").write_text(textwrap.dedent("""
        import numba
        @numba.njit(cache=True)
        def twice(x):
            return 2.0 * x
    """))
    script = textwrap.dedent("""
        import sys
        sys.path.insert(0, sys.argv[1])
        from tiny_kernel import twice
        from dem_core.support import notices
        print("cold" if notices.is_cold(twice) else "warm")
        notices.announce_compile([twice])
        notices.announce_compile([twice])  # once per process
        twice(1.0)
    """)
    env_run = [sys.executable, "-c", script, str(tmp_path)]
    first = subprocess.run(env_run, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    assert first.stdout.strip() == "cold"
    assert first.stderr.count("undulate: compiling the DEM kernels") == 1
    second = subprocess.run(env_run, capture_output=True, text=True, timeout=300)
    assert second.stdout.strip() == "warm" and "compiling" not in second.stderr


def test_packing_preparation_says_so_once(tmp_path, capsys, quick_protocol_overrides) -> None:
    protocol = PackingProtocol(**quick_protocol_overrides)
    cached_packing("small", 0.807, 3, protocol, tmp_path)
    err = capsys.readouterr().err
    assert "undulate: preparing packing small phi = 0.807 seed 3 (first use" in err
    assert str(tmp_path) in err and "ready in" in err
    cached_packing("small", 0.807, 3, protocol, tmp_path)  # from the cache: silent
    assert capsys.readouterr().err == ""


def test_quiet_silences_the_notices(monkeypatch, capsys) -> None:
    monkeypatch.setenv(notices.QUIET_ENV, "1")
    notices.notice("hello")
    assert capsys.readouterr().err == ""
    monkeypatch.setenv(notices.QUIET_ENV, "0")
    notices.notice("hello")
    assert capsys.readouterr().err == "undulate: hello\n"


def test_run_summary_is_a_table_with_units(tmp_path, capsys, quick_protocol_overrides) -> None:
    out = tmp_path / "one.h5"
    assert main(["run", "--phi", "0.807", "--time-cap", "0.002", "--no-progress", "--out",
                 str(out), "--packing-protocol", json.dumps(quick_protocol_overrides)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("run small_phi0.807") and lines[0].count("one.h5") == 1
    assert lines[1].split() == ["name", "value", "unit", "meaning"]
    assert lines[-1].startswith("basal rule: coulomb (grains and intruder); how each rule "
                                "compares with the paper: docs/reproduction.md")
    rows = {ln.split()[0]: ln.split()[1:] for ln in lines[2:-1]}
    assert rows["mean_velocity"][1] == "m/s" and rows["F0"][:2] == ["0.8", "N"]
    assert rows["W_applied"][1] == "W" and rows["delta_t"][:2] == ["0.002", "s"]
    assert rows["reduced_domain"][0] == "yes"
    assert "error" not in rows  # only shown for a failed run
    table = summary_table({"outcome": "error", "error": "overlap", "new_metric": 1.0})
    assert "overlap" in table and "new_metric" in table  # a column it does not know still shows
