"""Smoke test of the PPO pipeline (issue #6): train a few hundred steps with real SB3 on the real
batched env, save, reload, evaluate against a 2-omega sinusoid grid on held-out packings."""

from __future__ import annotations

import csv
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from agents import cli
from agents.rl.evaluate import evaluate, held_out_seeds, load_model
from agents.rl.train import load_train_config

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "configs" / "ppo" / "smoke.yaml"


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ppo") / "smoke"
    assert cli.main(["train", str(SMOKE), "--out", str(out), "--quiet"]) == 0
    return out


def test_configs_load() -> None:
    for name in ("smoke", "small_angle", "small_frequency"):
        cfg = load_train_config(ROOT / "configs" / "ppo" / f"{name}.yaml")
        assert cfg["n_envs"] >= 1 and cfg["n_timesteps"] >= 1
        assert cfg["env_kwargs"]["action_mode"] in ("angle", "frequency")


def test_train_writes_outputs(trained: Path) -> None:
    assert (trained / "model.zip").is_file()
    assert (trained / "vecnormalize.pkl").is_file()
    cfg = yaml.safe_load((trained / "config.yaml").read_text())
    assert cfg["n_envs"] == 2 and cfg["env_kwargs"]["max_episode_steps"] == 20
    assert list((trained / "tb").glob("events.out.tfevents.*"))
    assert list((trained / "checkpoints").glob("ppo_*_steps.zip"))
    assert (trained / "train_info.json").is_file()
    pytest.importorskip("matplotlib")
    assert (trained / "learning_curves.png").is_file()
    with open(trained / "tb" / "progress.csv") as f:
        header = next(csv.reader(f))
    for key in ("physics/progress_per_energy", "physics/mean_velocity_m_s",
                "physics/dissipated_energy_J", "physics/rate_reached_target", "physics/rate_jammed",
                "physics/rate_time_cap", "rollout/ep_rew_mean"):  # fmt: skip
        assert key in header
    with open(trained / "episodes.csv") as f:
        episodes = list(csv.DictReader(f))
    assert len(episodes) >= 10  # 256 steps / 20-step episodes
    assert {int(e["packing_seed"]) for e in episodes} <= {0, 1}  # training packings only


def test_reload_and_evaluate(trained: Path, tmp_path: Path) -> None:
    model, cfg, vecnorm = load_model(trained)
    assert vecnorm is not None and not vecnorm.training
    obs = np.zeros((1, model.observation_space.shape[0]), dtype=np.float32)
    action, _ = model.predict(vecnorm.normalize_obs(obs), deterministic=True)
    assert action.shape == (1, 1)

    seeds = held_out_seeds(cfg["env_kwargs"], 2)
    assert seeds == [2, 3]  # n_packings = 2 in training
    kw = dict(seeds=seeds, omegas=[30.0, 300.0], max_episode_steps=8)
    res = evaluate(trained, out=tmp_path / "a", **kw)
    rows = res["summary"]
    assert [(r["policy"], r["omega"]) for r in rows] == [
        ("ppo", None), ("sinusoid", 30.0), ("sinusoid", 300.0), ("constant", 0.0)
    ]  # fmt: skip
    for r in rows:
        assert r["n"] == 2
        assert np.isfinite(r["mean_velocity"]) and np.isfinite(r["progress_per_energy"])
        assert r["reached_target"] + r["jammed"] + r["time_cap"] == 2
    assert res["best_sinusoid_omega"] in (30.0, 300.0)
    # ranked by return: the best sinusoid and the best baseline have the highest mean return
    by = {(r["policy"], r["omega"]): r["return"] for r in rows}
    assert by[("sinusoid", res["best_sinusoid_omega"])] == max(
        v for (p, _), v in by.items() if p == "sinusoid")
    assert by[res["best_baseline"]] == max(v for (p, _), v in by.items() if p != "ppo")
    for r in rows:  # the return is the sum of the rewards, its interval a t interval (n = 2)
        rets = [e["return"] for e in res["rows"] if (e["policy"], e["omega"]) == (r["policy"],
                                                                                 r["omega"])]
        assert r["return"] == pytest.approx(np.mean(rets))
        assert r["return_ci"] == pytest.approx(12.7062 * np.std(rets, ddof=1) / np.sqrt(2),
                                               rel=1e-4)
    ppo = {e["seed"]: e["return"] for e in res["rows"] if e["policy"] == "ppo"}
    base = {e["seed"]: e["return"] for e in res["rows"]
            if (e["policy"], e["omega"]) == res["best_baseline"]}  # fmt: skip
    assert res["ppo_minus_best"] == pytest.approx(np.mean([ppo[s] - base[s] for s in ppo]))
    assert isinstance(res["ppo_better"], bool)
    assert isinstance(res["ppo_better_than_constant"], bool)
    for name in ("episodes.csv", "summary.csv", "summary.md"):
        assert (tmp_path / "a" / name).is_file()
    md = (tmp_path / "a" / "summary.md").read_text()
    assert "best sinusoid" in md.lower() and md.count("| sinusoid |") == 2
    assert "paired over seeds" in md
    assert {int(r["packing"]) for r in res["rows"]} == {2, 3}

    again = evaluate(trained, out=tmp_path / "b", **kw)  # deterministic for fixed seeds
    assert (tmp_path / "a" / "episodes.csv").read_text() == (
        tmp_path / "b" / "episodes.csv"
    ).read_text()
    assert again["summary"] == rows


