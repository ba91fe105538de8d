"""The verdict table of docs/reproduction.md is the one generated from the committed run tables;
identical packings are one value; a rule per body kind gets its own column once it has runs; and
`undulate run`, the demo and a sweep summary name the basal rule and where to read how it compares
with the paper."""

from __future__ import annotations

import csv
import re
import shutil
from pathlib import Path

import pytest

from agents.sweeps import long_windows as LW
from agents.sweeps import verdict as V

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def test_the_committed_table_is_generated_from_the_run_tables() -> None:
    assert V.committed_table(DOCS / "reproduction.md") == V.verdict_table(DOCS), (
        "docs/reproduction.md's verdict table is stale: python -m agents.sweeps.verdict --write")


def test_every_finding_has_a_row_and_every_rule_with_runs_a_column() -> None:
    table = V.verdict_table(DOCS).splitlines()
    assert [ln.split(" | ")[0] for ln in table[2:]] == [f"| F{i}" for i in range(1, 14)]
    head = table[0]
    for rule in ("`coulomb`", "`stop`", "`coulomb_before_drive`"):
        assert rule in head
    assert all(ln.count(" | ") == head.count(" | ") for ln in table[2:])  # no stray pipes


def test_identical_packings_are_one_value_not_an_interval() -> None:
    x = 0.00029306551382157574
    assert V.stat([x, x, x]) == "0.00029 (3 packings, identical)"
    assert V.stat([x, x * (1 + 2e-16)]) == "0.00029 (2 packings, identical)"  # round-off
    assert V.stat([1.0, 2.0, 3.0]) == "2 [-0.48, 4.5]"  # mean [95% t-interval]
    assert V.stat([0.5]) == "0.5" and V.stat([float("nan")]) == "-"


def test_identical_packings_in_the_per_point_table() -> None:
    from agents.sweeps.basal_before_drive import _fmt

    p = {"v": 2.93e-4, "v_lo": 2.93e-4, "v_hi": 2.93e-4, "w": 1.0, "w_lo": 0.5, "w_hi": 1.5}
    assert _fmt(p, "v") == "0.00029 (identical)" and _fmt(p, "w") == "1 [0.5, 1.5]"


def test_the_held_creep_is_the_formula() -> None:
    """coulomb_before_drive at phi = 0.76: every packing's x-progress is the drive's own
    (1/T) sum |F0 cos w t_k| dt^2/m, whatever the packing (the 'by construction' of the table)."""
    rule = "coulomb_before_drive"
    rows = [r for r in V.load_rows(DOCS) if r["column"] == (rule, rule)
            and r["packing_fraction"] == 0.76 and r["dt"] == V.DT and r["F0"] == 0.8]  # fmt: skip
    assert len(rows) >= 3 and 20.0 in {r["omega"] for r in rows}
    for r in rows:  # at each omega its own |cos| mean (over 1 s, omega = 1 is not a period)
        predicted = V.held_creep_x(0.8, r["omega"], r["time_cap"])
        assert r["delta_x"] / r["time_cap"] == pytest.approx(predicted, rel=1e-9)


