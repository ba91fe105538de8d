"""GranularIntruder-v1: the return is the episode's progress per energy (tested on recorded
episodes of several schedules), the drive's work and the resting cost, the cached warm starts,
the registrations, and the open-loop schedule family."""

from __future__ import annotations

import math
import shutil

import gymnasium as gym
import numpy as np
import pytest

import undulate_env
from agents.sweeps.policies import drive_angle
from dem_core.preparation.cache import cache_path, cached_packing
from undulate_env import V1_DEFAULTS, Schedule, schedule_from_vector
from undulate_env import packings as env_packings
from undulate_env.schedules import SEARCH_BOUNDS, WAVEFORMS, waveform_value
from undulate_env.task import TaskSpec

STEPS = 40
SCHEDULES = [
    Schedule.constant_push(),
    Schedule.paper_sinusoid(100.0),
    Schedule(omega=300.0, amplitude=math.radians(30), waveform="triangle"),
    Schedule(omega=200.0, amplitude=math.radians(20), bias=math.radians(10), waveform="square"),
    Schedule(omega=80.0, amplitude=math.radians(45), waveform="sine"),
]


def _episode(schedule: Schedule, **kw):
    # the summary at the TimeLimit's truncation comes from the EpisodeSummary wrapper
    env = undulate_env.EpisodeSummary(
        gym.make("GranularIntruder-v1", max_episode_steps=STEPS, **kw)
    )
    _, info = env.reset(seed=0)
    x0 = info["x_position"]
    rewards, work, dx = [], [], []
    for k in range(STEPS):
        a = np.array([schedule.action_at_step(k, env.unwrapped.dt)], dtype=np.float32)
        _, r, te, tr, info = env.step(a)
        rewards.append(r)
        work.append(info["drive_work"])
        dx.append(info["progress"] * env.unwrapped.task.intruder_diameter)
        if te or tr:
            break
    return env, x0, np.array(rewards), np.array(work), np.array(dx), info


@pytest.mark.parametrize("schedule", SCHEDULES, ids=[s.label() for s in SCHEDULES])
def test_return_equals_the_episode_progress_per_energy(schedule: Schedule) -> None:
    env, x0, rewards, work, _, info = _episode(schedule)
    task = env.unwrapped.task
    summary = info["episode_summary"]
    T = len(rewards) * task.control_interval
    w_plus = np.maximum(work, 0.0).sum()
    expected = task.F0 * (info["x_position"] - x0) / (w_plus + task.resting_power * T)
    assert rewards.sum() == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert summary["progress_per_energy"] == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert summary["total_positive_work"] == pytest.approx(w_plus, rel=1e-12)
    assert summary["total_positive_work"] >= summary["total_drive_work"] - 1e-15
    assert summary["episode_time"] == pytest.approx(T)
    # the running ratio is in info: its last value is the return
    assert info["running_ratio"] == pytest.approx(rewards.sum(), rel=1e-9, abs=1e-12)


def test_push_along_x_pays_its_progress_and_the_resting_cost() -> None:
    """F = F0 i: the drive's work is F0 dx interval by interval, so
    the ratio is F0 dx / (W+ + P0 T) <= F0 dx / (F0 dx + P0 T) < 1: the resting cost, not a floor,
    is what separates a slow push from a fast one."""
    env, _, rewards, work, dx, info = _episode(Schedule.constant_push())
    task = env.unwrapped.task
    # (to 1%: the ledger integrates F.v over the DEM steps, dx is the end-point difference)
    np.testing.assert_allclose(work, task.F0 * dx, rtol=1e-2, atol=1e-9)
    net = info["episode_summary"]["net_progress"]
    bound = task.F0 * net / (task.F0 * net + task.resting_power * STEPS * task.control_interval)
    assert 0 < rewards.sum() <= bound * (1 + 1e-2) < 1


def test_resting_power_default_is_the_medium_scale() -> None:
    task = gym.make("GranularIntruder-v1").unwrapped.task
    m = 7800.0 * math.pi * 0.008**2 * 0.0036  # steel disk, 16 mm x 3.6 mm
    p_ref = 0.7 * m * 9.81 * math.sqrt(9.81 * 0.016)
    assert task.resting_power == pytest.approx(p_ref, rel=1e-12)
    assert task.resting_power == pytest.approx(0.01536, rel=1e-3)
    # the ranking at 2 P0 is a different task, not a different ratio formula
    double = gym.make("GranularIntruder-v1", resting_power=2 * p_ref).unwrapped.task
    assert double.resting_power == pytest.approx(2 * p_ref)