def test_evaluate_cli(trained: Path, tmp_path: Path, capsys) -> None:
    argv = ["evaluate", str(trained / "model.zip"), "--n-seeds", "1", "--omegas", "100",
            "--max-episode-steps", "4", "--out", str(tmp_path), "--save-episodes"]  # fmt: skip
    assert cli.main(argv) == 0
    assert "Best sinusoid" in capsys.readouterr().out
    assert (tmp_path / "ppo_seed2.h5").is_file()
    with h5py.File(tmp_path / "ppo_seed2.h5") as f:  # the episode and the agent's actions
        assert f["agent"]["action"].shape[0] == f["agent"]["reward"].shape[0] >= 1


def test_evaluate_renders_a_gif(trained: Path, tmp_path: Path) -> None:
    res = evaluate(trained, seeds=[2], omegas=[100.0], max_episode_steps=3, out=tmp_path,
                   gif=True, constant_push=False)  # fmt: skip
    gif = tmp_path / "ppo_seed2.gif"
    assert gif.is_file()
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames >= 3  # one frame per control interval at least
        assert im.size[0] >= 64 and im.size[1] >= 48
    assert [r["policy"] for r in res["summary"]] == ["ppo", "sinusoid"]
    assert cli.main(["evaluate", str(tmp_path / "missing")]) == 2


def test_v1_training_and_its_leaderboard_rows(trained: Path, tmp_path: Path) -> None:
    """A config with ``env_id: GranularIntruder-v1`` trains on the v1 task (its registered
    defaults under the config's env_kwargs) and its model replays on held-out packings as
    leaderboard rows of family ``learned``; a v0 model is refused there by name."""
    from agents.rl import leaderboard as lb
    from agents.rl.train import task_kwargs, train

    cfg = load_train_config(ROOT / "configs" / "ppo" / "v1_schedule_residual.yaml")
    cfg.update(n_envs=2, n_timesteps=8, checkpoint_freq=4,
               hyperparameters={**cfg["hyperparameters"], "n_steps": 4, "batch_size": 8,
                                "n_epochs": 1},
               policy_kwargs={**cfg["policy_kwargs"], "net_arch": [8, 8]},
               env_kwargs={**cfg["env_kwargs"], "n_packings": 2,
                           "max_episode_steps": 2})  # fmt: skip
    kw = task_kwargs(cfg)
    assert kw["reward_mode"] == "episode_ratio" and kw["warmup_time"] == 0.2  # v1's defaults
    assert kw["action_mode"] == "schedule_residual" and kw["max_episode_steps"] == 2
    train(cfg, tmp_path / "v1", verbose=0)
    saved = yaml.safe_load((tmp_path / "v1" / "config.yaml").read_text())
    assert saved["env_id"] == "GranularIntruder-v1"
    csv_path = tmp_path / "episodes.csv"
    rows = lb.evaluate_model(csv_path, tmp_path / "v1", "ppo_residual", packings=[2, 3])
    assert [r["packing"] for r in rows] == [2, 3]
    assert {r["family"] for r in rows} == {"learned"} and {r["train_seed"] for r in rows} == {0}
    for r in rows:  # v1's identity: the return is the episode's progress per energy
        assert r["return"] == pytest.approx(r["progress_per_energy"], rel=1e-9)
        assert int(r["elapsed_steps"]) == 2
    again = lb.evaluate_model(csv_path, tmp_path / "v1", "ppo_residual", packings=[2, 3])
    assert [r["return"] for r in again] == [r["return"] for r in rows]  # deterministic
    assert len(lb.read_rows(csv_path)) == 2  # same policy and packings: replaced, not added
    # a training packing (smoke trains on 0 and 1) is never scored as held out
    with pytest.raises(ValueError, match=r"--packings: got 1; packings 0-1 are .*training"):
        lb.evaluate_model(csv_path, tmp_path / "v1", "ppo_residual", packings=[1, 2])
    assert len(lb.read_rows(csv_path)) == 2
    # a checkpoint replays with its training's config and its own normalisation statistics
    _, ck_kwargs, ck_cfg = lb.model_actions(tmp_path / "v1" / "checkpoints" / "ppo_0_steps.zip")
    assert ck_cfg["env_id"] == "GranularIntruder-v1"
    assert ck_kwargs["action_mode"] == "schedule_residual"
    with pytest.raises(ValueError, match="GranularIntruder-v0"):
        lb.evaluate_model(csv_path, trained, "ppo_v0", packings=[2])


