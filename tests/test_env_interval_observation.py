"""``observe_interval``: the blocks it appends to the observation (the env docstring's table),
each against an independent computation: the contact force against the engine's own force
accumulator and the contact table, the interval's progress and work against the info fields,
t / T against the step count, the previous action against the action passed, the applied
schedule against ``vector_from_schedule``; and the blocks before them, the rewards and the
info are those of the same episode without them, bit for bit."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import undulate_env
from dem_core.measurement.observables import intruder_contact_force
from undulate_env import UNKNOWN_MEDIUM_ENV_ID, V1_DEFAULTS, GranularIntruderEnv, Schedule
from undulate_env.schedules import vector_from_schedule
from undulate_env.task import TaskSpec
from undulate_env.vector import GranularIntruderVectorEnv

STEPS = 8
#: v1 from rest keeps the tests short (the warm start is tested in test_env_v1); the env's own
#: max_episode_steps (built directly, not by gym.make, whose keyword is its TimeLimit's) ends
#: the episode with the summary and is the horizon T of t / T.
FAST = {**V1_DEFAULTS, "warmup_time": 0.0, "max_episode_steps": STEPS, "n_packings": 2}
BASE = Schedule(omega=300.0, amplitude=math.radians(30), bias=math.radians(5), waveform="triangle")
RESIDUAL = {"action_mode": "schedule_residual", "residual_schedule": BASE.as_dict(),
            "residual_scale": 0.25, "omega_min": 40.0, "omega_max": 500.0}  # fmt: skip
#: (keywords, actions): one scalar mode and the residual mode, with clipped actions in each
MODES = {
    "angle": ({}, [[0.0], [0.5], [-1.7], [0.2], [1.0], [-0.3], [3.0], [0.0]]),
    "frequency": ({"action_mode": "frequency"}, [[0.3]] * 4 + [[-2.0]] * 4),
    "schedule_residual": (RESIDUAL, [[0, 0, 0], [0.5, -0.3, 0.2], [2.0, 0.0, -2.0],
                                     [-1.0, 1.0, 0.1], [0, 0, 0], [0.3, 0.3, -0.3],
                                     [0.0, -4.0, 0.0], [0.1, 0.1, 0.1]]),
}  # fmt: skip


def _env(mode: str, **kw):
    kwargs, _ = MODES[mode]
    return GranularIntruderEnv(**FAST, **kwargs, **kw)


def _episode(env, actions, seed: int = 1):
    obs, info = env.reset(seed=seed)
    observations, rewards, infos = [obs], [], [info]
    for a in actions:
        obs, r, term, trunc, info = env.step(np.asarray(a, dtype=np.float32))
        observations.append(obs)
        rewards.append(r)
        infos.append(info)
    return np.array(observations), np.array(rewards), infos


def _blocks(env, obs: np.ndarray) -> dict[str, np.ndarray]:
    """The observation's blocks by name (``observation_structure``'s order)."""
    out, m = {}, 0
    for name, size in env.unwrapped.observation_structure.items():
        out[name] = obs[..., m:m + size]
        m += size
    assert m == obs.shape[-1]
    return out


@pytest.mark.parametrize("mode", list(MODES))
def test_the_blocks_are_appended_and_change_nothing_else(mode) -> None:
    _, actions = MODES[mode]
    off, on = _env(mode), _env(mode, observe_interval=True)
    n_off = off.observation_space.shape[0]
    extra = 11 if mode == "schedule_residual" else 6
    assert on.observation_space.shape == (n_off + extra,)
    structure = on.unwrapped.observation_structure
    assert list(structure)[:len(off.unwrapped.observation_structure)] == list(
        off.unwrapped.observation_structure)
    assert sum(structure.values()) == n_off + extra
    assert on.unwrapped.task.observation_horizon == STEPS  # from max_episode_steps
    obs_off, rew_off, info_off = _episode(off, actions)
    obs_on, rew_on, info_on = _episode(on, actions)
    assert obs_on.dtype == np.float32 and obs_on.shape == (STEPS + 1, n_off + extra)
    np.testing.assert_array_equal(obs_on[:, :n_off], obs_off)
    np.testing.assert_array_equal(rew_on, rew_off)
    for a, b in zip(info_on, info_off, strict=True):
        assert a.keys() == b.keys()
        assert {k: v for k, v in a.items() if k != "episode_summary"} == {
            k: v for k, v in b.items() if k != "episode_summary"}
        assert a.get("episode_summary") == b.get("episode_summary")


@pytest.mark.parametrize("mode", ["angle", "schedule_residual"])
def test_the_force_block_is_the_contact_resultant_the_engine_applies(mode) -> None:
    """Against the engine's own accumulator: a copy of the state stepped once has summed, in
    its force loop, the contact forces of this state (no drive, no basal friction); and against
    the contact table summed in NumPy."""
    _, actions = MODES[mode]
    env = _env(mode, observe_interval=True)
    obs, _ = env.reset(seed=1)
    F0 = env.unwrapped.task.F0
    forces = []
    for k in range(STEPS + 1):
        sim = env.unwrapped.sim
        block = _blocks(env, obs)["contact_force"].astype(np.float64) * F0
        table = np.array(intruder_contact_force(sim))
        probe = sim.copy()
        probe.run(1)
        fx, fy, _ = probe.last_contact_forces()
        engine = np.array([fx[sim.system.intruder], fy[sim.system.intruder]])
        assert np.abs(engine).max() > 1e-3 * F0  # the intruder is pressed: a real test
        np.testing.assert_allclose(table, engine, rtol=1e-9, atol=1e-12 * F0)
        np.testing.assert_allclose(block, engine, rtol=2e-6, atol=1e-6 * F0)  # float32
        forces.append(block)
        if k < STEPS:
            obs, *_ = env.step(np.asarray(actions[k], dtype=np.float32))
    # the medium resists the forward drive: the mean contact force points backwards
    assert np.mean(np.array(forces)[1:, 0]) < 0.0


def test_the_resultant_counts_a_body_on_either_side_of_a_row() -> None:
    # the small preset's intruder is body 0, always a row's i in a real state: the j side is
    # checked here on synthetic rows (wall rows have j < 0)
    from dem_core.measurement.observables import ContactForces

    env = _env("angle", observe_interval=True).unwrapped
    env.reset(seed=1)
    assert env.sim.system.intruder == 0

    def rows(ci, cj, fx, fy):
        z = np.zeros(len(ci))
        return ContactForces(i=np.array(ci), j=np.array(cj), fx=np.array(fx), fy=np.array(fy),
                             fn=z, ft=z, overlap=z, px=z, py=z)  # fmt: skip

    both = rows([3, 2, 0, 0], [0, -1, 5, -2], [1.0, 2.0, 4.0, 8.0], [0.5, 0.25, -1.0, 3.0])
    assert intruder_contact_force(env.sim, forces=both) == (-1.0 + 4.0 + 8.0, -0.5 - 1.0 + 3.0)
    away = rows([3, 2], [5, -1], [1.0, 2.0], [0.5, 0.25])
    assert intruder_contact_force(env.sim, forces=away) == (0.0, 0.0)


@pytest.mark.parametrize("mode", list(MODES))
def test_interval_blocks_are_the_info_differences_and_the_step_count(mode) -> None:
    _, actions = MODES[mode]
    env = _env(mode, observe_interval=True)
    obs, _, infos = _episode(env, actions)
    task = env.unwrapped.task
    d, F0 = task.intruder_diameter, task.F0
    b = _blocks(env, obs)
    x = np.array([i["x_position"] for i in infos])
    work = np.array([0.0] + [i["drive_work"] for i in infos[1:]])
    f32 = np.float32
    np.testing.assert_allclose(b["interval_progress"][:, 0], np.diff(x, prepend=x[0]) / d,
                               rtol=1e-6, atol=1e-9)  # fmt: skip
    np.testing.assert_array_equal(b["interval_work"][:, 0],
                                  (np.maximum(work, 0.0) / (F0 * d)).astype(f32))
    np.testing.assert_array_equal(b["elapsed_fraction"][:, 0],
                                  np.array([f32(k / STEPS) for k in range(STEPS + 1)]))
    assert b["elapsed_fraction"][-1, 0] == 1.0
    # over the episode: the summary's totals
    summary = infos[-1]["episode_summary"]
    assert b["interval_work"].astype(np.float64).sum() * F0 * d == pytest.approx(
        summary["total_positive_work"], rel=1e-5)
    assert b["interval_progress"].astype(np.float64).sum() * d == pytest.approx(
        summary["net_progress"], rel=1e-4, abs=1e-9)
    # the previous action: zeros at reset, then the action passed, clipped
    size = task.action_size
    expected = np.vstack([np.zeros((1, size)), np.clip(np.array(actions, dtype=np.float32), -1, 1)])
    np.testing.assert_array_equal(b["previous_action"], expected.astype(f32))


def test_the_applied_schedule_is_the_played_point_of_the_box() -> None:
    _, actions = MODES["schedule_residual"]
    env = _env("schedule_residual", observe_interval=True)
    obs, _, _ = _episode(env, actions)
    task = env.unwrapped.task
    u_base = vector_from_schedule(task.residual_schedule, task.schedule_bounds)
    applied = _blocks(env, obs)["applied_schedule"]
    # at reset (the zero action's schedule) and after each zero action: the base itself
    for k in (0, 1, 5):
        np.testing.assert_array_equal(applied[k], (2.0 * u_base - 1.0).astype(np.float32))
    # otherwise the base moved by residual_scale x the clipped action, clipped to the box
    for k, a in enumerate(actions, start=1):
        u = np.clip(u_base + task.residual_scale * np.clip(a, -1.0, 1.0), 0.0, 1.0)
        np.testing.assert_allclose(applied[k], 2.0 * u - 1.0, atol=1e-6)
    assert applied[3, 0] == 1.0  # omega's u + 0.25 is past the box's edge: clipped to it
    # in "schedule" mode the block is the action itself (the schedule of a is u = (a + 1) / 2)
    plain = GranularIntruderEnv(**FAST, action_mode="schedule", observe_interval=True)
    plain.reset(seed=1)
    a = np.array([0.2, -0.6, 0.9], dtype=np.float32)
    obs, *_ = plain.step(a)
    np.testing.assert_allclose(_blocks(plain, obs)["applied_schedule"], a, atol=1e-6)


def test_the_unknown_medium_recipe_env_takes_the_horizon_by_keyword() -> None:
    env = gym.make(UNKNOWN_MEDIUM_ENV_ID, warmup_time=0.0, observe_interval=True,
                   observation_horizon=undulate_env.V1_MAX_EPISODE_STEPS, **RESIDUAL)  # fmt: skip
    assert env.observation_space.shape == (27,)
    obs, _ = env.reset(seed=2)
    for k in range(1, 3):
        obs, *_ = env.step(np.zeros(3, dtype=np.float32))
        assert obs[20] == np.float32(k / 250)  # elapsed_fraction: n + 4, n = 16
    with pytest.raises(ValueError, match="^observation_horizon: got None"):
        gym.make(UNKNOWN_MEDIUM_ENV_ID, observe_interval=True, **RESIDUAL)


def test_the_vector_env_observes_the_same_blocks() -> None:
    kw = {**FAST, "observe_interval": True, "action_mode": "angle"}
    venv = GranularIntruderVectorEnv(num_envs=2, **kw)
    singles = [GranularIntruderEnv(**kw) for _ in range(2)]
    obs = venv.reset(seed=3)[0]
    np.testing.assert_array_equal(obs, np.stack([e.reset(seed=3 + i)[0]
                                                 for i, e in enumerate(singles)]))  # fmt: skip
    for a in (0.3, -0.5, 1.0):
        obs = venv.step(np.full((2, 1), a, dtype=np.float32))[0]
        ref = np.stack([e.step(np.array([a], dtype=np.float32))[0] for e in singles])
        np.testing.assert_array_equal(obs, ref)


@pytest.mark.parametrize(
    ("kw", "message"),
    [({"observe_interval": True}, "^observation_horizon: got None"),
     ({"observation_horizon": 10}, "^observation_horizon: got 10; only used with"),
     ({"observe_interval": True, "observation_horizon": 10, "max_episode_steps": 12},
      "^observation_horizon: got 10; must equal max_episode_steps = 12"),
     ({"observe_interval": True, "observation_horizon": 0}, "^observation_horizon: got 0"),
     ({"observe_interval": True, "observation_horizon": 2.5}, "^observation_horizon: got 2.5"),
     ({"observe_interval": "yes", "observation_horizon": 5}, "^observe_interval: got 'yes'")],
)  # fmt: skip
def test_bad_interval_keywords_name_the_field(kw, message) -> None:
    with pytest.raises(ValueError, match=message):
        TaskSpec(**kw)


def test_resolving_the_horizon_is_idempotent() -> None:
    spec = TaskSpec(observe_interval=True, max_episode_steps=40)
    assert spec.observation_horizon == 40
    assert TaskSpec(**{n: getattr(spec, n) for n in TaskSpec.argument_names()}) == spec
    assert "contact_force" not in TaskSpec().observation_structure  # off: the v1 layout


def test_gymnasiums_checker_passes_with_the_blocks() -> None:
    import warnings

    from gymnasium.utils.env_checker import check_env

    env = GranularIntruderEnv(**FAST, **RESIDUAL, observe_interval=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*infinity.*")  # Box(-inf, inf), as Swimmer's
        warnings.filterwarnings("ignore", message=".*no spec.*|.*render.*")
        check_env(env, skip_render_check=True)
