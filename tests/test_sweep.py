"""The sweep runner: grid expansion, one run's file, Dask, and kill-then-resume."""

from __future__ import annotations

import csv
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from agents.sweeps import metrics as M
from agents.sweeps.run import RunSpec, execute, load_run, validate_run_file
from agents.sweeps.sweep import SweepError, clean_temp_files, load_sweep, run_sweep, sweep_from_dict
from dem_core.preparation.cache import cached_packing
from dem_core.preparation.packing import PackingProtocol
from dem_core.support.files import hostname
from tests.oracles import stop_index

ROOT = Path(__file__).resolve().parent.parent

@pytest.fixture(scope="session")
def tiny(quick_protocol_overrides):
    """``tiny(**changes)``: a sweep of tiny runs on the small preset (the quick packing, 10 ms)."""
    return lambda **kw: _tiny(quick_protocol_overrides, **kw)


def _tiny(protocol: dict, **kw) -> dict:
    raw = {
        "name": "tiny",
        "preset": "small",
        "packing_fractions": [0.807],
        "omegas": [50, 125],
        "F0": [0.8],
        "seeds": [0],
        "time_cap": 0.01,
        "packing_protocol": protocol,
        "workers": 1,
    }
    raw.update(kw)
    return raw


@pytest.fixture(scope="module")
def cache(quick_protocol_overrides, tmp_path_factory) -> str:
    d = tmp_path_factory.mktemp("packings")
    cached_packing("small", 0.807, 0, PackingProtocol(**quick_protocol_overrides), cache_dir=d)
    return str(d)


def snapshot(d: Path) -> dict[str, tuple[int, int, int]]:
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns, p.stat().st_size) for p in
            sorted(d.glob("*.h5"))}  # fmt: skip


# ------------------------------------------------------------------------------ grid
def test_grid_is_deterministic_and_complete(tiny) -> None:
    s = sweep_from_dict(tiny(packing_fractions=[0.76, 0.807], F0=[0.8, 1.5], seeds=[0, 1]))
    ids = [spec.run_id for spec in s.specs()]
    assert len(ids) == len(set(ids)) == 2 * 2 * 2 * 2
    assert ids == [spec.run_id for spec in sweep_from_dict(tiny(
        packing_fractions=[0.76, 0.807], F0=[0.8, 1.5], seeds=[0, 1])).specs()]  # fmt: skip
    longer = sweep_from_dict(tiny(time_cap=0.02)).specs()
    assert {x.run_id for x in longer}.isdisjoint(ids)  # another cap: other files
    const = sweep_from_dict(tiny(policies=["constant"])).specs()
    assert len(const) == 1 and const[0].omega == 0.0  # omega is irrelevant to a constant force
    for name in ("quick", "paper"):
        sw = load_sweep(ROOT / "configs" / "sweeps" / f"{name}.yaml")
        assert sw.time_cap > 0 and sw.specs()
    paper = load_sweep(ROOT / "configs" / "sweeps" / "paper.yaml")
    assert sorted(paper.packing_fractions) == [0.76, 0.79, 0.80, 0.805, 0.806, 0.807, 0.81]
    assert min(paper.omegas) == 1 and max(paper.omegas) == 1000
    assert sorted(paper.F0) == [0.8, 1.5] and paper.preset == "paper"


def test_bad_sweep_files_are_rejected(tiny) -> None:
    with pytest.raises(SweepError, match="unknown key"):
        sweep_from_dict(tiny(omgeas=[1]))
    with pytest.raises(SweepError, match="packing_fractions"):
        sweep_from_dict(tiny(packing_fractions=[0.5]))
    with pytest.raises(SweepError, match="policies"):
        sweep_from_dict(tiny(policies=["wiggle"]))
    raw = tiny()
    del raw["time_cap"]
    with pytest.raises(SweepError, match="time_cap"):
        sweep_from_dict(raw)


