"""The unknown-force part of docs/feedback_value.md (agents.rl.feedback_tasks) on synthetic data
where the answer is known: a force planted in one observation column is found and pure noise
names it at chance; v1's analyses run on the task's CSVs; the cost sums its episodes."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from agents.rl import feedback_stats as fs
from agents.rl import feedback_tasks as ft

FORCES = (0.5, 0.8, 1.5)


def _write(path, rows) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _planted(n: int, rng: np.random.Generator, column: int | None = 9):
    """``n`` packings, one branch point each: the drawn forces (balanced), an observation of
    noise with the force planted in ``column`` (None: nothing planted)."""
    force = np.array([FORCES[k % 3] for k in range(n)])
    obs = rng.normal(size=(n, fs.N_OBS))
    if column is not None:
        obs[:, column] = 2.0 * force + 0.05 * rng.normal(size=n)
    return obs, force, np.arange(n)


def test_nearest_centroid_leaves_the_packing_out_and_ignores_constant_columns() -> None:
    x = np.array([[0.0, 1.0], [0.1, 1.0], [5.0, 1.0], [5.1, 1.0], [0.05, 1.0], [5.05, 1.0]])
    labels = np.array([0.5, 0.5, 1.5, 1.5, 0.5, 1.5])
    pred = fs.nearest_centroid_cv(x, labels, np.arange(6))
    assert (pred == labels).all()
    # a packing of several rows is left out whole: its class is then unknown to the fit
    one = fs.nearest_centroid_cv(x[:4], labels[:4], np.array([0, 0, 1, 1]))
    assert (one == np.array([1.5, 1.5, 0.5, 0.5])).all()


def test_force_test_finds_a_planted_force_and_not_noise() -> None:
    rng = np.random.default_rng(3)
    obs, force, groups = _planted(150, rng, column=1)  # the force in v_x
    res = fs.force_test(obs, force, groups)
    assert res["majority"][1] == pytest.approx(1 / 3) and res["n_groups"] == 150
    for name, least in (("v_x", 0.95), ("v_x, v_y", 0.8)):  # the second with a noise column
        m = res["sets"][name]
        assert m["acc"] > least and m["acc_ci"][0] > res["majority"][1], name
    whole = res["sets"]["all 15"]  # diluted by 14 columns of noise, still above
    assert whole["acc_ci"][0] > res["majority"][1]
    for name in ("the 8 force sectors", "φ_loc, Z"):  # the columns without it: chance
        m = res["sets"][name]
        assert m["acc"] < 0.45 and m["acc_ci"][0] < res["majority"][1], name
    noise = fs.force_test(*_planted(150, rng, column=None))
    for name, m in noise["sets"].items():
        assert m["acc"] < 0.45 and m["acc_ci"][0] < noise["majority"][1], name


def _probe_rows(rng: np.random.Generator, steps=(0, 10, 20, 50)):
    """Probe rows of 12 packings: the force planted in the 8 force sectors, the dithers'
    outcome in obs_0."""
    rows = []
    for k in range(8, 20):
        f0 = FORCES[k % 3]
        for s in steps:
            obs = rng.normal(size=fs.N_OBS)
            obs[7:15] = 2.0 * f0 + 0.05 * rng.normal(size=8)
            y = {f"{d}_{sgn}_h{h}": 0.3 + (0.01 if sgn == "plus" else -0.01) * obs[0]
                 + 0.001 * rng.normal() for d in ("bias", "swing") for sgn in ("plus", "minus")
                 for h in (5, 10)}  # fmt: skip
            rows.append({"env_id": "GranularIntruderUnknownForce-v0", "packing": k, "step": s,
                         "phase": 0.3 * s, "energy_after": 1.0, "F0": f0,
                         "intruder_diameter": 0.01,
                         **{f"obs_{i}": v for i, v in enumerate(obs)},
                         "base_h5": 0.3, "base_h10": 0.3, **y})  # fmt: skip
    return rows


def _decision_rows(rng: np.random.Generator):
    rows = []
    for k in range(8, 20):
        for s in (0, 50, 100):
            obs = rng.normal(size=fs.N_OBS)
            rows.append({"policy": "oracle_r50_k3", "packing": k, "step": s, "horizon_steps": 50,
                         "phase": 0.1 * s, "dt": 0.002, "mean_charged_power": 1.0,
                         "F0": FORCES[k % 3], "intruder_diameter": 0.01,
                         **{f"obs_{i}": v for i, v in enumerate(obs)}, "ratio_0": 0.3,
                         "ratio_1": 0.3 + 0.01 * obs[2], "ratio_2": 0.29})  # fmt: skip
    return rows


def test_the_force_task_gets_v1s_analyses_and_the_force_test(tmp_path) -> None:
    rng = np.random.default_rng(5)
    spec = ft.TASK_SECTIONS["unknown_force"]
    assert ft._task_feedback(tmp_path, "unknown_force", {}) == []  # no CSVs: nothing
    assert ft._task_feedback(tmp_path, "unknown_medium", {}) == []  # not measured there
    _write(tmp_path / spec["probes_csv"], _probe_rows(rng))
    _write(tmp_path / spec["decisions_csv"], _decision_rows(rng))
    findings: dict = {}
    text = "\n".join(ft._task_feedback(tmp_path, "unknown_force", findings))
    for head in ("### Could a policy have made the oracle's choices?",
                 "### The information test: small dithers",
                 "### Does the observation carry the force?", "### What it means"):
        assert head in text
    assert "| `oracle_r50_k3` | 36 |" in text  # 12 packings x 3 decisions
    assert "| bias | 10 | 48 | observation |" in text
    assert "fitted on 11 packings" in " ".join(text.split())
    # the planted force: the sectors name it at every branch point, the velocity does not
    assert set(findings["force"]) == {0, 10, 20, 50}
    for res in findings["force"].values():
        assert res["sets"]["the 8 force sectors"]["acc"] == 1.0
    flat = " ".join(text.split())
    assert "the 8 force sectors (100-100%)" in flat
    assert "Not so: v_x" in flat and "give the force away" in flat
    assert "* **The force.** At s = 0 intervals the whole observation" in flat
    assert "the observation carries the force" in flat
    # the dithers' outcome follows obs_0, not the force: the observation's sign beats the coin
    bias = next(r for d, h, r, _ in findings["dither"] if (d, h) == ("bias", 10))
    assert bias["gain_added"] > 0 and bias["gain_added_ci"][0] > 0
    assert findings["force_r2"][("bias", 10)][0] < 0.1  # the force explains none of it


def test_a_probe_csv_without_the_force_says_so(tmp_path) -> None:
    rows = [{k: v for k, v in r.items() if k != "F0"}
            for r in _probe_rows(np.random.default_rng(0))]  # fmt: skip
    text = " ".join(ft._force_section(rows, {}))
    assert "Not measured: the probe CSV lacks the column(s) `F0`" in text
    one = [{**r, "F0": 0.8} for r in _probe_rows(np.random.default_rng(0))]
    assert "holds one force only (0.8)" in " ".join(ft._force_section(one, {}))


def test_the_cost_of_the_force_task_sums_its_episodes(tmp_path) -> None:
    spec = ft.TASK_SECTIONS["unknown_force"]
    assert ft.task_costs(tmp_path, "unknown_force") == []  # no episodes: nothing
    assert ft.task_costs(tmp_path, "unknown_medium") == []  # no runs named
    rows = [{"policy": p, "packing": k, "sim_steps": n, "wall_s": w}
            for p, n, w in (("tuned_best", 250, 6.0), ("oracle_r50_k3", 2250, 72.0))
            for k in (8, 9)]  # fmt: skip
    _write(tmp_path / spec["oracle_csv"], rows)
    text = "\n".join(ft.task_costs(tmp_path, "unknown_force"))
    assert "simulated 5,000 env steps in all, in 0.04 core-hours" in text
    assert "`tuned_best` 0.00, `oracle_r50_k3` 0.04" in text
    assert ("run --task unknown_force \\\n        --out docs/feedback_value_runs/unknown_force"
            in text)  # fmt: skip
    assert "--policies tuned_best oracle_r50_k3 oracle_null_r50_k3 dither_probe" in text
    for k in ("episodes", "probes", "decisions"):
        assert f"--{k}-csv docs/feedback_value_unknown_force_{k}.csv" in text