def test_a_pairing_with_runs_gets_its_column(tmp_path: Path) -> None:
    for name in V.SOURCES:
        if (DOCS / name).is_file():
            shutil.copy(DOCS / name, tmp_path / name)
    with (DOCS / "basal_bd_runs.csv").open(newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["sweep"] == "bd_contrast"]
    fields = [*rows[0], "intruder_basal_rule"]
    with (tmp_path / "basal_pair_runs.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        for r in rows:  # stand-in rows: the same numbers, labelled as the pairing
            w.writerow({**r, "basal_rule": "stop", "intruder_basal_rule": "coulomb_before_drive"})
    table = V.verdict_table(tmp_path)
    head = table.splitlines()[0]
    assert "`stop` grains, `coulomb_before_drive` intruder" in head
    assert "`stop` grains, `coulomb` intruder" not in head  # no runs, no column
    f2 = table.splitlines()[3].split(" | ")
    assert "**reproduced**" in f2[-1] and "broke out" in f2[-1]
    assert "not run" in table  # cells without runs say so


def test_rule_line_and_the_low_phi_peak_note() -> None:
    line = V.rule_line("stop", "coulomb")
    assert line.startswith("basal rule: stop (grains), coulomb (intruder);")
    assert "docs/reproduction.md" in line and "Every finding under every basal rule" in line
    assert V.rule_line("coulomb").startswith("basal rule: coulomb (grains and intruder);")
    note = V.low_phi_peak_note(0.76, 1000.0, "coulomb")
    assert "reverse of the paper under the coulomb rule" in note and V.COMPARISON in note
    assert V.low_phi_peak_note(0.76, 10.0, "stop") == ""
    assert V.low_phi_peak_note(0.807, 1000.0, "coulomb") == ""


def test_the_sweep_summary_marks_the_reversed_low_phi_peak() -> None:
    from agents.sweeps.sweep import format_summary, sweep_from_dict, velocity_peaks

    sweep = sweep_from_dict({"name": "quick", "preset": "small", "packing_fractions": [0.76, 0.807],
                             "omegas": [10, 1000], "F0": [0.8], "time_cap": 0.3})
    rows = [{"packing_fraction": phi, "F0": 0.8, "omega": w, "policy": "sinusoid",
             "basal_rule": "coulomb", "seed": 0, "outcome": "time_cap", "mean_velocity": v,
             "reduced_domain": True, "time_capped": True}
            for phi, w, v in ((0.76, 10.0, 0.2), (0.76, 1000.0, 0.336), (0.807, 10.0, 0.01),
                              (0.807, 250.0, 0.03))]  # fmt: skip
    text = format_summary(rows, sweep, 143.8, velocity_peaks(rows)).splitlines()
    low = next(ln for ln in text if "phi = 0.76," in ln)
    high = next(ln for ln in text if "phi = 0.807," in ln)
    assert "omega = 1000 rad/s (<V> = 0.336 m/s" in low and "the reverse of the paper" in low
    assert "reverse" not in high
    assert text[-1] == V.rule_line("coulomb")


def test_the_run_summary_names_the_rules() -> None:
    from agents.cli import summary_table

    table = summary_table({"run_id": "r", "basal_rule": "stop",
                           "intruder_basal_rule": "coulomb_before_drive", "mean_velocity": 1.0})
    assert table.splitlines()[-1] == V.rule_line("stop", "coulomb_before_drive")
    assert "basal rule" not in summary_table({"run_id": "r"})  # a row that names none


def test_the_demo_prints_the_rule_line(tmp_path, capsys, monkeypatch, quick_protocol) -> None:
    from agents.sweeps import demo
    from dem_core.preparation.cache import cached_packing

    def quick_system(cfg, packing_fraction, seed):
        sim = cached_packing(cfg, packing_fraction, seed, quick_protocol, tmp_path / "cache")
        sim.set_drive(F0=cfg.drive.F0, omega=cfg.drive.omega, phase=0.0)
        return sim

    monkeypatch.setattr(demo, "paper_system", quick_system)
    monkeypatch.setattr(demo, "_plot", lambda *a, **k: None)
    demo.main(["--time", "0.001", "--out", str(tmp_path / "out")])
    out = capsys.readouterr().out.splitlines()
    assert V.rule_line("coulomb") in out


def test_the_long_hold_windows_say_when_a_held_packing_broke_out() -> None:
    win = [{"packing_fraction": 0.8, "seed": 0, "time_cap": 10.0, "outcome": "reached_target",
            "first_breakout_time": 3.63, "delta_t": 4.2},
           {"packing_fraction": 0.8, "seed": 2, "time_cap": 10.0, "outcome": "time_cap",
            "first_breakout_time": float("nan"), "delta_t": 10.0},
           {"packing_fraction": 0.805, "seed": 0, "time_cap": 10.0, "outcome": "reached_target",
            "first_breakout_time": 0.1, "delta_t": 0.93}]  # fmt: skip
    text = LW.long_hold_text(win)
    assert "0.8 (packing 0): first breakout at 3.6 s, x_f at 4.2 s" in text
    assert "0.8 (packing 2): no breakout;" in text
    assert "1 of 3 held past 1 s" in text
    assert "held past" not in LW.long_hold_text(win[1:])  # no late breakout, no such claim
    # the committed windows are read from their run files
    got = LW.long_hold_windows(ROOT / "docs")
    assert got and all(w["time_cap"] >= 10.0 for w in got)


def test_the_stop_windows_at_0807_are_read_from_their_run_files(tmp_path: Path) -> None:
    got = LW.long_stop_runs(ROOT / "docs")
    assert [LW.drive_label(w) for w in got] == ["omega 10", "constant force"]
    for w, creep, load in zip(got, (1.30e-3, 2.01e-3), (-0.32, -0.51), strict=True):
        assert w["time"] == 10.0 and w["held_fraction"] == 1.0 and w["F0"] == 0.8
        assert w["first_breakout_time"] != w["first_breakout_time"]  # nan: no breakout
        assert w["max_speed"] == pytest.approx(4.52e-4, rel=1e-2)  # F0 dt / m
        assert w["delta_x"] == pytest.approx(creep, abs=5e-6)
        assert w["load_x_last_second"] == pytest.approx(load, abs=5e-3)
    assert "held (by construction)" in LW.long_stop_runs_creep_text(got, F_leave=0.88)
    assert LW.long_stop_runs(tmp_path) == [] and LW.long_stop_window(tmp_path) is None  # absent
    # the phrases: one for held windows of one length; a breakout is named, with no construction
    held = LW.long_stop_runs_held_text(got)
    assert held.startswith("omega 10 and constant force, 10 s each from rest: held at 100%")
    broke = [dict(got[0], held_fraction=0.9, first_breakout_time=2.5), got[1]]
    assert "omega 10, 10 s from rest: held at 90% of steps, first breakout at 2.5 s" in (
        LW.long_stop_runs_held_text(broke))
    text = LW.long_stop_runs_creep_text(broke, F_leave=0.88)
    assert "omega 10: 1.3 mm in 10 s, first breakout at 2.5 s;" in text
    assert "needs m v'/dt" not in text
    assert "by construction" not in LW.long_stop_runs_creep_text(got, F_leave=0.5)
    # and the verdict's `stop` column says so in F4 and F5
    head, _, *rows = V.committed_table(DOCS / "reproduction.md").splitlines()
    col = [c.strip() for c in head.split(" | ")].index("`stop`")
    stop = {r.split(" | ")[0]: re.split(r"(?<!\\) \| ", r)[col] for r in rows}
    assert "constant force: 2.0 mm in 10 s, held (by construction)" in stop["| F5"]
    assert "omega 10 and constant force, 10 s each from rest" in stop["| F4"]


def test_the_long_windows_table_is_generated_from_their_run_files(tmp_path: Path) -> None:
    """docs/long_runs.csv has a row per committed window in the basal study's per-run columns,
    and is what the run files give; a table of fewer rows is refused, not written over."""
    from agents.common.outputs import ReplaceError

    path, same = LW.write_long_runs_table(DOCS, check=True)
    assert same, "docs/long_runs.csv is stale: python -m agents.sweeps.long_windows"
    with path.open() as f:
        header, *rows = list(csv.reader(f))
    with (DOCS / "basal_bd_runs.csv").open() as f:
        assert header == next(csv.reader(f))  # the same columns
    files = sorted(p.relative_to(DOCS).as_posix() for p in DOCS.glob(LW.LONG_RUNS))
    assert [f"{r[header.index('sweep')]}/{r[header.index('file')]}" for r in rows] == files
    by = {r[header.index("sweep")]: dict(zip(header, r, strict=True)) for r in rows}
    stop40 = by["long_runs/stop_0807"]
    assert float(stop40["delta_t"]) == 40.0 and float(stop40["unheld_fraction"]) == 0.0
    # under `stop` the damping channels can book a little negative work (docs/model.md, 4.2):
    # the basal share of the dissipation is 1 to within that
    assert float(stop40["basal_share"]) == pytest.approx(1.0, abs=0.01)
    assert float(stop40["dt"]) == 3.2e-6
    # a folder holding one of the windows, beside a table of all of them: refused
    one = tmp_path / "long_runs" / "stop_0807_w10"
    one.mkdir(parents=True)
    shutil.copy(DOCS / "long_runs" / "stop_0807_w10" / "run.h5", one / "run.h5")
    shutil.copy(path, tmp_path / LW.LONG_RUNS_TABLE)
    with pytest.raises(ReplaceError, match="instead of"):
        LW.write_long_runs_table(tmp_path)
    assert LW.main(["--docs", str(tmp_path), "--check"]) == 1  # out of date, nothing written
    (tmp_path / LW.LONG_RUNS_TABLE).unlink()
    assert LW.main(["--docs", str(tmp_path)]) == 0
    assert len(LW.long_runs_rows(tmp_path)) == 1
    assert LW.plot_long_runs(tmp_path).stat().st_size > 0  # the figure, from the run file
    assert LW.main(["--docs", str(tmp_path), "--check"]) == 0
