"""GranularIntruderUnknownForce-v0: each episode is v1's at phi = 0.80 and the drawn drive force
F0 (same state, rewards, summary), the observed forces are in units of one fixed reference (so
they differ from v1's by F0 / F_ref exactly), the draw is seeded as documented and covers every
force, and bad arguments are refused by name, by the env and by the trainer."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding

import undulate_env
from tests.test_unknown_medium import rollout  # the same swing, v1 against the drawn medium
from undulate_env import UNKNOWN_FORCE_ENV_ID, UNKNOWN_MEDIUM_ENV_ID
from undulate_env.task import TaskSpec
from undulate_env.unknown_medium import UnknownMediumEnv

STEPS = 10
#: Short episodes from rest keep the test fast; the warm start is v1's and tested there.
FAST = {"warmup_time": 0.0, "max_episode_steps": STEPS}
#: Seeds of packing 1 (seed % 8): one packing to prepare for all the draws.
SEEDS = [1 + 8 * i for i in range(12)]
FORCES = undulate_env.UNKNOWN_FORCE_DRIVE_FORCES
REFERENCE = undulate_env.UNKNOWN_FORCE_REFERENCE


def _columns(structure: dict[str, int], names: tuple[str, ...]) -> list[int]:
    """The observation's indices of the blocks ``names`` (in the structure's order)."""
    out, start = [], 0
    for name, size in structure.items():
        if name in names:
            out += list(range(start, start + size))
        start += size
    return out


def test_the_registration_and_its_constants():
    spec = gym.spec(UNKNOWN_FORCE_ENV_ID)
    assert spec.max_episode_steps == gym.spec(UNKNOWN_MEDIUM_ENV_ID).max_episode_steps == 250
    assert spec.vector_entry_point is None
    assert spec.kwargs == {**undulate_env.V1_DEFAULTS, "packing_fractions": (0.80,),
                           "drive_forces": (0.5, 0.8, 1.5),
                           "observation_force_reference": 0.8}  # fmt: skip
    assert FORCES == (0.5, 0.8, 1.5) and REFERENCE == 0.8


@pytest.mark.parametrize("force", [0.5, 1.5])
def test_an_episode_is_v1s_episode_at_the_drawn_force(force):
    """The same state, rewards and summary as v1 at (0.80, F0); the observed forces (sectors,
    contact force, drive work) differ by exactly F0 / F_ref, the rest bit for bit."""
    kw = {**FAST, "observe_interval": True, "observation_horizon": STEPS}
    env = gym.make(UNKNOWN_FORCE_ENV_ID, **kw)
    v1 = gym.make("GranularIntruder-v1", packing_fraction=0.80, F0=force, **kw)
    obs_f, rew_f, info_f = rollout(env, 1, {"F0": force}, STEPS)
    obs_1, rew_1, info_1 = rollout(v1, 1, steps=STEPS)
    np.testing.assert_array_equal(rew_f, rew_1)
    summary_f, summary_1 = env.unwrapped.episode_summary(), v1.unwrapped.episode_summary()
    assert summary_f.pop("F0") == force and summary_f.pop("packing_fraction") == 0.80
    assert summary_f == summary_1
    assert all(i["F0"] == force and i["packing_fraction"] == 0.80 for i in info_f)
    structure = env.unwrapped.observation_structure
    forces = _columns(structure, ("force_sectors", "contact_force", "interval_work"))
    assert len(forces) == 8 + 2 + 1
    others = [i for i in range(obs_f.shape[1]) if i not in forces]
    np.testing.assert_array_equal(obs_f[:, others], obs_1[:, others])
    np.testing.assert_allclose(obs_f[:, forces], obs_1[:, forces] * (force / REFERENCE),
                               rtol=1e-6, atol=1e-7)  # fmt: skip
    assert np.abs(obs_1[1:, forces]).max() > 0.1  # the blocks compared are not all zeros
    assert env.unwrapped.task.observation_force_reference == REFERENCE
    assert v1.unwrapped.task.observation_force_reference == force  # v1: F0 itself


def test_the_amplitude_mode_observes_the_force_in_units_of_the_reference():
    env = UnknownMediumEnv(packing_fractions=(0.80,), drive_forces=FORCES,
                           observation_force_reference=REFERENCE, action_mode="amplitude",
                           **FAST)  # fmt: skip
    for force in FORCES:
        obs, info = env.reset(seed=1, options={"F0": force})
        assert info["drive_amplitude"] == pytest.approx(force)  # |F| = F0 at reset
        assert obs[5] == pytest.approx(force / REFERENCE, rel=1e-6)


def test_the_force_is_drawn_from_the_seed_as_documented_and_covers_every_force():
    env = gym.make(UNKNOWN_FORCE_ENV_ID, **FAST)
    drawn = [env.reset(seed=s)[1]["F0"] for s in SEEDS]
    assert drawn == [env.reset(seed=s)[1]["F0"] for s in SEEDS]
    assert set(drawn) == set(FORCES)
    # the draw: one integers(n_media) of the generator seeded by s, over (phi, F0) phi first
    media = list(env.unwrapped.media)
    assert media == [(0.80, f) for f in FORCES]
    expected = [media[int(seeding.np_random(s)[0].integers(len(media)))][1] for s in SEEDS]
    assert drawn == expected


def test_the_unknown_medium_draw_is_unchanged():
    """One medium per packing fraction, the same single call: phi = PACKING_FRACTIONS[k]."""
    env = UnknownMediumEnv(**FAST)
    phis = undulate_env.UNKNOWN_MEDIUM_PACKING_FRACTIONS
    assert list(env.media) == [(phi, 0.8) for phi in phis] and env.drive_forces == (0.8,)
    for s in SEEDS[:4]:
        k = int(seeding.np_random(s)[0].integers(len(phis)))
        _, info = env.reset(seed=s)
        assert info["packing_fraction"] == phis[k] and "F0" not in info
    assert "F0" not in env.episode_summary()


def test_options_pick_the_medium():
    env = UnknownMediumEnv(packing_fractions=(0.80,), drive_forces=FORCES, **FAST)
    _, info = env.reset(seed=1, options={"packing_fraction": 0.80, "F0": 1.5, "packing": 2})
    assert (info["packing_fraction"], info["F0"], info["packing_seed"]) == (0.80, 1.5, 2)
    assert env.F0 == env.task.F0 == 1.5 and env.packing_fraction == 0.80
    assert env.reset(seed=1, options={"F0": 0.5})[1]["F0"] == 0.5
    # the packing fraction alone draws the force (the same call as no option)
    assert (env.reset(seed=9, options={"packing_fraction": 0.80})[1]["F0"]
            == env.reset(seed=9)[1]["F0"])  # fmt: skip
    with pytest.raises(ValueError, match=r"options\['F0'\]: got 1.0; .*drive_forces"):
        env.reset(seed=1, options={"F0": 1.0})
    with pytest.raises(ValueError, match=r"options\['packing_fraction'\]: got 0.79"):
        env.reset(seed=1, options={"packing_fraction": 0.79})
    # without drive_forces the one force is the task's: F0 names it, another is refused
    one = UnknownMediumEnv(packing_fractions=(0.80,), F0=1.5, **FAST)
    assert one.drive_forces == (1.5,) and one.reset(seed=1, options={"F0": 1.5})[0] is not None
    with pytest.raises(ValueError, match=r"options\['F0'\]"):
        one.reset(seed=1, options={"F0": 0.8})


def test_the_observation_space_and_structure_are_the_same_across_media():
    env = gym.make(UNKNOWN_FORCE_ENV_ID, **FAST, observe_interval=True, observation_horizon=STEPS)
    shapes = set()
    for force in FORCES:
        obs, _ = env.reset(seed=1, options={"F0": force})
        assert env.observation_space.contains(obs)
        task = env.unwrapped.task
        assert task.F0 == force and task.observation_force_reference == REFERENCE
        assert task.observation_structure == env.unwrapped.observation_structure
        assert task.observation_space() == env.observation_space
        shapes.add(obs.shape)
    assert shapes == {(15 + 6,)}


@pytest.mark.parametrize(("value", "match"), [
    ([], "drive_forces: got"),
    ((0.5, 0.5), "distinct"),
    ((0.5, -1.0), "drive_forces: got -1.0"),
    ((0.5, 0.0), "drive_forces: got 0.0"),
    ((0.5, math.inf), "drive_forces: got inf"),
    ((0.5, math.nan), "drive_forces: got nan"),
    (("x",), "drive_forces: got 'x'"),
    ((True,), "drive_forces: got True"),
    ("0.5", "drive_forces: got '0.5'"),
    (0.5, "drive_forces: got 0.5"),
])  # fmt: skip
def test_bad_drive_forces_are_refused_by_name(value, match):
    with pytest.raises(ValueError, match=match):
        UnknownMediumEnv(packing_fractions=(0.80,), drive_forces=value, **FAST)


def test_an_f0_with_drive_forces_is_refused_naming_both():
    with pytest.raises(ValueError, match=r"F0: got 1.0 with drive_forces = \(0.5, 0.8\)"):
        UnknownMediumEnv(packing_fractions=(0.80,), drive_forces=(0.5, 0.8), F0=1.0, **FAST)
    with pytest.raises(ValueError, match="F0: got 1.0 with drive_forces"):
        gym.make(UNKNOWN_FORCE_ENV_ID, F0=1.0, **FAST)
    # with drive_forces=None the id plays the given F0 (one medium)
    env = gym.make(UNKNOWN_FORCE_ENV_ID, drive_forces=None, F0=1.0, **FAST)
    assert env.unwrapped.drive_forces == (1.0,)


def test_the_observation_force_reference_is_validated_and_defaults_to_f0():
    assert TaskSpec().observation_force_reference == TaskSpec().F0 == 0.8
    assert TaskSpec(F0=1.5).observation_force_reference == 1.5
    spec = TaskSpec(F0=1.5, observation_force_reference=0.8)
    assert spec.observation_force_reference == 0.8
    assert TaskSpec(**{n: getattr(spec, n) for n in TaskSpec.argument_names()}) == spec
    for bad in (0.0, -0.8, math.inf, math.nan, "x", True):
        with pytest.raises(ValueError, match="observation_force_reference: got"):
            TaskSpec(observation_force_reference=bad)
    # the medium env without a reference: one for every force, the preset's F0
    env = UnknownMediumEnv(packing_fractions=(0.80,), drive_forces=(0.5, 1.5), **FAST)
    assert {e.task.observation_force_reference for e in env.media.values()} == {0.8}


def test_the_trainer_accepts_the_id_and_checks_its_keywords(tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.rl.train import ENV_IDS, ConfigError, load_train_config
    from undulate_env.sb3 import make_sb3_vec_env

    assert UNKNOWN_FORCE_ENV_ID in ENV_IDS
    cfg = load_train_config("configs/ppo/tqc_unknown_force.yaml")
    assert cfg["env_id"] == UNKNOWN_FORCE_ENV_ID and cfg["algorithm"] == "tqc"
    recipe = load_train_config("configs/ppo/tqc_unknown_medium.yaml")  # the same but the id
    # the same recipe; the base schedule and its ratio are the force mixture's robust schedule
    keep = ("residual_schedule", "dinkelbach_ratio")
    assert {**cfg, "env_id": UNKNOWN_MEDIUM_ENV_ID, "env_kwargs": {
        **cfg["env_kwargs"], **{k: recipe["env_kwargs"][k] for k in keep}}} == recipe
    assert cfg["env_kwargs"]["residual_schedule"]["waveform"] == "sine"
    base = {"env_id": UNKNOWN_FORCE_ENV_ID, "env_kwargs": {"drive_forces": [0.5, 1.5]}}
    assert load_train_config(base)["env_kwargs"] == {"drive_forces": [0.5, 1.5]}
    for env_kwargs, match in (({"drive_forces": [0.5, -1.0]}, "env_kwargs.drive_forces: got"),
                              ({"F0": 1.0}, "env_kwargs.F0: got 1.0 with drive_forces"),
                              ({"observation_force_reference": 0.0},
                               "env_kwargs.observation_force_reference: got 0.0"),
                              ({"packing_fractions": [0.5]}, "env_kwargs.packing_fraction")):
        with pytest.raises(ConfigError, match=match):
            load_train_config({**base, "env_kwargs": env_kwargs})
    with pytest.raises(ConfigError, match="env_kwargs.drive_forces: unknown key"):
        load_train_config({"env_id": "GranularIntruder-v1", "env_kwargs": {"drive_forces": [1]}})
    venv = make_sb3_vec_env(2, UNKNOWN_FORCE_ENV_ID, **FAST)
    assert isinstance(venv, DummyVecEnv)
    venv.close()


def test_sb3_trains_on_the_task(tmp_path):
    """A real (tiny) SB3 training on the id, through the CLI (about 20 s): it runs and logs its
    episodes."""
    import csv

    import yaml

    from agents import cli

    cfg = {"seed": 0, "env_id": UNKNOWN_FORCE_ENV_ID, "n_envs": 2, "n_timesteps": 32,
           "hyperparameters": {"n_steps": 16, "batch_size": 32, "n_epochs": 1},
           "policy_kwargs": {"net_arch": [8]},
           "env_kwargs": {"action_mode": "angle", "n_packings": 2, "max_episode_steps": 8,
                          "warmup_time": 0.0}}  # fmt: skip
    path = tmp_path / "uf.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert cli.main(["train", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    with open(tmp_path / "out" / "episodes.csv") as f:
        assert len(list(csv.DictReader(f))) == 32 // 8
    # `undulate evaluate` replays the model and its baselines on the task itself: each seed's
    # episode draws the same (phi, F0) for every policy
    from agents.rl.evaluate import evaluate

    res = evaluate(tmp_path / "out", seeds=[2], omegas=[100.0], max_episode_steps=3,
                   out=tmp_path / "eval")  # fmt: skip
    assert [r["policy"] for r in res["summary"]] == ["ppo", "sinusoid", "constant"]