# ------------------------------------------------------------------------------ one run
def test_run_file_is_complete_labelled_and_consistent(
    quick_protocol_overrides, tmp_path: Path, cache: str
) -> None:
    spec = RunSpec(packing_fraction=0.807, omega=125.0, F0=0.8, time_cap=0.01,
                   packing_protocol=quick_protocol_overrides, cache_dir=cache)  # fmt: skip
    path = tmp_path / spec.filename
    row = execute(spec, path)
    assert validate_run_file(path, spec) == row
    run = load_run(path)
    a, s = run["attrs"], run["intruder"]
    assert a["reduced_domain"] and a["time_capped"] and not a["paper_configuration"]
    assert a["outcome"] == M.TIME_CAP and "reduced domain" in a["label"]
    assert a["code_version"].startswith("0.") and a["run_key"] == spec.key
    assert a["steps"] == 3125 and s["time"][-1] == pytest.approx(0.01)
    assert np.all(np.diff(s["step"]) == 125)
    # the drive series is exactly Eq. 3
    assert s["fhx"] == pytest.approx(np.abs(0.8 * np.cos(125.0 * s["time"])), abs=1e-12)
    assert s["fhy"] == pytest.approx(0.8 * np.sin(125.0 * s["time"]), abs=1e-12)
    # the metrics are those of the stored series, and the stop rule agrees with the loop
    k, outcome = stop_index(s["time"], s["x"], a["target_x"], spec.jam_window,
                              spec.jam_min_progress, spec.time_cap)  # fmt: skip
    assert (k, outcome) == (s["time"].size - 1, a["outcome"])
    m = M.run_metrics(*(s[c] for c in ("time", "x", "y", "vx", "vy", "fhx", "fhy", "fcx", "fcy",
                                       "frx", "fry")))  # fmt: skip
    for key, value in m.items():
        assert run["metrics"][key] == pytest.approx(value)
    c = run["contacts"]
    assert c["sectors"].shape == (c["time"].size, 16) and c["time"].size == 3125 // 375 + 1
    assert np.all(c["local_packing_fraction"] > 0.5) and np.all(c["grain_contacts"] > 0)
    assert abs(run["metrics"]["energy_balance_error"]) < 1e-2
    assert run["histogram"]["counts"].sum() == s["time"].size
    # a damaged file no longer validates
    with h5py.File(path, "r+") as f:
        f["particles/intruder/position/value"][3, 0, 0] += 1e-3  # x of the 4th sample
    assert validate_run_file(path, spec) is None


def test_after_jam_run_switches_then_stops(
    quick_protocol_overrides, tmp_path: Path, cache: str
) -> None:
    # A 1 mm progress requirement over 5 ms: the constant force "jams" at once, the sinusoid
    # starts, and the second jam ends the run.
    spec = RunSpec(packing_fraction=0.807, omega=200.0, F0=0.8, policy="after_jam",
                   time_cap=0.05, jam_window=0.005, jam_min_progress=1e-3,
                   packing_protocol=quick_protocol_overrides, cache_dir=cache)  # fmt: skip
    execute(spec, tmp_path / spec.filename)
    run = load_run(tmp_path / spec.filename)
    a, s = run["attrs"], run["intruder"]
    ts = a["switch_time"]
    # jams are seen at intruder samples (every 125 steps = 0.4 ms): the first at or after 5 ms
    assert a["outcome"] == M.JAMMED and ts == pytest.approx(0.0052, abs=1e-9)
    assert s["time"][-1] == pytest.approx(0.0104, abs=1e-9)
    before, after = s["time"] < ts - 1e-12, s["time"] >= ts
    assert np.all(s["fhx"][before] == 0.8) and np.all(s["fhy"][before] == 0.0)
    assert s["fhy"][after] == pytest.approx(0.8 * np.sin(200.0 * (s["time"][after] - ts)),
                                           abs=1e-9)  # fmt: skip


# ------------------------------------------------------------------------------ Dask
def test_dask_local_cluster_runs_two_tiny_runs(tiny, tmp_path: Path, cache: str) -> None:
    distributed = pytest.importorskip("distributed")
    sweep = sweep_from_dict(tiny())
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        result = run_sweep(sweep, tmp_path, scheduler=cluster.scheduler_address,
                           cache_dir=cache, progress=False, echo=lambda s: None)  # fmt: skip
    assert result.computed == 2 and not result.failed
    files = sorted(tmp_path.glob("*.h5"))
    assert len(files) == 2
    for spec in sweep.specs(cache):
        assert validate_run_file(tmp_path / spec.filename, spec) is not None
    assert (tmp_path / "summary.csv").read_text().count("\n") == 3
    assert "omega_0 = sqrt(k_eff / m_int) = 143.8 rad/s" in result.table