def test_a_v0_model_on_the_leaderboard_is_one_line(trained: Path, tmp_path: Path, capsys) -> None:
    from agents.rl import leaderboard as lb

    csv_path = tmp_path / "episodes.csv"
    assert lb.main(["learned", "--model", str(trained), "--name", "x", "--csv", str(csv_path)]) == 2
    err = capsys.readouterr().err
    assert err == (f"python -m agents.rl.leaderboard learned: {trained}: trained on "
                   "'GranularIntruder-v0'; the leaderboard is GranularIntruder-v1\n")  # fmt: skip
    assert not csv_path.exists()


def test_resume_continues_from_the_newest_checkpoint(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    base = ["train", str(SMOKE), "--out", str(out), "--quiet"]
    assert cli.main([*base, "--n-timesteps", "128"]) == 0
    info = yaml.safe_load((out / "train_info.json").read_text())
    assert info["timesteps"] == 128 and info["resumed_from"] == 0
    with open(out / "episodes.csv") as f:
        first = sum(1 for _ in f)
    # an interrupted run keeps its checkpoints; the final model is not needed to go on
    (out / "model.zip").unlink()
    assert cli.main([*base, "--n-timesteps", "256", "--resume"]) == 0
    info = yaml.safe_load((out / "train_info.json").read_text())
    assert info["resumed_from"] == 128 and info["timesteps"] == 256
    assert (out / "model.zip").is_file()
    assert (out / "checkpoints" / "ppo_256_steps.zip").is_file()
    with open(out / "episodes.csv") as f:
        assert sum(1 for _ in f) > first  # appended, not replaced
    model, _, _ = load_model(out)
    assert model.num_timesteps == 256
    # another config is not resumed into this folder, and a folder without checkpoints cannot be
    capsys.readouterr()
    assert cli.main([*base, "--seed", "3", "--resume"]) == 2
    assert "seed differ" in capsys.readouterr().err
    for name in ("checkpoints", "model.zip"):  # a training that kept no checkpoint
        shutil.rmtree(out / name) if name == "checkpoints" else (out / name).unlink()
    assert cli.main([*base, "--resume"]) == 2
    assert "no intact checkpoint to resume from" in capsys.readouterr().err


def _column(path: Path, key: str) -> list[float]:
    with open(path) as f:
        return [float(r[key]) for r in csv.DictReader(f)]


def test_resume_keeps_what_was_logged_before_its_checkpoint(tmp_path: Path) -> None:
    out = tmp_path / "run"
    progress, episodes = out / "tb" / "progress.csv", out / "episodes.csv"
    base = ["train", str(SMOKE), "--out", str(out), "--quiet", "--n-timesteps"]
    assert cli.main([*base, "128"]) == 0
    first = yaml.safe_load((out / "train_info.json").read_text())
    logged = progress.read_text()
    assert _column(progress, "time/total_timesteps") == [128.0]
    # resuming a finished training changes nothing it logged, and its totals stay
    assert cli.main([*base, "128", "--resume"]) == 0
    assert progress.read_text() == logged
    info = yaml.safe_load((out / "train_info.json").read_text())
    assert info["timesteps"] == 128 and info["episodes"] == first["episodes"] > 0
    assert info["wall_time_s"] >= first["wall_time_s"] and len(info["segments"]) == 2
    # a training killed after logging step 256 but before its checkpoint: resumed from 128, the
    # rows past 128 are logged once, by the resumed segment, after the first segment's rows
    assert cli.main([*base, "256", "--resume"]) == 0
    for name in ("model.zip", "checkpoints/ppo_256_steps.zip",
                 "checkpoints/ppo_vecnormalize_256_steps.pkl"):  # fmt: skip
        (out / name).unlink()
    assert cli.main([*base, "256", "--resume"]) == 0
    assert _column(progress, "time/total_timesteps") == [128.0, 256.0]
    steps = _column(episodes, "timesteps")
    assert steps == sorted(steps) and steps[-1] <= 256
    assert len([t for t in steps if t <= 128]) == first["episodes"]
    info = yaml.safe_load((out / "train_info.json").read_text())
    assert info["timesteps"] == 256 and info["episodes"] == len(steps)
    assert [(s["resumed_from"], s["timesteps"]) for s in info["segments"]] == [
        (0, 128), (128, 128), (128, 256)]  # fmt: skip
    assert info["wall_time_s"] == pytest.approx(sum(s["wall_time_s"] for s in info["segments"]))


def test_a_row_cut_by_a_kill_is_dropped_before_the_logs_go_on(tmp_path: Path) -> None:
    """A training killed while writing a row leaves the row's start without a newline; the
    resumed training's first row continued that line ("3,19,192": step 192 read as 19, under a
    column too many). The cut row is dropped first, in both logs."""
    from agents.rl.training_logs import ContinuingCSVOutputFormat, continue_logs

    progress, episodes = tmp_path / "tb" / "progress.csv", tmp_path / "episodes.csv"
    progress.parent.mkdir()
    progress.write_text("a,time/total_timesteps\n1,64\n2,128\n3,1")
    episodes.write_text("timesteps,x\n50,0.1\n120,0.2\n19")
    continue_logs(tmp_path, 128)
    writer = ContinuingCSVOutputFormat(progress)
    writer.write({"a": 9, "time/total_timesteps": 192}, {}, 192)
    writer.close()
    assert progress.read_text() == "a,time/total_timesteps\n1,64\n2,128\n9,192\n"
    assert episodes.read_text() == "timesteps,x\n50,0.1\n120,0.2\n"
    # a header cut short: nothing was logged, the logger writes the header again
    progress.write_text("a,time/to")
    continue_logs(tmp_path, 128)
    assert progress.read_text() == ""


def test_a_full_disk_leaves_intact_checkpoints_and_resume_passes_over_torn_ones(
    tmp_path: Path, capsys
) -> None:
    out, ck = tmp_path / "run", tmp_path / "run" / "checkpoints"
    base = ["train", str(SMOKE), "--out", str(out), "--quiet", "--n-timesteps"]
    assert cli.main([*base, "128"]) == 0  # checkpoints 0 and 128; the packings are cached
    # under a 20 kB file-size limit the 25 kB checkpoint of step 256 cannot be written
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000)); "
            "from agents import cli; sys.exit(cli.main(sys.argv[1:]))")  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", code, *base, "256", "--resume"], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    assert "ppo_256_steps.zip: File too large" in proc.stderr
    assert "nothing partial was left" in proc.stderr and "--resume" in proc.stderr
    assert "ppo_128_steps.zip" in proc.stderr and "Traceback" not in proc.stderr
    assert sorted(p.name for p in ck.glob("*.zip")) == ["ppo_0_steps.zip", "ppo_128_steps.zip"]
    assert not list(ck.glob(".*"))  # no temporary file left either
    # a torn newest checkpoint with its statistics beside it (as an older version left on a
    # full disk): --resume goes on from the newest intact one and names the torn file
    (ck / "ppo_384_steps.zip").write_bytes((ck / "ppo_128_steps.zip").read_bytes()[:9000])
    shutil.copy(ck / "ppo_vecnormalize_128_steps.pkl", ck / "ppo_vecnormalize_384_steps.pkl")
    capsys.readouterr()
    assert cli.main([*base, "256", "--resume"]) == 0
    err = capsys.readouterr().err
    assert "passed over torn checkpoint file(s)" in err and "ppo_384_steps.zip" in err
    assert "resuming from" in err and "ppo_128_steps.zip" in err
    model, _, _ = load_model(out)
    assert model.num_timesteps == 256
    # with every checkpoint torn, the refusal names them
    for p in ck.glob("*.zip"):
        p.write_bytes(b"PK")
    assert cli.main([*base, "512", "--resume"]) == 2
    err = capsys.readouterr().err
    assert "no intact checkpoint to resume from" in err and "ppo_256_steps.zip" in err


