"""PPO, SAC and TQC through `undulate train` with real SB3 on the real env, kept tiny: each trains,
saves, reloads by its saved config's algorithm and predicts; zero_init_action gives the action 0
at step 0 and training moves it; a time-feature model replays through `undulate evaluate`; an
off-policy training interrupted after a checkpoint and resumed is the uninterrupted one."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from agents import cli
from agents.rl.algorithms import algorithm_class
from agents.rl.evaluate import evaluate, load_model
from agents.rl.train import ConfigError, json_schema, load_train_config

#: 8-step episodes on one packing (no reset noise: every reset is the same state).
ENV = {"action_mode": "angle", "n_packings": 1, "max_episode_steps": 8}
HYPERPARAMETERS = {
    "ppo": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
    "sac": {"learning_starts": 8, "batch_size": 8, "buffer_size": 64},
    "tqc": {"learning_starts": 8, "batch_size": 8, "buffer_size": 64,
            "top_quantiles_to_drop_per_net": 1},
}  # fmt: skip


def config(algorithm: str, **over) -> dict:
    policy = {"net_arch": [8, 8], "zero_init_action": True}
    if algorithm == "tqc":
        policy["n_quantiles"] = 3
    return {"algorithm": algorithm, "seed": 0, "n_envs": 1, "n_timesteps": 32,
            "checkpoint_freq": 16, "time_feature": True, "env_kwargs": ENV,
            "hyperparameters": HYPERPARAMETERS[algorithm], "policy_kwargs": policy,
            **over}  # fmt: skip


def write(tmp: Path, cfg: dict) -> str:
    path = tmp / f"{cfg['algorithm']}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return str(path)


@pytest.fixture(scope="module", params=["ppo", "sac", "tqc"])
def trained(request, tmp_path_factory) -> tuple[str, Path]:
    algorithm = request.param
    tmp = tmp_path_factory.mktemp(algorithm)
    out = tmp / "run"
    assert cli.main(["train", write(tmp, config(algorithm)), "--out", str(out), "--quiet"]) == 0
    return algorithm, out


def test_each_algorithm_trains_saves_reloads_and_predicts(trained) -> None:
    algorithm, out = trained
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["algorithm"] == algorithm and saved["time_feature"] is True
    model, cfg, vecnorm = load_model(out)
    assert isinstance(model, algorithm_class(algorithm)) and model.num_timesteps == 32
    assert model.observation_space.shape == (16,)  # 15 observations + the remaining time
    obs = vecnorm.normalize_obs(np.zeros((1, 16), dtype=np.float32))
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (1, 1) and np.all(np.abs(action) <= 1.0)
    ck = out / "checkpoints"
    assert sorted(p.name for p in ck.glob("ppo_*_steps.zip")) == [
        "ppo_0_steps.zip", "ppo_16_steps.zip", "ppo_32_steps.zip"]  # fmt: skip
    buffers = sorted(p.name for p in ck.glob("ppo_replay_buffer_*"))
    assert buffers == ([] if algorithm == "ppo" else ["ppo_replay_buffer_32_steps.pkl"])


def test_zero_init_action_plays_action_0_until_training_moves_it(trained) -> None:
    algorithm, out = trained
    obs = np.random.default_rng(0).normal(0.0, 3.0, size=(64, 16)).astype(np.float32)
    first, _, _ = load_model(out / "checkpoints" / "ppo_0_steps.zip")
    action, _ = first.predict(obs, deterministic=True)
    assert action.shape == (64, 1) and np.all(action == 0.0)  # exactly, for every observation
    last, _, _ = load_model(out)
    action, _ = last.predict(obs, deterministic=True)
    assert np.any(action != 0.0)  # not a freeze


def test_a_time_feature_model_replays_through_evaluate(trained, tmp_path) -> None:
    algorithm, out = trained
    res = evaluate(out, seeds=[2], omegas=[100.0], max_episode_steps=3, out=tmp_path,
                   constant_push=False)  # fmt: skip
    assert [r["policy"] for r in res["summary"]] == ["ppo", "sinusoid"]
    assert res["summary"][0]["n"] == 1


def test_the_time_feature_of_the_vector_env_is_sb3_contribs() -> None:
    """VecTimeFeature over the batched env appends what TimeFeatureWrapper appends to one env,
    in its terminal observation too."""
    from agents.rl.time_feature import VecTimeFeature, wrap_env
    from undulate_env.granular_intruder import GranularIntruderEnv
    from undulate_env.sb3 import make_sb3_vec_env

    kw = {**ENV, "max_episode_steps": 3}
    venv = VecTimeFeature(make_sb3_vec_env(num_envs=1, **kw), 3)
    env = wrap_env(GranularIntruderEnv(**kw), 3)
    venv.seed(0)
    got = [venv.reset()[0]]
    want = [env.reset(seed=0)[0]]
    for _ in range(3):
        obs, _, dones, infos = venv.step(np.zeros((1, 1), dtype=np.float32))
        one, _, term, trunc, _ = env.step(np.zeros(1, dtype=np.float32))
        got.append(infos[0]["terminal_observation"] if dones[0] else obs[0])
        want.append(one)
    assert dones[0] and (term or trunc)
    assert [g[-1] for g in got] == [1.0, np.float32(2 / 3), np.float32(1 / 3), 0.0]
    for g, w in zip(got, want, strict=True):
        assert g.dtype == w.dtype and np.array_equal(g, w)
    assert obs[0][-1] == 1.0  # the next episode's first observation
    venv.close()


def _parameters(model) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in model.policy.state_dict().items()}


@pytest.mark.parametrize("algorithm", ["sac"])
def test_an_interrupted_off_policy_training_resumes_as_the_uninterrupted_one(
    algorithm: str, tmp_path: Path
) -> None:
    """SAC with gSDE and VecNormalize, cut after its checkpoint at step 16 (the steps it ran
    past it, to 20, are lost) and resumed to 24: the same parameters, entropy coefficient,
    normalisation statistics, replay buffer and random state as one run to 24. The checkpoint
    is at the end of an episode and every reset of this env is the same state; from the middle
    of an episode the resumed training would start a new one, and differ from there on."""
    hp = {**HYPERPARAMETERS[algorithm], "use_sde": True, "sde_sample_freq": 4}
    cfg = write(tmp_path, config(algorithm, hyperparameters=hp, n_timesteps=24,
                                 checkpoint_freq=8))  # fmt: skip
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert cli.main(["train", cfg, "--out", str(whole), "--quiet"]) == 0
    assert cli.main(["train", cfg, "--out", str(cut), "--quiet", "--n-timesteps", "20"]) == 0
    for name in ("model.zip", "vecnormalize.pkl"):
        (cut / name).unlink()
    assert not (cut / "checkpoints" / "ppo_20_steps.zip").exists()  # 20: no checkpoint
    assert cli.main(["train", cfg, "--out", str(cut), "--quiet", "--resume"]) == 0
    info = yaml.safe_load((cut / "train_info.json").read_text())
    assert (info["segments"][-1]["resumed_from"], info["timesteps"]) == (16, 24)
    a, _, norm_a = load_model(whole)
    b, _, norm_b = load_model(cut)
    assert a.num_timesteps == b.num_timesteps == 24
    pa, pb = _parameters(a), _parameters(b)
    assert pa.keys() == pb.keys()
    for key in pa:
        assert torch.equal(pa[key], pb[key]), key
    assert torch.equal(a.log_ent_coef, b.log_ent_coef)
    assert np.array_equal(norm_a.obs_rms.mean, norm_b.obs_rms.mean)
    assert np.array_equal(norm_a.ret_rms.var, norm_b.ret_rms.var)
    for name in ("replay_buffer", "random_state"):  # the checkpoints at 24: the same moment
        with open(whole / "checkpoints" / f"ppo_{name}_24_steps.pkl", "rb") as f:
            sa = pickle.load(f)
        with open(cut / "checkpoints" / f"ppo_{name}_24_steps.pkl", "rb") as f:
            sb = pickle.load(f)
        if name == "replay_buffer":
            assert sa.pos == sb.pos == 24
            for key in ("observations", "actions", "rewards", "next_observations", "dones"):
                assert np.array_equal(getattr(sa, key), getattr(sb, key)), key
        else:
            assert torch.equal(sa["torch"], sb["torch"])
            assert all(np.array_equal(x, y) for x, y in zip(sa["numpy"], sb["numpy"], strict=True))


def test_the_schema_names_the_field_and_what_it_accepts() -> None:
    base = config("sac")
    cases = [
        ({**base, "algorithm": "dqn"},
         r"^algorithm: got 'dqn'; must be one of 'ppo', 'sac', 'tqc'"),
        ({**base, "hyperparameters": {"n_steps": 64}},
         r"^hyperparameters\.n_steps: unknown key 'n_steps' .*accepted keys: learning_rate, "
         r"buffer_size"),
        ({**base, "policy_kwargs": {"ortho_init": True}}, r"^policy_kwargs\.ortho_init: unknown"),
        ({**base, "hyperparameters": {"ent_coef": "automatic"}},
         r"^hyperparameters\.ent_coef: got 'automatic'; must be a number > 0, 'auto' or"),
        ({**base, "hyperparameters": {"tau": 0.0}}, r"^hyperparameters\.tau: got 0.0; must be in"),
        ({**base, "hyperparameters": {"train_freq": [4, "epoch"]}},
         r"^hyperparameters\.train_freq: got \[4, 'epoch'\]; must be an integer >= 1"),
        ({**config("tqc"), "hyperparameters": {"top_quantiles_to_drop_per_net": 3}},
         r"^hyperparameters\.top_quantiles_to_drop_per_net: got 3; must be < policy_kwargs"),
        ({**config("ppo"), "hyperparameters": {"buffer_size": 10}},
         r"^hyperparameters\.buffer_size: unknown key"),
        ({**base, "time_feature": "yes"}, r"^time_feature: got 'yes'; must be a boolean"),
    ]  # fmt: skip
    for raw, message in cases:
        with pytest.raises(ConfigError, match=message):
            load_train_config(raw)
    ok = load_train_config({**base, "hyperparameters": {"ent_coef": "auto_0.1",
                                                        "train_freq": [1, "episode"]}})
    assert ok["hyperparameters"] == {"ent_coef": "auto_0.1", "train_freq": [1, "episode"]}
    # a config without the new keys is PPO without the time feature, as before
    old = load_train_config({"n_envs": 2})
    assert old["algorithm"] == "ppo" and old["time_feature"] is False
    branches = {b["if"]["properties"]["algorithm"]["const"]: b for b in json_schema()["allOf"]}
    assert set(branches) == {"ppo", "sac", "tqc"}
    assert "required" not in branches["ppo"]["if"]  # no algorithm key: PPO


@pytest.mark.parametrize("name", ["ppo_unknown_medium", "sac_unknown_medium",
                                  "tqc_unknown_medium", "ppo_unknown_force",
                                  "tqc_unknown_force"])  # fmt: skip
def test_the_unknown_medium_configs_load(name: str) -> None:
    from undulate_env.schedules import SEARCH_BOUNDS

    path = Path(__file__).resolve().parents[1] / "configs" / "ppo" / f"{name}.yaml"
    cfg = load_train_config(path)
    assert cfg["algorithm"] == name.split("_")[0] and cfg["time_feature"] is True
    task = "Force" if name.endswith("force") else "Medium"
    assert cfg["env_id"] == f"GranularIntruderUnknown{task}-v0" and cfg["n_timesteps"] == 300_000
    assert cfg["policy_kwargs"]["zero_init_action"] is True
    kw = cfg["env_kwargs"]
    assert kw["action_mode"] == "schedule_residual"
    lo, hi = SEARCH_BOUNDS["bias"]
    assert np.degrees(kw["residual_scale"] * (hi - lo)) == pytest.approx(30.0)  # a = 1: +30 deg