def test_lagrangian_mode_charges_the_same_energy() -> None:
    env, _, rewards, work, dx, _ = _episode(Schedule.paper_sinusoid(100.0),
                                            reward_mode="lagrangian")  # fmt: skip
    task = env.unwrapped.task
    energy = np.maximum(work, 0.0) + task.resting_power * task.control_interval
    d = task.intruder_diameter
    expected = dx / d - 0.1 * energy / (task.F0 * d)
    np.testing.assert_allclose(rewards, expected, rtol=1e-9, atol=1e-12)


def test_registrations_v0_unchanged_v1_defaults() -> None:
    v0 = gym.make("GranularIntruder-v0")
    v1 = gym.make("GranularIntruder-v1")
    assert v0.spec.max_episode_steps == 500 and v1.spec.max_episode_steps == 250
    assert v1.spec.kwargs == V1_DEFAULTS and v0.spec.kwargs == {}
    t0, t1 = v0.unwrapped.task, v1.unwrapped.task
    assert (t0.reward_mode, t0.energy_measure, t0.warmup_time, t0.resting_power) == (
        "progress_per_energy", "dissipated", 0.0, 0.0)
    assert (t1.reward_mode, t1.energy_measure, t1.warmup_time) == (
        "episode_ratio", "drive_work", 0.2)
    assert t1.warmup_steps == 100
    venv = gym.make_vec("GranularIntruder-v1", num_envs=2)
    assert venv.unwrapped.task.reward_mode == "episode_ratio"
    assert venv.unwrapped.task.max_episode_steps == 250
    assert undulate_env.ENV_ID == "GranularIntruder-v1"


@pytest.mark.parametrize(
    ("kw", "field"),
    [({"energy_measure": "heat"}, "energy_measure"), ({"resting_power": -1.0}, "resting_power"),
     ({"reward_mode": "episode_ratio", "resting_power": 0.0}, "resting_power"),
     ({"warmup_time": -0.1}, "warmup_time"), ({"warmup_omega": float("nan")}, "warmup_omega")],
)  # fmt: skip
def test_bad_v1_keywords_name_the_field(kw, field) -> None:
    with pytest.raises(ValueError, match=field):
        TaskSpec(**kw)


def test_warm_start_is_driven_cached_and_rebuilt(tmp_path) -> None:
    spec = TaskSpec(warmup_time=0.01, cache_dir=str(tmp_path), n_packings=2)
    # the packing itself from the shared cache, copied (preparing it again would take seconds)
    src = cached_packing(spec.config, spec.packing_fraction, 1)
    shutil.copy(cache_path(spec.config, spec.packing_fraction, 1),
                cache_path(spec.config, spec.packing_fraction, 1, cache_dir=str(tmp_path)))
    env_packings._TEMPLATES.clear()
    warm = env_packings.start_template(spec, 1)
    path = env_packings.warm_path(spec, 1)
    assert path.exists() and path.parent == tmp_path
    # driven: the intruder has moved and the medium has kinetic energy
    assert warm.intruder_position[0] != src.intruder_position[0]
    assert sum(warm.kinetic_energy()) > 0.0
    assert warm.time == pytest.approx(0.01, rel=1e-9)
    # loaded again from disk: bit for bit
    env_packings._TEMPLATES.clear()
    again = env_packings.start_template(spec, 1)
    np.testing.assert_array_equal(again.state.x, warm.state.x)
    np.testing.assert_array_equal(again.state.vx, warm.state.vx)
    # a damaged file is discarded and rebuilt, to the same state
    path.write_bytes(b"not a snapshot")
    env_packings._TEMPLATES.clear()
    rebuilt = env_packings.start_template(spec, 1)
    np.testing.assert_array_equal(rebuilt.state.x, warm.state.x)
    # another warm-up is another file
    other = TaskSpec(warmup_time=0.01, warmup_omega=50.0, cache_dir=str(tmp_path), n_packings=2)
    assert env_packings.warm_path(other, 1) != path
    env_packings._TEMPLATES.clear()