# ------------------------------------------------------------------------------ resume
def test_kill_then_resume_loses_and_recomputes_nothing(tiny, tmp_path: Path, cache: str) -> None:
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text(yaml.safe_dump(tiny(omegas=[10, 50, 125, 250], time_cap=0.05)))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "agents.cli", "sweep", str(cfg), "--out", str(out),
           "--workers", "1", "--cache-dir", cache, "--no-progress"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while not list(out.glob("*.h5")) and time.monotonic() < deadline:
            assert proc.poll() is None, "the sweep ended before it could be killed"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers, as a crash would
        proc.wait()
    before = snapshot(out)
    assert 1 <= len(before) < 4, before
    for name in before:  # nothing half-written under a final name
        assert validate_run_file(out / name) is not None
    sweep = load_sweep(cfg)
    result = run_sweep(sweep, out, workers=0, cache_dir=cache, progress=False,
                       echo=lambda s: None)  # fmt: skip
    assert result.skipped == len(before) and result.computed == 4 - len(before)
    after = snapshot(out)
    assert len(after) == 4
    assert {k: after[k] for k in before} == before  # finished files untouched (inode, mtime)
    assert not [p for p in out.iterdir() if ".tmp-" in p.name]  # dead writers' temp files gone
    for spec in sweep.specs(cache):
        assert validate_run_file(out / spec.filename, spec) is not None
    # a third pass computes nothing; a damaged file is moved aside and recomputed
    again = run_sweep(sweep, out, workers=0, cache_dir=cache, progress=False, echo=lambda s: None)
    assert again.computed == 0 and again.skipped == 4
    victim = out / sweep.specs(cache)[0].filename
    victim.write_bytes(victim.read_bytes()[:1000])
    fixed = run_sweep(sweep, out, workers=0, cache_dir=cache, progress=False, echo=lambda s: None)
    assert fixed.computed == 1 and fixed.skipped == 3
    assert (out / (victim.name + ".invalid")).exists()
    assert validate_run_file(victim, sweep.specs(cache)[0]) is not None


def test_temp_files_of_dead_writers_are_removed(tmp_path: Path) -> None:

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()  # fmt: skip
    host = hostname()
    stale = tmp_path / f".a.h5.tmp-{host}-{dead}-0123abcd"
    live = tmp_path / f".b.h5.tmp-{host}-{os.getpid()}-0123abcd"
    # The same dead pid on another machine sharing the folder: not ours to judge, kept.
    remote = tmp_path / f".c.h5.tmp-other-node-7-{dead}-0123abcd"
    for p in (stale, live, remote):
        p.write_bytes(b"x")
    assert clean_temp_files(tmp_path) == [stale]
    assert live.exists() and remote.exists() and not stale.exists()


# ------------------------------------------------------------------------------ reproduction
def test_reproduce_collects_plots_and_compares(tiny, tmp_path: Path, cache: str) -> None:
    from agents.sweeps.reproduce import SWEEPS, read_summary, reproduce

    for name in SWEEPS:  # every sweep of the report is a valid sweep file
        load_sweep(ROOT / "configs" / "sweeps" / "repro" / f"{name}.yaml")
    # A tiny stand-in for the reduced-domain grid, then the report's collection and figures.
    runs = tmp_path / "runs"
    run_sweep(sweep_from_dict(tiny()), runs / "small_grid", workers=0, cache_dir=cache,
              progress=False, echo=lambda s: None)  # fmt: skip
    rows = reproduce(runs, tmp_path / "docs", only=["small_grid"], plots_only=True)
    assert len(rows) == 2 and {r["sweep"] for r in rows} == {"small_grid"}
    assert all(r["preset"] == "small" and str(r["reduced_domain"]) == "True" for r in rows)
    back = read_summary(tmp_path / "docs" / "reproduction_summary.csv")
    assert [r["omega"] for r in back] == [50.0, 125.0]
    assert "reduced domain" in back[0]["label"]
    figures = tmp_path / "docs" / "figures" / "reproduction"
    assert (figures / "mean_velocity_vs_paper.png").stat().st_size > 10_000
    assert (figures / "small_grid" / "displacement.png").is_file()


