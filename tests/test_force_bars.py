"""The bars of agents.rl.medium_bars on the unknown-force task: its media are the registered
task's, its start is the force study's robust sine, whose rule with zero gains (and whose
harmonic start) is that sine to the bit; a search starts there in its own folder and plays the
robust schedule's episodes as its trial 0; its rows pair with ``tuned_force_mixture`` in the
bars' report, the force study's report and the unknown-force section of docs/feedback_value.md."""

from __future__ import annotations

import csv
import dataclasses
import json
import math

import numpy as np
import pytest

from agents.common.outputs import read_rows
from agents.common.stats import mean_ci
from agents.rl import feedback_report as fb
from agents.rl import force_headroom as fh
from agents.rl import leaderboard as lb
from agents.rl import medium_bars as mb
from agents.rl.medium_headroom import FIELDS
from undulate_env.schedules import HALF_PI, Schedule

FORCES = (0.5, 0.8, 1.5)
#: Short episodes from rest keep the env tests fast (both sides of a comparison alike).
FAST = {"max_episode_steps": 3, "warmup_time": 0.0}


def _start() -> Schedule:
    return mb.start_schedule(mb.TASKS["unknown_force"].start)


def test_the_force_task_plays_the_registered_media_from_the_robust_sine():
    assert mb.task_conditions("unknown_force") == [
        {"packing_fraction": 0.8, "F0": f, "packing_fraction_reference": 0.8,
         "observation_force_reference": 0.8} for f in FORCES]  # fmt: skip
    assert mb.task_values("unknown_force") == FORCES
    s = _start()
    assert s.waveform == "sine" and s.omega == pytest.approx(359.5, abs=0.1)
    assert math.degrees(s.amplitude) == pytest.approx(24.3, abs=0.05)
    assert math.degrees(s.bias) == pytest.approx(3.9, abs=0.05)
    base = (s.omega, s.amplitude, s.bias, s.waveform)
    for name, bar in mb.BARS.items():  # each family's start is (near) the robust schedule
        policy = bar.family_at(*base).policy(bar.start(*base))
        assert policy.omega == pytest.approx(s.omega) and policy.bias == pytest.approx(s.bias)
        if name != "harmonics":
            assert policy.waveform == "sine" and policy.amplitude == pytest.approx(s.amplitude)
    gains = mb.BARS["feedback_gains"].family_at(*base).policy(mb.gains_start(*base))
    assert (gains.omega, gains.amplitude, gains.bias) == base[:3]
    assert gains.swing_boost == 0.0 and gains.lateral_gain == 0.0


def test_with_zero_gains_the_sine_rule_is_the_robust_schedule_to_the_bit():
    """For every control interval of an episode and any observation, the zero-gain rule's
    action is the schedule's, and the harmonic start is the sine; a square is refused."""
    s = _start()
    rule = mb.FeedbackRule(omega=s.omega, amplitude=s.amplitude, bias=s.bias, waveform="sine")
    obs = np.random.default_rng(0).normal(size=(6, 15)) * 3.0
    dt = 0.002
    for k in range(250):
        got = (rule.angles(k, obs, dt, 0.1) / HALF_PI).astype(np.float32)
        assert (got == np.float32(s.action_at_step(k, dt))).all(), k
    h = mb.HarmonicSchedule.of_base(s.omega, s.amplitude, s.bias, "sine")
    assert (h.a1, h.a2, h.a3) == (s.amplitude, 0.0, 0.0)
    assert all(h.action_at_step(k, dt) == s.action_at_step(k, dt) for k in range(250))
    assert mb.HarmonicSchedule.of_base(300.0, 0.4, 0.0) == mb.HarmonicSchedule.of_triangle(
        300.0, 0.4, 0.0)
    with pytest.raises(ValueError, match="sine or a triangle"):
        mb.HarmonicSchedule.of_base(300.0, 0.4, 0.0, "square")