COMMITTED_MODELS = sorted(p.name for p in (ROOT / "models").glob("v1_residual_s*"))


def test_every_committed_model_is_on_the_leaderboard() -> None:
    from agents.rl import leaderboard as lb

    assert COMMITTED_MODELS, "models/ holds the leaderboard's learned policies"
    policies = {r["policy"] for r in lb.read_rows(ROOT / "docs" / "leaderboard_episodes.csv")}
    for name in COMMITTED_MODELS:
        assert name.replace("v1_", "ppo_") in policies
        assert f"`{name}`" in (ROOT / "models" / "README.md").read_text()
    # the held-out learning curve's rows come from checkpoints that are in the repository
    for r in lb.read_rows(ROOT / "docs" / "leaderboard_learned_checkpoints.csv"):
        method, steps = r["policy"].rsplit("_at", 1)
        ck = ROOT / "models" / method.replace("ppo_", "v1_") / "checkpoints"
        assert (ck / f"ppo_{steps}_steps.zip").exists(), r["policy"]
        assert (ck / f"ppo_vecnormalize_{steps}_steps.pkl").exists(), r["policy"]


@pytest.mark.parametrize("name", COMMITTED_MODELS)
def test_committed_models_replay_on_the_leaderboard(name: str, tmp_path: Path) -> None:
    """The models of docs/leaderboard.md are in models/ with their env id, env keywords and
    normalisation statistics, and replay with the one command models/README.md gives."""
    from agents.rl import leaderboard as lb

    policy = name.replace("v1_", "ppo_")
    if int(np.__version__.split(".")[0]) < 2:  # the models were pickled under NumPy 2
        with pytest.raises(RuntimeError, match=r"saved with NumPy 2.*numpy>=2"):
            lb.model_actions(ROOT / "models" / name)
        return

    _, kw, cfg = lb.model_actions(ROOT / "models" / name)
    assert cfg["env_id"] == "GranularIntruder-v1" and kw["action_mode"] == "schedule_residual"
    assert cfg["n_timesteps"] == 100_000
    assert lb.main(["learned", "--model", str(ROOT / "models" / name), "--name", policy,
                    "--csv", str(tmp_path / "e.csv"), "--packings", "8"]) == 0  # fmt: skip
    (row,) = lb.read_rows(tmp_path / "e.csv")
    assert row["family"] == "learned" and int(row["packing"]) == 8
    assert int(row["train_seed"]) == cfg["seed"]
    committed = [r for r in lb.read_rows(ROOT / "docs" / "leaderboard_episodes.csv")
                 if r["policy"] == policy and int(r["packing"]) == 8]  # fmt: skip
    # bit for bit on the machine that wrote the row; another CPU may round a last bit
    # differently and the medium amplifies it (~1% per ulp of one action, docs/leaderboard.md),
    # so across machines the same model is only required to play the same gait
    assert float(row["return"]) == pytest.approx(float(committed[0]["return"]), rel=0.15)