def test_basal_study_collects_both_rules_and_draws(
    tmp_path: Path, cache: str, tiny, quick_protocol
) -> None:
    from agents.sweeps.basal_study import BASAL_DIR, SWEEPS, basal_study

    for name in SWEEPS:  # every sweep of the study is a valid sweep file in the paper's box
        sweep = load_sweep(BASAL_DIR / f"{name}.yaml")
        assert sweep.preset == "paper"
    runs = tmp_path / "runs"
    for name, rule in (("grid_stop", "stop"), ("grid_coulomb", "coulomb")):
        run_sweep(sweep_from_dict(tiny(basal_rules=[rule], packing_basal_rule="coulomb")),
                  runs / name, workers=0, cache_dir=cache, progress=False,
                  echo=lambda s: None)  # fmt: skip
    docs = tmp_path / "docs"
    rows = basal_study(runs, docs, plots_only=True, packing_preset="small",
                       packing_protocol=quick_protocol, cache_dir=cache)  # fmt: skip
    assert sorted((r["basal_rule"], r["omega"]) for r in rows) == [
        ("coulomb", 50.0), ("coulomb", 125.0), ("stop", 50.0), ("stop", 125.0)
    ]
    assert all(r["dt"] == 3.2e-6 for r in rows)
    with open(docs / "basal_packings.csv", encoding="utf-8") as f:
        table = list(csv.DictReader(f))
    assert {t["basal_rule"] for t in table} == {"coulomb", "stop"}
    assert all(float(t["median_ratio"]) >= 0.0 for t in table)
    for name in ("v_vs_omega", "v_vs_phi", "v_vs_dt", "v_vs_F0", "trajectories", "packings"):
        assert (docs / "figures" / "basal" / f"{name}.png").stat().st_size > 5_000
    # a run whose file is gone keeps its committed row: the table is rewritten as it was
    summary = (docs / "basal_study_summary.csv").read_bytes()
    next((runs / "grid_stop").glob("*.h5")).unlink()
    basal_study(runs, docs, plots_only=True, packing_preset="small",
                packing_protocol=quick_protocol, cache_dir=cache)  # fmt: skip
    assert (docs / "basal_study_summary.csv").read_bytes() == summary


def test_basal_study_before_drive_points_have_intervals_over_packings(
    tmp_path: Path, cache: str, tiny
) -> None:
    """The coulomb_before_drive part: one row per point with its packings, CIs, figures; the
    first rules' tables are not touched when only its runs exist."""
    from agents.common.outputs import ReplaceError
    from agents.sweeps.basal_study import basal_study, main

    runs = tmp_path / "runs"
    run_sweep(sweep_from_dict(tiny(basal_rules=["coulomb_before_drive"], seeds=[0, 1],
                                   omegas=[20], packing_basal_rule="coulomb")),
              runs / "bd_contrast", workers=0, cache_dir=cache, progress=False,
              echo=lambda s: None)  # fmt: skip
    docs = tmp_path / "docs"
    basal_study(runs, docs, plots_only=True)
    assert not (docs / "basal_study_summary.csv").exists()
    with open(docs / "basal_bd_points.csv", encoding="utf-8") as f:
        points = list(csv.DictReader(f))
    assert len(points) == 1
    p = points[0]
    assert int(p["n_packings"]) == 2 and p["seeds"] == "0 1"
    v, lo, hi = (float(p[k]) for k in ("mean_velocity", "mean_velocity_lo", "mean_velocity_hi"))
    assert lo <= v <= hi
    assert 0.0 <= float(p["breakout_fraction_lo"]) <= float(p["breakout_fraction"]) <= 1.0
    for name in ("bd_contrast", "bd_v_vs_omega", "bd_bursts"):
        assert (docs / "figures" / "basal" / f"{name}.png").stat().st_size > 5_000
    with pytest.raises(SystemExit, match="no finished runs"):
        basal_study(tmp_path / "empty", docs, plots_only=True)
    # a committed points table of two points is not replaced by the one point of these runs:
    # every table is refused before anything is written
    lines = (docs / "basal_bd_points.csv").read_text().splitlines(keepends=True)
    (docs / "basal_bd_points.csv").write_text("".join([*lines, lines[-1]]))
    before = {p: p.read_bytes() for p in docs.rglob("*") if p.is_file()}
    assert main(["--plots-only", "--runs", str(runs), "--docs", str(docs)]) == 2
    assert {p: p.read_bytes() for p in docs.rglob("*") if p.is_file()} == before
    with pytest.raises(ReplaceError, match=r"basal_bd_points.csv: would be replaced by 1 row"):
        basal_study(runs, docs, plots_only=True)