def test_twin_rules_share_the_packing_file_not_the_warm_start(tmp_path) -> None:
    # coulomb_before_drive prepares the packing of coulomb bit for bit (no drive acts in a
    # preparation), but a warm-up is driven: there the two rules differ, and each env must step
    # under its own rule, in whatever order the two are made in one process
    kw = {"warmup_time": 0.004, "cache_dir": str(tmp_path), "n_packings": 1}
    plain, twin = TaskSpec(**kw), TaskSpec(basal_rule="coulomb_before_drive", **kw)
    x0 = cached_packing(plain.config, plain.packing_fraction, 0).intruder_position[0]
    shutil.copy(cache_path(plain.config, plain.packing_fraction, 0),
                cache_path(plain.config, plain.packing_fraction, 0, cache_dir=str(tmp_path)))
    assert twin.scenario(0).cache_path == plain.scenario(0).cache_path  # one packing file
    # the plain rule's key is the one it always had: the rules enter only where they differ
    assert "basal_rule" not in env_packings.warmup_payload(plain, 0)
    assert env_packings.warm_path(twin, 0) != env_packings.warm_path(plain, 0)
    env_packings._TEMPLATES.clear()
    starts = {}
    for spec in (plain, twin):
        env = gym.make("GranularIntruder-v1", basal_rule=spec.basal_rule, **kw)
        env.reset(seed=0)
        assert env.unwrapped.sim.system.basal_rule == spec.basal_rule
        starts[spec.basal_rule] = env_packings.start_template(spec, 0)
        assert starts[spec.basal_rule].system.basal_rule == spec.basal_rule
        env.close()
    # warmed under its own rule: the held intruder creeps less far than the sliding one
    crept = starts["coulomb_before_drive"].intruder_position[0] - x0
    slid = starts["coulomb"].intruder_position[0] - x0
    assert 0.0 < crept < slid
    # a warm start stored under the plain key by a twin (as before the rules entered the key) is
    # discarded and rebuilt under the plain rule
    path = env_packings.warm_path(plain, 0)
    want = env_packings.json_hash(env_packings.warmup_payload(plain, 0))
    env_packings.save_snapshot(starts["coulomb_before_drive"], path, {"warmup_key": want})
    env_packings._TEMPLATES.clear()
    rebuilt = env_packings.start_template(plain, 0)
    assert rebuilt.system.basal_rule == "coulomb"
    np.testing.assert_array_equal(rebuilt.state.x, starts["coulomb"].state.x)
    env_packings._TEMPLATES.clear()


# ------------------------------------------------------------------------------ schedules
def test_paper_sinusoid_is_the_triangle_of_swing_pi_over_2() -> None:
    t = np.linspace(0.0, 0.2, 2001)
    s = Schedule.paper_sinusoid(100.0)
    expected = np.array([drive_angle(100.0 * ti) for ti in t])
    np.testing.assert_allclose(s.angle(t), expected, atol=1e-12)
    assert s.label() == "sinusoid_w100"


def test_waveforms_and_the_push() -> None:
    phi = np.linspace(-10, 10, 1001)
    for w in WAVEFORMS:
        v = waveform_value(w, phi)
        assert np.all(np.abs(v) <= 1.0)
    np.testing.assert_allclose(waveform_value("sine", phi), np.sin(phi))
    assert set(np.unique(waveform_value("square", phi))) == {-1.0, 1.0}
    push = Schedule.constant_push()
    assert push.action_at_step(np.arange(10), 0.002).tolist() == [0.0] * 10
    assert push.label() == "push" and math.isinf(push.period())
    # bias + swing beyond pi/2 is clipped to the action space
    s = Schedule(omega=10.0, amplitude=math.radians(80), bias=math.radians(30), waveform="square")
    a = s.action_at_step(np.arange(400), 0.002)  # 0.8 s > one period
    assert a.max() == 1.0 and a.min() == pytest.approx(-50 / 90)
    # the midpoint rule
    tri = Schedule(omega=300.0, amplitude=0.5, waveform="triangle")
    assert tri.action_at_step(3, 0.002) == pytest.approx(tri.angle(0.007) / (0.5 * math.pi))
    assert Schedule.from_dict(tri.as_dict()) == tri


def test_schedule_from_vector_spans_the_box() -> None:
    lo = schedule_from_vector((0, 0, 0), "sine")
    hi = schedule_from_vector((1, 1, 1), "square")
    assert lo.omega == pytest.approx(SEARCH_BOUNDS["omega"][0])
    assert hi.omega == pytest.approx(SEARCH_BOUNDS["omega"][1])
    assert (lo.amplitude, hi.amplitude) == pytest.approx(SEARCH_BOUNDS["amplitude"])
    assert (lo.bias, hi.bias) == pytest.approx(SEARCH_BOUNDS["bias"])
    assert schedule_from_vector((2, -1, 0.5), "triangle").bias == pytest.approx(0.0)


@pytest.mark.parametrize(("kw", "field"), [({"waveform": "saw"}, "waveform"),
                                           ({"amplitude": 2.0}, "amplitude"),
                                           ({"omega": -1.0}, "omega"),
                                           ({"bias": "x"}, "bias")])  # fmt: skip
def test_bad_schedule_names_the_field(kw, field) -> None:
    with pytest.raises(ValueError, match=field):
        Schedule(**kw)


def test_sb3_adapter_builds_v1() -> None:
    from undulate_env.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs=2, env_id="GranularIntruder-v1")
    task = venv.venv.unwrapped.task
    assert (task.reward_mode, task.max_episode_steps) == ("episode_ratio", 250)
    venv.close()
