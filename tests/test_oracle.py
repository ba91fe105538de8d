"""The branching oracle and the dither probe (agents.rl.oracle) on short v1 episodes of the small
preset: a branch reproduces the env, the oracle keeps the best candidate of every horizon and
continues that very branch, its cost and its determinism; and the statistics of the report on
synthetic data."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import undulate_env  # noqa: F401  (registers the ids)
from agents.rl import feedback_report as fr
from agents.rl import feedback_stats as fs
from agents.rl.feedback_value import BEST_JSON
from agents.rl.oracle import (
    Branch,
    Correction,
    default_corrections,
    dither_episode,
    null_corrections,
    oracle_episode,
    schedule_action,
)
from undulate_env import Schedule

STEPS = 9


@pytest.fixture(scope="module")
def bar() -> Schedule:
    return Schedule.from_dict(json.loads(BEST_JSON.read_text())["schedule"])


@pytest.fixture(scope="module")
def played(bar):
    """A branch at the start of packing 0's v1 episode, and the env's own STEPS steps of the
    bar from there (rewards, running ratios, the summary)."""
    env = gym.make("GranularIntruder-v1")
    obs, _ = env.reset(seed=0)
    start = Branch.from_env(env, obs)
    rewards, ratios = [], []
    for k in range(STEPS):
        a = np.array([bar.action_at_step(k, env.unwrapped.dt)], dtype=np.float32)
        obs, r, _, _, info = env.step(a)
        rewards.append(r)
        ratios.append(info["running_ratio"])
    summary = env.unwrapped.episode_summary()
    env.close()
    return start, np.array(rewards), np.array(ratios), summary, obs


def test_zero_corrections_reproduce_the_bar_exactly(bar, played) -> None:
    start, rewards, _, summary, _ = played
    rec = oracle_episode(start, bar, [Correction()], horizon=4, max_steps=STEPS)
    assert rec["return"] == rewards.sum()  # bit for bit: the same steps, summed in order
    for key in ("net_progress", "total_positive_work", "total_charged_energy", "path_length"):
        assert rec[key] == summary[key], key
    assert rec["elapsed_steps"] == STEPS and rec["sim_steps"] == STEPS and not rec["decisions"]
    # the start branch is not consumed: a second rollout is the same
    assert oracle_episode(start, bar, [Correction()], horizon=2, max_steps=STEPS)["return"] == \
        rec["return"]


def test_oracle_keeps_the_best_branch_and_continues_it(bar, played) -> None:
    start, _, env_ratios, _, _ = played
    cands = default_corrections()
    h = 3
    rec = oracle_episode(start, bar, cands, horizon=h, max_steps=STEPS)
    ds = rec["decisions"]
    assert [d["step"] for d in ds] == [0, 3, 6]
    # candidate 0 is the bar: from the start, its ratio after h steps is the env's
    assert ds[0]["ratios"][0] == env_ratios[h - 1]
    for d in ds:
        assert d["ratios"][d["chosen"]] == max(d["ratios"]) >= d["ratios"][0]
        assert len(set(d["ratios"])) > 1  # the candidates do differ
    # the kept branch is the one continued: replay the choices, then the bar for one horizon
    b = start.copy()
    dt = start.task.control_interval
    for d in ds[:2]:
        s = cands[d["chosen"]].apply(bar)
        for _ in range(h):
            b.step(schedule_action(s, b.steps, dt))
    assert b.running_ratio == ds[1]["ratios"][ds[1]["chosen"]]
    for _ in range(h):
        b.step(schedule_action(bar, b.steps, dt))
    assert b.running_ratio == ds[2]["ratios"][0]
    # the episode's return is the last kept ratio (the rewards telescope); cost K per step
    assert math.isclose(rec["return"], ds[-1]["ratios"][ds[-1]["chosen"]], rel_tol=1e-9)
    assert rec["sim_steps"] == len(cands) * STEPS
    again = oracle_episode(start, bar, cands, horizon=h, max_steps=STEPS)
    assert again["return"] == rec["return"] and again["decisions"] == ds


def test_commit_shorter_than_the_horizon_and_the_random_pick(bar, played) -> None:
    start = played[0]
    two = (Correction(), Correction(swing=0.5))
    rec = oracle_episode(start, bar, two, horizon=4, commit=2, max_steps=6)
    assert rec["elapsed_steps"] == 6
    assert rec["sim_steps"] == 2 * (4 + 4 + 2)  # horizons cut at the time cap
    rnd = oracle_episode(start, bar, two, horizon=2, max_steps=6, pick="random", seed=3)
    assert rnd["sim_steps"] == 6 and len(rnd["decisions"]) == 3
    assert oracle_episode(start, bar, two, horizon=2, max_steps=6, pick="random",
                          seed=3)["return"] == rnd["return"]  # fmt: skip
    with pytest.raises(ValueError, match="commit"):
        oracle_episode(start, bar, two, horizon=2, commit=3, max_steps=6)


def test_rollout_never_does_worse_than_the_bar(bar, played) -> None:
    start, rewards, env_ratios, _, _ = played
    cands = default_corrections()[:3]
    rec = oracle_episode(start, bar, cands, horizon=6, commit=2, hold=2, max_steps=6)
    ds = rec["decisions"]
    assert [d["step"] for d in ds] == [0, 2, 4]
    assert ds[0]["ratios"][0] == env_ratios[5]  # the bar's whole episode is candidate 0
    for d, nxt in zip(ds, ds[1:], strict=False):
        # the kept branch's future under the bar is the next decision's candidate 0
        assert nxt["ratios"][0] == d["ratios"][d["chosen"]] >= d["ratios"][0]
    assert rec["return"] >= rewards[:6].sum()
    assert rec["sim_steps"] == 3 * (6 + 4 + 2)


def test_corrections(bar) -> None:
    assert Correction().apply(bar) is bar
    wide = Correction(swing=5.0).apply(bar)
    assert wide.amplitude == math.pi / 2 and wide.omega == bar.omega and wide.phase == bar.phase
    assert Correction(swing=-1.0).apply(bar).amplitude == 0.0
    null = null_corrections(5, 1e-5)
    assert null[0] == Correction() and len({c.bias for c in null}) == 5
    assert max(abs(c.bias) for c in null) == pytest.approx(2e-5) and all(c.swing == 0 for c in null)


def test_dither_probe_plays_the_bar(bar, played) -> None:
    start, rewards, env_ratios, _, _ = played
    d = Correction(bias=math.radians(5.0))
    rec = dither_episode(start, bar, [d], every=3, horizon=2, max_steps=6)
    assert rec["return"] == rewards[:6].sum()
    assert [p["step"] for p in rec["probes"]] == [0, 3]
    p0 = rec["probes"][0]
    assert p0["base"] == list(env_ratios[:2])
    assert len(p0["plus"][0]) == len(p0["minus"][0]) == 2
    assert p0["plus"][0] != p0["minus"][0]
    assert rec["sim_steps"] == 6 + 2 * 2 * 2


def test_information_test_finds_a_planted_signal_and_not_noise() -> None:
    rng = np.random.default_rng(1)
    n, groups = 320, np.repeat(np.arange(16), 20)
    obs = rng.normal(size=(n, 15))
    phase = rng.uniform(0, 2 * np.pi, n)
    ol = fs.open_loop_features(phase, rng.uniform(size=n))
    y = 2.0 * obs[:, 3] + rng.normal(size=n)
    res = fs.information_test(obs, ol, y, groups, 0.5 * y, -0.5 * y)
    m = res["models"]
    assert m["observation"]["r2"] > 0.6 and m["observation"]["corr_ci"][0] > 0.7
    assert m["open loop"]["r2"] < 0.05 and m["constant"]["r2"] <= 0.0
    assert res["r2_added_ci"][0] > 0.5 and m["observation"]["gain_vs_coin"] > 0
    noise = fs.information_test(obs, ol, rng.normal(size=n), groups)
    assert noise["models"]["observation"]["r2"] < 0.05
    # pick test: candidate 1 helps where obs_0 > 0, hurts elsewhere: only the observation sees it
    yc = np.column_stack([np.sign(obs[:, 0]) + 0.1 * rng.normal(size=n), -np.ones(n)])
    pk = fs.pick_test(yc, {"open loop": ol, "observation + open loop": np.c_[obs, ol]}, groups)
    picks = pk["picks"]
    assert picks["clairvoyant"][0] >= picks["predicted from observation + open loop"][0]
    assert picks["predicted from observation + open loop"][0] > 0.3
    assert abs(picks["best fixed candidate"][0]) < 0.2 and pk["added"][1][0] > 0.2


def test_report_names_corrections_and_pairs_by_packing() -> None:
    assert fr.describe(Correction().label()) == "the bar"
    assert fr.describe(Correction(swing=-0.5).label()) == "swing x 0.5"
    assert fr.describe(Correction(bias=math.radians(15.0)).label()) == "bias +15°"
    rows = [{"policy": "tuned_best", "packing": "8", "return": "0.3"},
            {"policy": "tuned_best", "packing": "9", "return": "0.2"},
            {"policy": "oracle_x", "packing": "9", "return": "0.25"},
            {"policy": "oracle_x", "packing": "10", "return": "0.9"}]  # fmt: skip
    assert fr.paired_gains(rows, "oracle_x") == {9: pytest.approx(0.05)}


@pytest.mark.parametrize("task_name", ["unknown_medium", "unknown_force"])
def test_a_branch_of_the_unknown_medium_task_reproduces_its_episode(bar, task_name) -> None:
    """The oracle's start on the unknown-medium and unknown-force tasks is the episode their
    env's reset(seed=k) draws (medium, force and packing), and the bar played from it is that
    env's own rollout."""
    from agents.rl.feedback_value import TASKS, make_start

    env_id = TASKS[task_name][0]
    env = gym.make(env_id)
    obs, info = env.reset(seed=1)
    rewards = []
    for k in range(STEPS):
        obs, r, _, _, _ = env.step(np.array([bar.action_at_step(k, env.unwrapped.dt)],
                                            dtype=np.float32))  # fmt: skip
        rewards.append(r)
    start, (task, max_steps) = make_start(1, env_id)
    assert task.packing_fraction == info["packing_fraction"] and max_steps == 250
    assert task.F0 == info.get("F0", task.F0) == env.unwrapped.F0
    rec = oracle_episode(start, bar, [Correction()], horizon=4, max_steps=STEPS)
    assert rec["return"] == sum(rewards)  # in order, as the oracle sums