def test_basal_study_keeps_committed_runs_whose_files_are_gone(
    tmp_path: Path, cache: str, tiny, capsys
) -> None:
    """The committed runs table is the record: a run whose file is not in the runs folder keeps
    its row, read back with its types, and the per-point statistics over the kept row equal
    those over its file; a new sweep's runs extend the tables; a figure of run series whose
    files are all gone is left as it is."""
    from agents.sweeps.basal_before_drive import add_energy_shares
    from agents.sweeps.basal_study import basal_study, read_runs_table

    def bd_runs(folder: Path, **kw) -> None:
        run_sweep(sweep_from_dict(tiny(basal_rules=["coulomb_before_drive"],
                                       packing_basal_rule="coulomb", **kw)),
                  folder, workers=0, cache_dir=cache, progress=False,
                  echo=lambda s: None)  # fmt: skip

    runs, docs = tmp_path / "runs", tmp_path / "docs"
    bd_runs(runs / "bd_contrast", omegas=[20], seeds=[0, 1])
    basal_study(runs, docs, plots_only=True)
    tables = ("basal_bd_runs.csv", "basal_bd_points.csv", "basal_bd_points.md")
    first = {name: (docs / name).read_bytes() for name in tables}
    # the committed cells read back as the run files' own values (numbers, booleans, None)
    for kept in read_runs_table(docs / "basal_bd_runs.csv"):
        own = {"sweep": "bd_contrast", **validate_run_file(runs / "bd_contrast" / kept["file"])}
        add_energy_shares([own], runs)
        assert isinstance(kept["time_capped"], bool) and isinstance(kept["mean_velocity"], float)
        assert kept["error"] is None and kept["dt"] == 3.2e-6
        for k, v in own.items():
            nan = isinstance(v, float) and math.isnan(v) and math.isnan(kept[k])
            assert v == kept[k] or nan or (v == "" and kept[k] is None), (k, v, kept[k])
    # one run file gone (its sweep's summary.csv still lists it): the same tables, byte for byte
    gone = sorted((runs / "bd_contrast").glob("*.h5"))[1]
    gone.unlink()
    capsys.readouterr()
    basal_study(runs, docs, plots_only=True)
    assert "basal_bd_runs.csv: 1 of its 2 rows kept as committed" in capsys.readouterr().out
    assert {name: (docs / name).read_bytes() for name in tables} == first
    # a fresh checkout with a new sweep's runs only: both old rows kept, the new run added
    bursts = (docs / "figures" / "basal" / "bd_bursts.png").read_bytes()
    fresh = tmp_path / "fresh"
    bd_runs(fresh / "bd_omega_more", omegas=[50], seeds=[0])
    basal_study(fresh, docs, plots_only=True)
    out = capsys.readouterr().out
    assert "basal_bd_runs.csv: 2 of its 2 rows kept as committed" in out
    assert "bd_bursts.png: none of its 2 runs has its file" in out
    assert [r["sweep"] for r in read_runs_table(docs / "basal_bd_runs.csv")] == [
        "bd_contrast", "bd_contrast", "bd_omega_more"
    ]
    with open(docs / "basal_bd_points.csv", encoding="utf-8") as f:
        points = list(csv.DictReader(f))
    assert [(p["omega"], p["n_packings"]) for p in points] == [("20.0", "2"), ("50.0", "1")]
    old_point = first["basal_bd_points.csv"].decode().splitlines()[1]
    assert (docs / "basal_bd_points.csv").read_text().splitlines()[1] == old_point
    assert (docs / "figures" / "basal" / "bd_bursts.png").read_bytes() == bursts
    # the same run in two sweeps whose grids overlap (one key): listed under each, counted once
    (fresh / "bd_omega").mkdir()
    for f in (fresh / "bd_omega_more").glob("*.h5"):
        shutil.copy(f, fresh / "bd_omega" / f.name)
    basal_study(fresh, docs, plots_only=True)
    assert len(read_runs_table(docs / "basal_bd_runs.csv")) == 4
    with open(docs / "basal_bd_points.csv", encoding="utf-8") as f:
        points = list(csv.DictReader(f))
    assert [(p["omega"], p["n_packings"]) for p in points] == [("20.0", "2"), ("50.0", "1")]