def test_the_start_must_be_a_sine_or_a_triangle(tmp_path):
    f = tmp_path / "best.json"
    f.write_text(json.dumps({"schedule": Schedule(omega=300.0, amplitude=0.4,
                                                  waveform="square").as_dict()}))  # fmt: skip
    with pytest.raises(ValueError, match="sine or a triangle"):
        mb.search("feedback_rule", tmp_path / "out", trials=1, start=f, task="unknown_force")
    with pytest.raises(ValueError, match="task"):
        mb.search("feedback_rule", tmp_path / "out", trials=1, task="bogus")


def test_a_force_search_starts_at_the_robust_sine_in_its_own_folder(tmp_path, monkeypatch):
    """``search --task unknown_force --bar feedback_gains`` with its defaults: the force study's
    robust schedule is the start and trial 0, whose episodes under each force are the robust
    schedule's as the force study played them (v1 at that F0) to the bit; the search and the
    evaluation's rows go to the task's folder and CSV, keyed by F0, resumed by key."""
    task = dataclasses.replace(mb.TASKS["unknown_force"], search_root=tmp_path,
                               episodes_csv=tmp_path / "episodes.csv")  # fmt: skip
    monkeypatch.setitem(mb.TASKS, "unknown_force", task)
    conditions = mb.task_conditions
    monkeypatch.setattr(mb, "task_conditions", lambda name="unknown_medium": [
        {**c, **FAST} for c in conditions(name)][::2])  # 0.5 and 1.5 N
    best = mb.search("feedback_gains", trials=1, packings=[0], task="unknown_force",
                     verbose=False)  # fmt: skip
    s = _start()
    rule = mb.FeedbackRule.from_dict(best["schedule"])
    assert (rule.omega, rule.amplitude, rule.bias, rule.waveform) == (
        s.omega, s.amplitude, s.bias, "sine")
    rows = read_rows(tmp_path / "feedback_gains" / "trials.csv")
    assert sorted(float(r["F0"]) for r in rows) == [0.5, 1.5]
    for r in rows:  # force_headroom's episodes: v1 at (0.80, F0), the schedule's actions
        want = lb.run_schedules([s], [0], {"packing_fraction": 0.8, "F0": float(r["F0"]),
                                           **FAST})[0]["return"]  # fmt: skip
        assert float(r["return"]) == want
    assert mb.evaluate("feedback_gains", packings=[0], task="unknown_force", verbose=False) == 2
    ep = read_rows(task.episodes_csv)
    assert {(r["policy"], r["family"], r["waveform"], float(r["F0"]), float(r["packing_fraction"]))
            for r in ep} == {("feedback_gains", "feedback_gains", "sine", f, 0.8)
                             for f in (0.5, 1.5)}  # fmt: skip
    assert {float(r["return"]) for r in ep} == {float(r["return"]) for r in rows}
    assert mb.evaluate("feedback_gains", packings=[0], task="unknown_force", verbose=False) == 0


def _row(policy: str, f: float, k: int, ret: float) -> dict:
    family = policy if policy in mb.BARS else "schedule"
    return {"policy": policy, "family": family, "packing": k, "F0": f,
            "packing_fraction": 0.8, "return": ret, "mean_velocity": 0.02,
            "waveform": "harmonics" if policy == "harmonics" else "sine", "omega": 360.0,
            "amplitude_deg": 24.3, "bias_deg": 3.9}  # fmt: skip


def _write(path, rows, fields=None) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(fields or rows[0]), extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def _headroom_rows() -> list[dict]:
    rng = np.random.default_rng(3)
    rows = []
    for f in FORCES:
        for k in range(8, 14):
            base = rng.normal(0.3 * f, 0.05)
            for pol, shift in (("tuned_force_mixture", 0.0), (f"tuned_F0_{f:g}", 0.01),
                               ("feedback_rule", 0.02 if f == 1.5 else 0.0),
                               ("harmonics", 0.003 * k)):  # fmt: skip
                rows.append(_row(pol, f, k, base + shift))
    return rows


