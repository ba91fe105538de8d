"""The bars of the unknown-medium task (agents.rl.medium_bars): the closed-loop rule's law checked
by hand on observations, the zero-gain rule playing exactly the open-loop triangle's episodes, the
harmonic schedule against the triangle's Fourier series, the box maps, and the leaderboard's
search running on each bar (resumable trials). Their unknown-force twins: test_force_bars.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.common.outputs import read_rows
from agents.rl import leaderboard as lb
from agents.rl import medium_bars as mb
from agents.rl import medium_headroom as mh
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
    rule = mb.FeedbackRule(omega=100.0, amplitude=0.3, bias=0.05, swing_boost=0.4,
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
        mb.FeedbackRule(omega=100.0, amplitude=0.3, slow_speed=0.0)
    with pytest.raises(ValueError, match="lateral_gain"):
        mb.FeedbackRule(omega=100.0, amplitude=0.3, lateral_gain=float("nan"))
    with pytest.raises(ValueError, match="waveform"):
        mb.FeedbackRule(omega=100.0, amplitude=0.3, waveform="square")


def test_the_saved_medium_rules_still_load_as_triangles():
    """The rule's waveform defaults to the triangle: the medium task's saved bests (written
    before the rule had a sine) load as the rules they were."""
    import json

    for bar in ("feedback_rule", "feedback_gains"):
        d = json.loads((mb.SEARCH_ROOT / bar / "best.json").read_text())["schedule"]
        assert mb.FeedbackRule.from_dict(d).waveform == "triangle"
        assert mb.FeedbackRule.from_dict({k: v for k, v in d.items()
                                          if k != "waveform"}).waveform == "triangle"  # fmt: skip


def test_the_box_map_round_trips_a_triangle_with_zero_gains():
    s = Schedule(omega=403.3, amplitude=0.4468, bias=0.0018, waveform="triangle")
    rule = mb.rule_from_params(mb.BARS["feedback_rule"].start(s.omega, s.amplitude, s.bias))
    assert rule.omega == pytest.approx(s.omega) and rule.amplitude == pytest.approx(s.amplitude)
    assert rule.bias == pytest.approx(s.bias, abs=1e-12)
    assert rule.swing_boost == 0.0 and rule.lateral_gain == pytest.approx(0.0, abs=1e-12)


def test_with_zero_gains_the_rule_plays_the_open_loop_triangle_exactly():
    s = Schedule(omega=300.0, amplitude=0.45, bias=0.0, waveform="triangle")
    rule = mb.FeedbackRule(omega=300.0, amplitude=0.45)
    kw = {**FAST, "max_episode_steps": 12}
    a = lb.run_schedules([s, s], [0, 1], kw)
    b = mb.play_rule(rule, [0, 1], kw)
    assert [x["return"] for x in a] == [y["return"] for y in b]
    # a live boost changes the episode (the observation is read)
    c = mb.play_rule(mb.FeedbackRule(omega=300.0, amplitude=0.45, swing_boost=1.0,
                                     slow_speed=0.2), [0, 1], kw)  # fmt: skip
    assert [x["return"] for x in a] != [y["return"] for y in c]


@pytest.mark.parametrize("bar", sorted(mb.BARS))
def test_the_search_tunes_a_bar_over_the_media_and_resumes(tmp_path, bar):
    out = tmp_path / bar
    conds = mb.task_conditions()[:2]
    b = mb.BARS[bar]
    kw = {"packings": [0], "workers": 0, "env_kwargs": FAST, "verbose": False,
          "conditions": conds, "family": b.family}  # fmt: skip
    lb.tune(out, trials=2, **kw)
    best = lb.tune(out, trials=3, **kw)
    rows = read_rows(out / "trials.csv")
    assert sorted({int(r["trial"]) for r in rows}) == [0, 1, 2] and len(rows) == 3 * len(conds)
    assert set(b.family.x0) <= set(rows[0])
    b.kind.from_dict(best["schedule"])  # the best is a valid member of the family
    with pytest.raises(ValueError, match="x0"):
        lb.tune(tmp_path / "bad", trials=1, x0={"u_omega": 0.5}, **kw)


def test_the_harmonics_start_at_the_triangles_fourier_series():
    tri = Schedule(omega=300.0, amplitude=0.45, bias=0.02, waveform="triangle")
    h = mb.HarmonicSchedule.of_triangle(300.0, 0.45, 0.02)
    t = np.linspace(0.0, 2 * math.pi / 300.0, 401)
    # the series cut after the third harmonic misses (8/pi^2) sum_{n >= 5, odd} 1/n^2 of A,
    # 1 - (8/pi^2)(1 + 1/9) = 0.0994, at the peaks
    err = np.max(np.abs(h.angle(t) - tri.angle(t)))
    assert err == pytest.approx((1 - 8 / math.pi**2 * (1 + 1 / 9)) * 0.45, rel=1e-3)
    back = mb.harmonics_from_params(mb.params_of_harmonics(h))
    for name in mb.HARMONIC_BOUNDS:
        assert getattr(back, name) == pytest.approx(getattr(h, name), abs=1e-12)
    # played in the env, a harmonic schedule is its angle at each interval's midpoint
    kw = {**FAST, "max_episode_steps": 6}
    a = lb.play_schedule(h, [0], kw)[0]["return"]
    assert math.isfinite(a)
    with pytest.raises(ValueError, match="a2"):
        mb.HarmonicSchedule(omega=300.0, a2=2.0)


def test_evaluate_refuses_the_test_packings_and_unknown_bars(tmp_path):
    with pytest.raises(ValueError, match="100-163"):
        mb.evaluate("feedback_rule", tmp_path, packings=[8, 100], csv=tmp_path / "e.csv")
    with pytest.raises(ValueError, match="bar"):
        mb.evaluate("bogus", tmp_path, csv=tmp_path / "e.csv")


def test_the_gain_pairs_rows_by_medium_and_packing():
    rows = []
    for phi in (0.79, 0.8, 0.805):
        for k in range(8, 12):
            rows.append({"policy": "tuned_mixture", "packing_fraction": phi, "packing": k,
                         "return": 0.3 + 0.01 * k})  # fmt: skip
            rows.append({"policy": "feedback_rule", "packing_fraction": phi, "packing": k,
                         "return": 0.3 + 0.01 * k + (0.02 if phi == 0.79 else 0.0)})  # fmt: skip
    g = mh.gain_over_robust(rows, "feedback_rule")
    assert g["0.79"][0] == pytest.approx(0.02) and g["0.79"][2] == 4
    assert g["0.8"][0] == pytest.approx(0.0, abs=1e-12)
    assert g["pooled"][0] == pytest.approx(0.02 / 3) and g["pooled"][2] == 12


def test_the_feedback_report_section_pairs_the_oracle_and_the_bars(tmp_path):
    """The unknown-medium section of docs/feedback_value.md from synthetic CSVs: the oracle's
    gain over the bar and its null, the bars' gains over the robust open loop."""
    import csv

    from agents.common.stats import mean_ci
    from agents.rl import feedback_report as fb

    rng = np.random.default_rng(1)
    head, oracle = [], []
    for phi in (0.79, 0.8, 0.805):
        for k in range(8, 14):
            base = rng.normal(0.4, 0.05)
            for pol, shift in (("tuned_mixture", 0.0), (f"tuned_phi_{phi:g}", 0.01),
                               ("harmonics", 0.003 * k), ("feedback_rule", -0.01)):  # fmt: skip
                head.append({"policy": pol, "packing_fraction": phi, "packing": k,
                             "return": base + shift})  # fmt: skip
    for k in range(8, 14):
        phi = (0.79, 0.8, 0.805)[k % 3]
        bar = next(r["return"] for r in head if r["policy"] == "tuned_mixture"
                   and r["packing_fraction"] == phi and r["packing"] == k)  # fmt: skip
        for pol, shift in (("tuned_best", 0.0), ("oracle_r50_k3", 0.05 + 0.01 * k),
                           ("oracle_null_r50_k3", 0.05)):  # fmt: skip
            oracle.append({"policy": pol, "packing": k, "packing_fraction": phi,
                           "return": bar + shift})  # fmt: skip
    for name, rows in (("unknown_medium_headroom_episodes.csv", head),
                       ("feedback_value_unknown_medium_episodes.csv", oracle)):  # fmt: skip
        with open(tmp_path / name, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    text = " ".join(fb._task_section(tmp_path, "unknown_medium"))
    gains = [0.05 + 0.01 * k for k in range(8, 14)]
    m, h, _ = mean_ci(gains)
    assert f"gain over the bar +{m:.3f} ± {h:.3f}" in text
    assert "to 0.0e+00 in return (6 shared)" in text  # the bar is the robust schedule's episode
    m, h, _ = mean_ci([0.01 * k for k in range(8, 14)])
    assert f"oracle net of its null +{m:.3f} ± {h:.3f} (6 pairs)" in text
    m, h, _ = mean_ci([0.003 * k for k in range(8, 14)] * 3)
    assert "wider open loop" in text.lower() and f"is +{m:.3f} ± {h:.3f} (18 validation" in text
    assert "closed-loop rule with six gains" in text and "is -0.010" in text


def test_the_gains_bar_plays_its_start_first_and_needs_one(tmp_path):
    """``feedback_gains``: the three gains on the start's open loop; trial 0 is the start
    itself (zero gains), so its return is the open-loop triangle's."""
    import json

    s = Schedule(omega=350.0, amplitude=0.4, bias=0.01, waveform="triangle")
    start = tmp_path / "best.json"
    start.write_text(json.dumps({"schedule": s.as_dict()}))
    with pytest.raises(ValueError, match="--start"):
        mb.search("feedback_gains", tmp_path / "none", trials=1)
    cond = mb.task_conditions()[1]
    out = tmp_path / "gains"
    best = lb.tune(out, trials=2, packings=[0], workers=0, env_kwargs=FAST, verbose=False,
                   conditions=[cond], family=mb.gains_family(s.omega, s.amplitude, s.bias),
                   x0=mb.gains_start(s.omega, s.amplitude, s.bias), try_start=True)  # fmt: skip
    rows = read_rows(out / "trials.csv")
    first = [r for r in rows if int(r["trial"]) == 0]
    want = lb.run_schedules([s], [0], {**FAST, **cond})[0]["return"]
    assert float(first[0]["return"]) == pytest.approx(want, rel=0, abs=0)
    rule = mb.FeedbackRule.from_dict(best["schedule"])
    assert (rule.omega, rule.amplitude, rule.bias) == (s.omega, s.amplitude, s.bias)