def test_a_learned_episode_does_not_depend_on_its_batch(tmp_path: Path) -> None:
    """A packing's learned episode is the same alone and batched with another packing: the
    policy is evaluated one env at a time (a batched matrix product may round differently)."""
    from agents.rl import leaderboard as lb

    if int(np.__version__.split(".")[0]) < 2:
        pytest.skip("the committed models were pickled under NumPy 2")
    actions, kw, _ = lb.model_actions(ROOT / "models" / "v1_residual_s0")
    (alone,) = lb.run_episodes(actions, [8], kw)
    batched = lb.run_episodes(actions, [9, 8], kw)
    assert [int(s["packing"]) for s in batched] == [9, 8]
    assert batched[1]["return"] == alone["return"]
    assert batched[1]["net_progress"] == alone["net_progress"]


def test_a_numpy_2_pickle_under_numpy_1_gets_a_clear_error() -> None:
    from agents.rl import evaluate as ev

    with pytest.raises(RuntimeError, match=r"m\.zip: saved with NumPy 2.*numpy>=2") as info:
        with ev._saved_with_numpy_2(Path("m.zip")):
            raise ModuleNotFoundError("No module named 'numpy._core'", name="numpy._core")
    assert isinstance(info.value.__cause__, ModuleNotFoundError)
    with pytest.raises(ModuleNotFoundError):  # any other missing module is not ours to explain
        with ev._saved_with_numpy_2(Path("m.zip")):
            raise ModuleNotFoundError("No module named 'gym'", name="gym")