def test_the_reports_pair_the_force_bars_with_the_force_mixture(tmp_path):
    rows = _headroom_rows()
    lines = mb.report_lines(rows, "unknown_force")
    assert "feedback_rule     1.5: +0.0200 +- 0.0000 (6 pairs)" in lines
    assert "feedback_rule     0.5: +0.0000 +- 0.0000 (6 pairs)" in lines
    assert any(x.startswith("feedback_rule  pooled: +0.0067 +- ") and "(18 pairs)" in x
               for x in lines)  # fmt: skip
    assert not any(x.startswith("feedback_gains") for x in lines)  # no rows: skipped
    path = tmp_path / "episodes.csv"
    _write(path, rows, FIELDS)
    text = fh.report(path, tmp_path / "report.md", tmp_path / "search", tmp_path / "none.csv")
    assert "## Bars a learner must clear" in text and "the sine wave with a swing boost" in text
    assert ("| bar | gain over `tuned_force_mixture`, pooled | F0 = 0.5 N | F0 = 0.8 N | "
            "F0 = 1.5 N | pairs | search |") in text
    m, h, _ = mean_ci([0.0] * 12 + [0.02] * 6)
    assert f"| `feedback_rule` | +{m:.3f} ± {h:.3f} | +0.000 ± 0.000 | +0.000 ± 0.000 | " \
           "+0.020 ± 0.000 | 18 |" in text
    assert "closed-loop rule on a sine" in text and "`feedback_gains` |" not in text


def test_the_feedback_report_section_of_the_force_task(tmp_path):
    """Without the oracle's CSV it says so; with it, the oracle's gain over its bar and its
    null, the bar's episodes against the force study's of the same force and packing; the bars
    with rows only."""
    assert fb._task_section(tmp_path, "unknown_force") == []  # no headroom study: no section
    head = _headroom_rows()
    _write(tmp_path / "unknown_force_headroom_episodes.csv", head)
    text = " ".join(fb._task_section(tmp_path, "unknown_force"))
    assert "## On the unknown-force task" in text and "gains +0.010 ± 0.000 over" in text
    assert "F0 = 1.5 N +0.010 ± 0.000" in text
    assert "The oracle on this task** is not measured yet" in text
    assert "the sine wave plus a swing boost" in text and "per force: 0.5 N +0.000" in text
    assert "`docs/force_search/feedback_rule/best.json`" in text
    assert "wider open loop" in text.lower() and "three feedback gains alone" not in text
    oracle = []
    for k in range(8, 14):
        f = FORCES[k % 3]
        bar = next(r["return"] for r in head if r["policy"] == "tuned_force_mixture"
                   and r["F0"] == f and r["packing"] == k)  # fmt: skip
        for pol, shift in (("tuned_best", 0.0), ("oracle_r50_k3", 0.05 + 0.01 * k),
                           ("oracle_null_r50_k3", 0.05)):  # fmt: skip
            oracle.append({"policy": pol, "packing": k, "packing_fraction": 0.8, "F0": f,
                           "return": bar + shift})  # fmt: skip
    _write(tmp_path / "feedback_value_unknown_force_episodes.csv", oracle)
    text = " ".join(fb._task_section(tmp_path, "unknown_force"))
    m, h, _ = mean_ci([0.05 + 0.01 * k for k in range(8, 14)])
    assert f"gain over the bar +{m:.3f} ± {h:.3f}" in text and "not measured" not in text
    assert "under the force that `reset(seed=k)` draws (2 at 0.5 N, 2 at 0.8 N, 2 at 1.5 N)" \
           in " ".join(text.split())
    assert "`tuned_force_mixture` episodes under the same force to 0.0e+00 in return (6 " \
           "shared)" in " ".join(text.split())
    # rows collected before the drawn F0 was a column: the gains, without the pairing by force
    _write(tmp_path / "feedback_value_unknown_force_episodes.csv",
           [{k: v for k, v in r.items() if k != "F0"} for r in oracle])
    text = " ".join(" ".join(fb._task_section(tmp_path, "unknown_force")).split())
    assert f"gain over the bar +{m:.3f} ± {h:.3f}" in text and "run collect again" in text
    assert "shared)" not in text
