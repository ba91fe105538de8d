"""The headroom report of the unknown-medium task (agents.rl.medium_headroom): the paired gain
of the medium's own schedule over the robust one, per medium and pooled, against scipy's t
interval, and the report written with its figure from an episodes CSV."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from scipy import stats

from agents.rl import medium_headroom as mh


def _rows(rng):
    rows = []
    for phi in mh.conditions():
        for k in range(8, 14):
            base = rng.normal(0.4, 0.05)
            for pol, shift in (("tuned_mixture", 0.0), (f"tuned_phi_{phi:g}", 0.02 + 0.01 * k),
                               ("constant_push", -0.1)):  # fmt: skip
                rows.append({"policy": pol, "family": "schedule", "packing": k,
                             "packing_fraction": phi, "return": base + shift,
                             "mean_velocity": 0.05, "waveform": "triangle", "omega": 300.0,
                             "amplitude_deg": 30.0, "bias_deg": 0.0})  # fmt: skip
    return rows


def _write_csv(path, rows) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=mh.FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def test_the_headroom_is_the_paired_t_interval_per_medium_and_pooled():
    rows = _rows(np.random.default_rng(0))
    out = mh.headroom(rows, mh.conditions())
    diffs = np.array([0.02 + 0.01 * k for k in range(8, 14)])
    ci = stats.t.interval(0.95, len(diffs) - 1, loc=diffs.mean(), scale=stats.sem(diffs))
    for h in out[:-1]:
        assert h["n"] == 6 and h["gain"] == pytest.approx(diffs.mean())
        assert h["gain"] - h["half"] == pytest.approx(ci[0])
    pooled = np.tile(diffs, 3)
    assert out[-1]["n"] == 18 and out[-1]["gain"] == pytest.approx(pooled.mean())
    lo = stats.t.interval(0.95, 17, loc=pooled.mean(), scale=stats.sem(pooled))[0]
    assert out[-1]["gain"] - out[-1]["half"] == pytest.approx(lo)


def test_the_report_is_written_with_its_figure(tmp_path):
    rows = _rows(np.random.default_rng(1))
    path = tmp_path / "episodes.csv"
    _write_csv(path, rows)
    text = mh.report(path, tmp_path / "report.md", tmp_path / "no-search",
                     tmp_path / "fig" / "headroom.png")  # fmt: skip
    assert (tmp_path / "fig" / "headroom.png").stat().st_size > 1000
    assert "![returns by medium](fig/headroom.png)" in text
    assert "| mixture (pooled) | +0.125 ± " in text
    with pytest.raises(ValueError, match="no episodes"):
        mh.report(tmp_path / "missing.csv", tmp_path / "r.md", tmp_path, tmp_path / "f.png")


def test_a_report_written_elsewhere_draws_its_figure_beside_it(tmp_path):
    """Without a figure path the figure goes to figures/ beside the report (for the committed
    report, the committed figure); before, it always replaced docs/figures' one, whatever the
    report's own folder."""
    committed = mh.FIGURE.read_bytes()
    path = tmp_path / "episodes.csv"
    _write_csv(path, _rows(np.random.default_rng(1))[:6])
    try:
        text = mh.report(path, tmp_path / "report.md", tmp_path / "no-search")
    finally:  # a failure leaves docs/ as committed
        replaced = mh.FIGURE.read_bytes() != committed
        if replaced:
            mh.FIGURE.write_bytes(committed)
    assert not replaced
    assert (tmp_path / "figures" / mh.FIGURE.name).stat().st_size > 1000
    assert f"![returns by medium](figures/{mh.FIGURE.name})" in text


def test_the_report_shows_the_bars_paired_with_the_robust_schedule(tmp_path):
    rows = _rows(np.random.default_rng(2))
    for r in [r for r in rows if r["policy"] == "tuned_mixture"]:
        rows.append({**r, "policy": "feedback_rule", "family": "feedback_rule",
                     "return": r["return"] + 0.004 * (r["packing"] - 8)})  # fmt: skip
    path = tmp_path / "episodes.csv"
    _write_csv(path, rows)
    text = mh.report(path, tmp_path / "report.md", tmp_path / "no-search",
                     tmp_path / "fig" / "headroom.png")  # fmt: skip
    d = np.tile(0.004 * np.arange(6), 3)
    half = stats.t.ppf(0.975, d.size - 1) * stats.sem(d)
    assert "## Bars a learner must clear" in text
    assert f"| `feedback_rule` | +{d.mean():.3f} ± {half:.3f} |" in text
    assert "closed-loop rule on a triangle" in text
    assert "| `harmonics` |" not in text  # a bar without rows has no row


def test_the_band_probe_section_pairs_each_schedule_with_the_robust_one(tmp_path):
    rows = [r for r in _rows(np.random.default_rng(3)) if r["packing_fraction"] == 0.79]
    probe = [{**r, "packing_fraction": 0.76} for r in rows]
    for name, rs in (("episodes.csv", _rows(np.random.default_rng(3))),
                     ("unknown_medium_band_probe_episodes.csv", probe)):  # fmt: skip
        _write_csv(tmp_path / name, rs)
    text = mh.report(tmp_path / "episodes.csv", tmp_path / "report.md", tmp_path / "no-search",
                     tmp_path / "headroom.png")  # fmt: skip
    assert "## A wider band? The same schedules in other media" in text
    line = next(ln for ln in text.splitlines() if ln.startswith("| `constant_push` | "))
    assert line.endswith("| -0.100 ± 0.000 |")  # the push is 0.1 below the robust schedule


def test_replay_keys_episodes_by_force_too(tmp_path):
    """Episodes under another F0 are new rows, not replays of the task's; a rerun plays nothing."""
    from types import SimpleNamespace

    played = []

    def play(_player, packings, kwargs):
        played.append((kwargs.get("F0", mh.TASK_F0), tuple(packings)))
        return [{"packing": k, "return": 0.1 * kwargs.get("F0", mh.TASK_F0), "mean_velocity": 0.0,
                 "progress_per_energy": 0.0, "outcome": "time_limit", "net_progress": 0.0,
                 "episode_time": 0.5, "total_positive_work": 0.0, "total_charged_energy": 0.0,
                 "total_dissipated_energy": 0.0, "resting_power": 0.0, "elapsed_steps": 250,
                 "F0": kwargs.get("F0", mh.TASK_F0)} for k in packings]  # fmt: skip

    sched = SimpleNamespace(waveform="triangle", omega=100.0, amplitude=0.5, bias=0.0)
    entries = [("tuned_mixture", "schedule", sched, play)]
    csv_path = tmp_path / "force.csv"
    media = [{"packing_fraction": 0.8, "F0": f} for f in (0.5, 1.5)]
    assert mh.replay(entries, media, packings=[8, 9], csv=csv_path, verbose=False) == 4
    assert played == [(0.5, (8, 9)), (1.5, (8, 9))]
    rows = mh.read_rows(csv_path)
    assert sorted((mh.row_force(r), int(r["packing"])) for r in rows) == [
        (0.5, 8), (0.5, 9), (1.5, 8), (1.5, 9)]
    assert mh.replay(entries, media, packings=[8, 9], csv=csv_path, verbose=False) == 0
    assert mh.row_force({"F0": ""}) == mh.TASK_F0  # rows written before F0 was recorded
