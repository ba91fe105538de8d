"""The report of the unknown-force board (agents.rl.force_leaderboard_report) on a small synthetic
CSV, and the BCa bootstrap interval it uses (agents.common.stats.bca_interval): a textbook case
with a known answer, the acceleration's closed form for the mean, and scipy's BCa."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from agents.common.stats import bca_interval, jackknife_acceleration
from agents.rl import force_entries as fe
from agents.rl import force_leaderboard_report as rep

#: Efron & Tibshirani (1993), Table 14.1: the spatial test scores A of 26 children; their Table
#: 14.2 gives, for the plug-in variance (171.5), the BCa 90% interval [115.8, 259.6] (B = 2000)
#: and the acceleration 0.061.
SPATIAL_A = [48, 36, 20, 29, 42, 42, 20, 42, 22, 41, 45, 14, 6, 0, 33, 28, 34, 4, 32, 24, 47, 41,
             24, 26, 30, 41]  # fmt: skip


def test_bca_on_the_textbook_case():
    x = np.array(SPATIAL_A, dtype=float)
    assert np.var(x) == pytest.approx(171.534, abs=1e-3)
    assert jackknife_acceleration(x, np.var) == pytest.approx(0.061, abs=5e-4)
    lo, hi = bca_interval(x, np.var, level=0.90, n_resamples=100_000, seed=1)
    assert lo == pytest.approx(115.8, abs=1.5) and hi == pytest.approx(259.6, abs=1.5)


def test_the_acceleration_of_the_mean_is_the_skewness_over_six():
    x = np.random.default_rng(3).exponential(size=40)
    d = x - x.mean()
    assert jackknife_acceleration(x) == pytest.approx((d**3).sum() / (6 * (d**2).sum() ** 1.5),
                                                      rel=1e-10)  # fmt: skip
    assert bca_interval(np.full(10, 0.25)) == (0.25, 0.25)
    assert all(math.isnan(v) for v in bca_interval([1.0]))


def test_bca_agrees_with_scipy():
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(5)
    for x in (rng.lognormal(size=30), rng.normal(0.02, 0.05, size=64)):
        mine = bca_interval(x, n_resamples=50_000, seed=0)
        ref = stats.bootstrap((x,), np.mean, method="BCa", n_resamples=50_000,
                              random_state=0).confidence_interval  # fmt: skip
        width = ref.high - ref.low
        assert mine[0] == pytest.approx(ref.low, abs=0.025 * width)
        assert mine[1] == pytest.approx(ref.high, abs=0.025 * width)


# ------------------------------------------------------------------------------ the report
VALIDATION = range(8, 24)
TEST = range(100, 116)


def _base(p: int, f: float) -> float:
    return 0.3 * f + 0.01 * math.sin(p)


def _rows(learned_gain: float = 0.02):
    """Rows of a board: the bar and robust schedule, a worse open loop, a 3-seed learned entry
    (its gain learned_gain, seed noise), its distillation, the zero action, the clairvoyant."""
    rng = np.random.default_rng(0)
    out = []

    def add(policy, family, kind, seed, p, f, value, identity=""):
        out.append({"policy": policy, "family": family, "kind": kind, "train_seed": seed,
                    "packing": p, "F0": f, "return": value, "env_id": fe.ENV_ID,
                    "split": fe.split_of(p), "identity": identity})  # fmt: skip

    for p in (*VALIDATION, *TEST):
        for f in fe.FORCES:
            b = _base(p, f)
            add("tuned_force_mixture", "open_loop", "schedule", "", p, f, b)
            add("harmonics", "open_loop", "schedule", "", p, f, b - 0.01)
            add("zero", "control", "zero_action", 0, p, f, b)
            add("clairvoyant", "reference", "clairvoyant", "", p, f, b + 0.04)
            for s in (0, 1, 2):
                add("tqc", "learned", "learned", s, p, f, b + learned_gain + rng.normal(0, 0.01),
                    "tqc ppo_50000_steps.zip steps 50000 deterministic (validation_best)")
                # the final checkpoints, reported too, never chosen
                add("tqc_final", "learned", "learned", s, p, f, b + 0.05,
                    "tqc model.zip steps 80000 deterministic")
                add("tqc_distilled", "control", "distilled", s, p, f, b + 0.01)
    return out


def _write(path, rows):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fe.ROW_FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def _seed_mean_diffs(rows, split):
    diffs = []
    for p in (TEST if split == "test" else VALIDATION):
        learned = np.mean([np.mean([r["return"] for r in rows if r["policy"] == "tqc"
                                    and r["packing"] == p and r["train_seed"] == s])
                           for s in (0, 1, 2)])  # fmt: skip
        bar = np.mean([r["return"] for r in rows
                       if r["policy"] == "tuned_force_mixture" and r["packing"] == p])
        diffs.append(learned - bar)
    return np.array(diffs)


def test_the_report_of_a_small_board(tmp_path):
    stats = pytest.importorskip("scipy.stats")
    rows = _rows()
    path = tmp_path / "board.csv"
    _write(path, rows)
    run = tmp_path / "tqc_s0"
    run.mkdir()
    curve = [{"steps": t, "mean": 0.3 + 1e-6 * t, "ci95": 0.01, "packings": 16,
              "wall_time_s": 0.1 * t} for t in (0, 25_000, 50_000)]  # fmt: skip
    (run / "validation_best.json").write_text(json.dumps({
        "steps": 50_000, "validation_mean": 0.35, "validation_ci95": 0.01, "final_steps": 50_000,
        "final_validation_mean": 0.35, "final_validation_ci95": 0.01, "wall_time_s": 5000.0,
        "wall_time_source": "progress.csv", "packings": list(VALIDATION), "forces": [0.5, 0.8, 1.5],
        "curve": curve}))  # fmt: skip
    out = tmp_path / "docs" / "board.md"
    text = rep.write_report(path, out, runs=[run], figures=tmp_path / "docs" / "figures",
                            n_boot=2000)  # fmt: skip
    assert out.read_text() == text
    # the bar and the learned entry are chosen on the validation packings
    assert "- The bar: `tuned_force_mixture` (the open_loop/closed_loop_rule entry" in text
    assert ("- The learned entry: `tqc` (the learned entry of best validation mean among those "
            "played at their runs' validation_best checkpoints; seeds 0, 1, 2)") in text
    assert "| `tqc_final` | learned | 0, 1, 2 | 16 |" in text
    # the primary endpoint: the seed mean's paired difference over the test packings
    d = _seed_mean_diffs(rows, "test")
    lo, hi = stats.t.interval(0.95, len(d) - 1, loc=d.mean(), scale=stats.sem(d))
    blo, bhi = bca_interval(d, n_resamples=2000, seed=0)
    assert (f"| `tqc` - `tuned_force_mixture` | {d.mean():+.4f} | [{lo:+.4f}, {hi:+.4f}] | "
            f"[{blo:+.4f}, {bhi:+.4f}] | 16 |") in text
    assert "over the test packings 100-163" in text and "Not yet played" not in text
    assert "**`tqc` beats the bar** `tuned_force_mixture`: both 95% intervals lie above zero." \
        in text
    assert "`tqc` - `tqc_distilled`" in text and "seed 2 - `tuned_force_mixture`" in text
    assert f"takes {d.mean() / 0.04:.2f} of the clairvoyant gain" in text
    assert "`zero` (action 0 in the residual mode) against `tuned_force_mixture`: **equal to " \
           "the bit** on 96 of 96 common episodes" in text  # fmt: skip
    assert (tmp_path / "docs" / "figures" / "unknown_force_curve_tqc_s0.png").is_file()
    assert "![validation curve of tqc_s0](figures/unknown_force_curve_tqc_s0.png)" in text
    # a learned entry without a gain does not beat the bar
    _write(path, _rows(learned_gain=0.0))
    assert "**`tqc` does not beat the bar**" in rep.write_report(path, out, n_boot=500)


def test_the_report_refuses_other_envs_and_missing_forces(tmp_path):
    rows = [r for r in _rows() if r["packing"] in (8, 9)]
    path = tmp_path / "board.csv"
    _write(path, [*rows, {**rows[0], "env_id": "GranularIntruder-v1", "packing": 10}])
    with pytest.raises(ValueError, match=r"1 rows of env \['GranularIntruder-v1'\]; this board is "
                                         r"GranularIntruderUnknownForce-v0 only"):  # fmt: skip
        rep.write_report(path, tmp_path / "r.md")
    gap = [r for r in rows if not (r["policy"] == "tqc" and r["train_seed"] == 1
                                   and r["packing"] == 9 and r["F0"] == 1.5)]  # fmt: skip
    _write(path, gap)
    with pytest.raises(ValueError, match=r"entry 'tqc' \(train_seed 1\) packing 9 lacks F0 = "
                                         r"1.5 N; every packing is played under the three"):
        rep.write_report(path, tmp_path / "r.md")
    assert not (tmp_path / "r.md").exists()
    _write(path, rows)
    with pytest.raises(ValueError, match=r"--bar: no entry 'nope'"):
        rep.write_report(path, tmp_path / "r.md", bar="nope")
    # validation rows only: the endpoint is shown as a check, labelled so
    text = rep.write_report(path, tmp_path / "r.md", n_boot=200)
    assert "Not yet played on the test packings" in text and "(validation) **`tqc`" in text
