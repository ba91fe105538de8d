"""The closed-loop bar (agents.rl.feedback_rule): its law checked by hand on observations, the
zero-gain rule playing exactly the open-loop triangle's episodes, the box map, and the
leaderboard's search running on it (resumable trials of the six gains)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.common.outputs import read_rows
from agents.rl import feedback_rule as fr
from agents.rl import leaderboard as lb
from undulate_env import Schedule

FAST = {"max_episode_steps": 3}


def _obs(vx: float, up: float, down: float, n: int = 15) -> np.ndarray:
    o = np.zeros(n, dtype=np.float32)
    o[1] = vx / 0.1  # velocity_scale 0.1
    o[7 + 1], o[7 + 2], o[7 + 3] = up, 0.0, 0.0
    o[7 + 5], o[7 + 6], o[7 + 7] = 0.0, down, 0.0
    o[7 + 0] = o[7 + 4] = 5.0  # ahead and behind: not part of the lateral imbalance
    return o


def test_the_law_by_hand():
    rule = fr.FeedbackRule(omega=100.0, amplitude=0.3, bias=0.05, swing_boost=0.4,
                           slow_speed=0.04, lateral_gain=-0.2)  # fmt: skip
    dt = 0.002
    for k, vx, up, down in ((0, 0.0, 1.0, 3.0), (7, 0.01, 2.0, 0.0), (30, 0.08, 1.0, 1.0)):
        t = (k + 0.5) * dt
        w = (2 / math.pi) * math.asin(math.sin(100.0 * t))
        swing = min(0.3 + 0.4 * max(0.0, 1 - vx / 0.04), math.pi / 2)
        lat = (up - down) / (up + down + 1e-9)
        want = 0.05 - 0.2 * lat + swing * w
        got = rule.angles(k, _obs(vx, up, down), dt, 0.1)
        assert got.shape == (1,) and got[0] == pytest.approx(want, rel=1e-6)
    # with x in the observation everything moves by one slot
    o = np.concatenate([[0.3], _obs(0.0, 1.0, 3.0)]).astype(np.float32)
    assert rule.angles(0, o, dt, 0.1, offset=1)[0] == pytest.approx(
        rule.angles(0, _obs(0.0, 1.0, 3.0), dt, 0.1)[0])


def test_gains_out_of_the_box_are_refused_by_name():
    with pytest.raises(ValueError, match="slow_speed"):
        fr.FeedbackRule(omega=100.0, amplitude=0.3, slow_speed=0.0)
    with pytest.raises(ValueError, match="lateral_gain"):
        fr.FeedbackRule(omega=100.0, amplitude=0.3, lateral_gain=float("nan"))


def test_the_box_map_round_trips_a_triangle_with_zero_gains():
    s = Schedule(omega=403.3, amplitude=0.4468, bias=0.0018, waveform="triangle")
    rule = fr.rule_from_params(fr.params_of_schedule(s))
    assert rule.omega == pytest.approx(s.omega) and rule.amplitude == pytest.approx(s.amplitude)
    assert rule.bias == pytest.approx(s.bias, abs=1e-12)
    assert rule.swing_boost == 0.0 and rule.lateral_gain == pytest.approx(0.0, abs=1e-12)


def test_with_zero_gains_the_rule_plays_the_open_loop_triangle_exactly():
    s = Schedule(omega=300.0, amplitude=0.45, bias=0.0, waveform="triangle")
    rule = fr.FeedbackRule(omega=300.0, amplitude=0.45)
    kw = {**FAST, "max_episode_steps": 12}
    a = lb.run_schedules([s, s], [0, 1], kw)
    b = fr.play_rule(rule, [0, 1], kw)
    assert [x["return"] for x in a] == [y["return"] for y in b]
    # a live boost changes the episode (the observation is read)
    c = fr.play_rule(fr.FeedbackRule(omega=300.0, amplitude=0.45, swing_boost=1.0,
                                     slow_speed=0.2), [0, 1], kw)  # fmt: skip
    assert [x["return"] for x in a] != [y["return"] for y in c]


def test_the_search_tunes_the_six_gains_over_the_media_and_resumes(tmp_path):
    out = tmp_path / "rule"
    conds = fr.task_conditions()[:2]
    kw = {"packings": [0], "workers": 0, "env_kwargs": FAST, "verbose": False,
          "conditions": conds, "family": fr.RULE_FAMILY}  # fmt: skip
    lb.tune(out, trials=2, **kw)
    best = lb.tune(out, trials=3, **kw)
    rows = read_rows(out / "trials.csv")
    assert sorted({int(r["trial"]) for r in rows}) == [0, 1, 2] and len(rows) == 3 * len(conds)
    assert {f"u_{g}" for g in fr.RULE_BOUNDS} <= set(rows[0])
    assert set(best["schedule"]) >= set(fr.RULE_BOUNDS)
    fr.FeedbackRule.from_dict(best["schedule"])  # the best is a valid rule
    with pytest.raises(ValueError, match="x0"):
        lb.tune(tmp_path / "bad", trials=1, x0={"u_omega": 0.5}, **kw)


def test_evaluate_refuses_the_test_packings(tmp_path):
    with pytest.raises(ValueError, match="100-163"):
        fr.evaluate(tmp_path, packings=[8, 100], csv=tmp_path / "e.csv")


def test_the_gain_pairs_rows_by_medium_and_packing():
    rows = []
    for phi in (0.79, 0.8, 0.805):
        for k in range(8, 12):
            rows.append({"policy": "tuned_mixture", "packing_fraction": phi, "packing": k,
                         "return": 0.3 + 0.01 * k})  # fmt: skip
            rows.append({"policy": fr.POLICY, "packing_fraction": phi, "packing": k,
                         "return": 0.3 + 0.01 * k + (0.02 if phi == 0.79 else 0.0)})  # fmt: skip
    g = fr.gain_over_bar(rows)
    assert g["0.79"][0] == pytest.approx(0.02) and g["0.79"][2] == 4
    assert g["0.8"][0] == pytest.approx(0.0, abs=1e-12)
    assert g["pooled"][0] == pytest.approx(0.02 / 3) and g["pooled"][2] == 12
