"""The PPO study pipeline (issue 13): resumable rows, batched held-out rollouts, checkpoints with
the untrained policy and frame stacking, the time-sharing frontier and the report."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from agents.rl import ppo_report as rep
from agents.rl import ppo_stats
from agents.rl import ppo_study as st
from agents.rl.train import load_train_config, train

ROOT = Path(__file__).resolve().parents[1]


def test_study_configs_load() -> None:
    for name in ("study_angle", "study_frequency", "study_stop"):
        cfg = load_train_config(ROOT / "configs" / "ppo" / f"{name}.yaml")
        assert cfg["frame_stack"] == 2
        assert cfg["n_timesteps"] % cfg["checkpoint_freq"] == 0  # the last checkpoint is final
    stop = load_train_config(ROOT / "configs" / "ppo" / "study_stop.yaml")
    assert stop["env_kwargs"]["basal_rule"] == "stop" and stop["env_kwargs"]["F0"] == 0.8


def test_rows_are_appended_replaced_and_resumed(tmp_path: Path) -> None:
    path = tmp_path / "rows.csv"
    base = {"policy": "sinusoid", "train_seed": "", "checkpoint": "", "deterministic": True,
            "basal_rule": "coulomb", "omega": 100.0}  # fmt: skip
    st.append_rows(path, [{**base, "packing": 8, "mean_velocity": 1.0},
                          {**base, "packing": 9, "mean_velocity": 2.0}])  # fmt: skip
    st.append_rows(path, [{**base, "packing": 9, "mean_velocity": 3.0}])
    rows = st.read_rows(path)
    assert [(r["packing"], r["mean_velocity"]) for r in rows] == [("8", "1.0"), ("9", "3.0")]
    assert st._key({**base, "packing": 8}) in st.done_keys(path)
    assert st._key({**base, "packing": 8, "omega": 100.0000001}) in st.done_keys(path)
    assert st._key({**base, "packing": 8, "omega": 144.0}) not in st.done_keys(path)


def test_omega_action_and_spectral_peak() -> None:
    assert st.omega_action(1.0) == -1.0 and st.omega_action(1000.0) == pytest.approx(1.0)
    assert st.omega_action(math.sqrt(1000.0)) == pytest.approx(0.0, abs=1e-12)
    t = 0.002 * np.arange(250)
    assert st.spectral_peak(np.sin(150.0 * t), 0.002) == pytest.approx(150.0, rel=0.1)
    assert st.spectral_peak(np.zeros(250), 0.002) == 0.0


def test_frontier_is_the_time_sharing_hull() -> None:
    # (v, P): the middle point lies above the chord of its neighbours, so mixing beats it
    hull = ppo_stats.lower_hull([(1.0, 1.0), (2.0, 3.5), (3.0, 5.0), (0.5, 2.0)])
    assert hull == [(1.0, 1.0), (3.0, 5.0)]
    F0 = 1.0
    assert ppo_stats.frontier_ppe(hull, 2.0, F0) == pytest.approx(2.0 / 3.0)  # P = 3 at v = 2
    assert ppo_stats.frontier_ppe(hull, 0.1, F0) == pytest.approx(1.0)  # below: the slowest point's
    assert ppo_stats.frontier_ppe(hull, 9.0, F0) == pytest.approx(3.0 / 5.0)  # above: the fastest's
    half_width = ppo_stats.mean_ci([1.0, 2.0, 3.0])[1]
    assert half_width == pytest.approx(4.302653 / math.sqrt(3.0), rel=1e-6)


def test_batched_rollout_rows_and_resume(tmp_path: Path) -> None:
    path = tmp_path / "eval.csv"
    kw = {"n_packings": 2, "max_episode_steps": 3, "action_mode": "frequency", "omega": 100.0}
    fields = {"policy": "sinusoid", "train_seed": "", "checkpoint": "", "deterministic": True,
              "basal_rule": "coulomb", "F0": 0.8, "omega": 100.0}  # fmt: skip
    rec = tmp_path / "rec.npz"
    act = st.omega_action(100.0)
    assert st.evaluate_group(path, fields, kw, lambda: st.constant_actor(act), (2, 3), record=rec)
    rows = st.read_rows(path)
    assert [int(r["packing"]) for r in rows] == [2, 3]
    for r in rows:
        assert int(r["elapsed_steps"]) == 3 and r["outcome"] in ("time_cap", "jammed")
        assert math.isfinite(float(r["mean_velocity"])) and float(r["mean_drive_omega"]) > 99
    with np.load(rec) as z:
        assert z["fy"].shape == (2, 3) and z["y"].shape == (2, 3)
        assert list(z["packings"]) == [2, 3]
    assert not st.evaluate_group(path, fields, kw, lambda: st.constant_actor(act), (2, 3),
                                 record=rec)  # fmt: skip


def test_train_saves_untrained_checkpoint_and_frame_stack(tmp_path: Path) -> None:
    cfg = load_train_config({
        "n_envs": 2, "n_timesteps": 64, "checkpoint_freq": 64, "frame_stack": 2,
        "hyperparameters": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
        "policy_kwargs": {"net_arch": [8]},
        "env_kwargs": {"n_packings": 2, "max_episode_steps": 10, "reward_mode": "lagrangian"},
    })  # fmt: skip
    info = train(cfg, tmp_path / "run", verbose=0)
    assert info["update_s"] >= 0 and 0 < info["env_step_s"] <= info["rollout_s"]
    assert info["env_steps_timed"] == 64 and info["torch_threads"] == 1
    cks = st.checkpoint_list(tmp_path / "run")
    assert [t for t, _, _ in cks] == [0, 64]
    assert all(vn is not None for _, _, vn in cks)
    model, _ = st.load_checkpoint(cks[0][1], cks[0][2])
    assert model.observation_space.shape == (2 * 15,)  # two stacked angle-mode observations
    out = tmp_path / "eval.csv"
    st.evaluate_run(tmp_path / "run", out, "ppo_angle", packings=(2,), stochastic=(64,),
                    record_dir=tmp_path / "rec", verbose=False)  # fmt: skip
    rows = st.read_rows(out)
    assert {(r["checkpoint"], r["deterministic"]) for r in rows} == {
        ("0", "True"), ("64", "True"), ("64", "False")}
    assert (tmp_path / "rec" / "ppo_angle_seed0_64_stoch.npz").is_file()
    # the same final policy and two baselines "on another preset" (here the same one, 3 steps)
    st.evaluate_transfer([tmp_path / "run"], tmp_path / "transfer.csv", preset="small",
                         packings=(3,), omegas=(100.0,), max_episode_steps=3, verbose=False)
    tr = st.read_rows(tmp_path / "transfer.csv")
    assert [r["policy"] for r in tr] == ["constant@small", "sinusoid@small", "ppo_angle@small",
                                         "ppo_angle@small"]  # fmt: skip
    assert {int(r["elapsed_steps"]) for r in tr} == {3}
    # the single-env actor of `undulate evaluate` stacks the same way
    from agents.rl.evaluate import ppo_actor

    act = ppo_actor(model, None, n_stack=2)
    a = act(np.zeros(15, dtype=np.float32), {"elapsed_steps": 0})
    assert a.shape == (1,)


def _synthetic_rows() -> list[dict]:
    rng = np.random.default_rng(0)
    rows = []
    common = {"basal_rule": "coulomb", "F0": 0.8, "deterministic": True, "elapsed_steps": 250,
              "transit_time": 0.5, "outcome": "jammed", "spectral_peak_omega": 0.0,
              "mean_abs_sin_theta": 0.0, "mean_drive_omega": 0.0}  # fmt: skip
    # baselines: v (m/s), E (J) per episode
    for policy, omega, v, e in (("constant", 0.0, 0.004, 0.001), ("sinusoid", 10.0, 0.005, 0.003),
                                ("sinusoid", 100.0, 0.02, 0.03),
                                ("sinusoid", 300.0, 0.05, 0.1)):  # fmt: skip
        for p in range(8, 12):
            vv, ee = v * (1 + 0.1 * rng.standard_normal()), e * (1 + 0.1 * rng.standard_normal())
            rows.append({**common, "policy": policy, "omega": omega, "train_seed": "",
                         "checkpoint": "", "packing": p, "mean_velocity": vv,
                         "total_dissipated_energy": ee, "episode_return": vv * 30,
                         "progress_per_energy": 0.8 * vv * 0.5 / ee})  # fmt: skip
    for seed in (0, 1, 2):
        for t, v, e in ((0, 0.004, 0.001), (1024, 0.03, 0.02)):
            for det in (True, False):
                for p in range(8, 12):
                    vv = v * (1 + 0.1 * rng.standard_normal())
                    rows.append({**common, "policy": "ppo_frequency", "omega": "",
                                 "train_seed": seed, "checkpoint": t, "deterministic": det,
                                 "packing": p, "mean_velocity": vv,
                                 "total_dissipated_energy": e, "episode_return": vv * 30,
                                 "progress_per_energy": 0.8 * vv * 0.5 / e})  # fmt: skip
    return rows


def test_report_from_synthetic_rows(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    csv_path = tmp_path / "eval.csv"
    st.append_rows(csv_path, _synthetic_rows())
    docs = tmp_path / "docs"
    res = rep.report(csv_path, None, None, docs)
    assert (docs / "figures" / "ppo_study" / "pareto_coulomb.png").is_file()
    assert (docs / "figures" / "ppo_study" / "learning_curves.png").is_file()
    learning = res["learning_ppo_frequency"]["det"]
    assert learning[2] == 3 and learning[0] > 0  # 3 seeds, the final return is higher
    recs = res["records_ppo_frequency"]
    final = [r for r in recs if r["checkpoint"] == 1024 and r["deterministic"]]
    assert len(final) == 3
    # v = 30 mm/s at 20 mJ lies beyond the hull between omega = 100 (P = 60 mW) and 300 (200 mW)
    assert all(r["excess"]["excess"] > 0 for r in final)
    assert "ω = 300" in (docs / "ppo_study_tables.md").read_text()
    json.loads((docs / "ppo_study_summary.json").read_text())


def test_final_model_is_evaluated_when_shorter_than_checkpoint_freq(tmp_path: Path) -> None:
    """A run shorter than checkpoint_freq has only the untrained checkpoint: the final
    model.zip must be listed (and evaluated) as its last step, not the untrained policy."""
    cfg = load_train_config({
        "n_envs": 2, "n_timesteps": 64, "checkpoint_freq": 4096,
        "hyperparameters": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
        "policy_kwargs": {"net_arch": [8]},
        "env_kwargs": {"n_packings": 2, "max_episode_steps": 10, "reward_mode": "lagrangian"},
    })  # fmt: skip
    train(cfg, tmp_path / "run", verbose=0)
    cks = st.checkpoint_list(tmp_path / "run")
    assert [t for t, _, _ in cks] == [0, 64]
    assert cks[-1][1].name == "model.zip" and cks[-1][2].name == "vecnormalize.pkl"
    assert st.final_timesteps(cks[-1][1]) == 64
    out = tmp_path / "eval.csv"
    st.evaluate_run(tmp_path / "run", out, "ppo", packings=(2,), verbose=False)
    assert {r["checkpoint"] for r in st.read_rows(out)} == {"0", "64"}


def test_a_missing_run_folder_is_one_line(tmp_path, capsys) -> None:
    from agents.rl.ppo_study import main

    out = tmp_path / "episodes.csv"
    assert main(["checkpoints", str(tmp_path / "nope"), "--label", "x", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("python -m agents.rl.ppo_study checkpoints: ") and "nope" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1 and not out.exists()