def test_basal_study_pairs_have_one_block_per_intruder_rule(
    tmp_path: Path, cache: str, tiny
) -> None:
    """One rule per body kind: grains under `stop`, the intruder under each of its rules; the
    runs and per-point tables name the intruder's rule, and no other table is written."""
    from agents.sweeps.basal_study import PAIR_INTRUDER_RULES, basal_study

    runs = tmp_path / "runs"
    run_sweep(sweep_from_dict(tiny(basal_rules=["stop"], omegas=[20], seeds=[0],
                                   intruder_basal_rules=list(PAIR_INTRUDER_RULES),
                                   packing_basal_rule="coulomb")),
              runs / "pair_contrast", workers=0, cache_dir=cache, progress=False,
              echo=lambda s: None)  # fmt: skip
    docs = tmp_path / "docs"
    basal_study(runs, docs, plots_only=True)
    assert not (docs / "basal_study_summary.csv").exists()
    assert not (docs / "basal_bd_runs.csv").exists()
    with open(docs / "basal_pair_runs.csv", encoding="utf-8") as f:
        runs_rows = list(csv.DictReader(f))
    assert sorted((r["basal_rule"], r["intruder_basal_rule"]) for r in runs_rows) == sorted(
        ("stop", rule) for rule in PAIR_INTRUDER_RULES
    )
    assert all(0.0 <= float(r["basal_share"]) <= 1.0 for r in runs_rows)
    with open(docs / "basal_pair_points.csv", encoding="utf-8") as f:
        points = list(csv.DictReader(f))
    assert [p["intruder_basal_rule"] for p in points] == list(PAIR_INTRUDER_RULES)
    assert all(int(p["n_packings"]) == 1 for p in points)
    text = (docs / "basal_pair_points.md").read_text()
    assert all(f"the intruder under `{rule}`" in text for rule in PAIR_INTRUDER_RULES)
    assert (docs / "figures" / "basal" / "pair_contrast.png").stat().st_size > 5_000


def test_wilson_and_t_intervals() -> None:
    """Wilson's interval at k = 0 of n has the closed form [0, z^2 / (n + z^2)]; the t interval
    of (1, 2, 3) is 2 +- t(0.975, 2) / sqrt(3) with t(0.975, 2) = 4.302653."""
    from agents.common.stats import mean_interval, wilson

    z2 = 1.959963984540054**2
    p, lo, hi = wilson(0, 3)
    assert (p, lo) == (0.0, 0.0) and hi == pytest.approx(z2 / (3 + z2), rel=1e-12)
    m, lo, hi = mean_interval([1.0, 2.0, 3.0])
    assert m == 2.0 and hi - m == pytest.approx(4.302653 / math.sqrt(3), rel=1e-6)


def test_a_sweep_without_results_is_not_summarised_as_the_paper(tiny) -> None:
    """Every packing failed: no row says which domain it was; the sweep's own specs do."""
    from agents.sweeps.sweep import format_summary

    sweep = sweep_from_dict(tiny())
    text = format_summary([], sweep, 100.0, [], expected=2, failed=2, reduced=True)
    assert "0 of 2 runs (2 failed)" in text and "REDUCED DOMAIN" in text
    assert "paper domain" not in text and "0 of 0" not in text and "no run finished" in text
