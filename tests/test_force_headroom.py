"""The force headroom study (agents.rl.force_headroom): the paired gain of each force's own
schedule over the force mixture's, per force and pooled, against scipy's t interval, and the
report written from an episodes CSV; the search at the preset's F0 is the unknown-medium one."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from scipy import stats

from agents.rl import force_headroom as fh
from agents.rl import medium_headroom as mh


def _rows(rng):
    rows = []
    for f in fh.FORCES:
        for k in range(8, 14):
            base = rng.normal(0.3 * f, 0.05)
            for pol, shift in ((fh.ROBUST, 0.0), (f"tuned_F0_{f:g}", 0.01 * k),
                               (fh.MEDIUM_ROBUST, -0.02)):  # fmt: skip
                rows.append({"policy": pol, "family": "schedule", "packing": k, "F0": f,
                             "packing_fraction": fh.PHI, "return": base + shift,
                             "mean_velocity": 0.02, "waveform": "sine", "omega": 300.0,
                             "amplitude_deg": 30.0, "bias_deg": 0.0})  # fmt: skip
    return rows


def test_the_gain_is_paired_per_force_and_pooled(tmp_path):
    rows = _rows(np.random.default_rng(0))
    gains = mh.gain_over_robust(rows, lambda f: f"tuned_F0_{f:g}", fh.FORCES, key="F0",
                                robust=fh.ROBUST)  # fmt: skip
    diffs = np.array([0.01 * k for k in range(8, 14)])
    lo = stats.t.interval(0.95, 5, loc=diffs.mean(), scale=stats.sem(diffs))[0]
    for f in fh.FORCES:
        m, h, n = gains[f"{f:g}"]
        assert n == 6 and m == pytest.approx(diffs.mean()) and m - h == pytest.approx(lo)
    assert gains["pooled"][2] == 18
    path = tmp_path / "episodes.csv"
    with open(path, "w", newline="") as fh_:
        w = csv.DictWriter(fh_, fieldnames=mh.FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    text = fh.report(path, tmp_path / "report.md", tmp_path / "no-search",
                     tmp_path / "no-probe.csv")  # fmt: skip
    assert "First look" not in text
    assert f"| pooled | {gains['pooled'][0]:+.3f} ± " in text
    assert "| 0.5 | +0.105 ± " in text and "| -0.020 ± 0.000 |" in text
    assert (tmp_path / "report.md").read_text() == text


def test_the_preset_force_reads_the_unknown_medium_search(tmp_path):
    assert fh.search_dir(tmp_path, 0.8) == mh.SEARCH_DIR / "phi_0.8"
    assert fh.search_dir(tmp_path, 1.5) == tmp_path / "F0_1.5"
    assert fh.search_dir(tmp_path, None) == tmp_path / "mixture"
    with pytest.raises(ValueError, match="100-163"):
        fh.evaluate(tmp_path, packings=[8, 100], csv=tmp_path / "x.csv", verbose=False)


def test_the_probe_alone_is_reported_against_the_medium_robust_schedule(tmp_path):
    rows = [r for r in _rows(np.random.default_rng(2)) if r["policy"] != fh.ROBUST]
    probe = tmp_path / "probe.csv"
    with open(probe, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=mh.FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    text = fh.report(tmp_path / "none.csv", tmp_path / "r.md", tmp_path / "no-search", probe)
    assert "First look" in text and "Headroom of a force-aware" not in text
    # tuned_F0_* beat the medium's robust schedule by 0.02 + 0.01 k on packings 8-13
    assert "| +0.125 ± " in text
    with pytest.raises(ValueError, match="no episodes"):
        fh.report(tmp_path / "none.csv", tmp_path / "r.md", tmp_path, tmp_path / "none2.csv")
