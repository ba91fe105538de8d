"""The env's wiring: its constructor (a TaskSpec or its keywords), gym.make's TimeLimit and the
EpisodeSummary wrapper (no stack-frame search), the vector env's row views that refuse to run on
their own, and the SB3 adapter's ``indices`` and per-env reset options."""

from __future__ import annotations

import inspect

import gymnasium as gym
import numpy as np
import pytest

import undulate_env  # noqa: F401  (registration)
from undulate_env.granular_intruder import EpisodeSummary, GranularIntruderEnv
from undulate_env.sb3 import make_sb3_vec_env
from undulate_env.task import TaskSpec
from undulate_env.vector import BatchRow, GranularIntruderVectorEnv

KW = {"n_packings": 2, "action_mode": "frequency", "reset_noise_scale": 1e-4}


def test_the_constructor_takes_a_task_spec_or_its_keywords() -> None:
    params = inspect.signature(GranularIntruderEnv.__init__).parameters
    assert list(params)[:2] == ["self", "task"]  # written out, not patched
    a = GranularIntruderEnv(TaskSpec(**KW))
    b = GranularIntruderEnv(**KW)
    assert a.task == b.task
    np.testing.assert_array_equal(a.reset(seed=1)[0], b.reset(seed=1)[0])
    with pytest.raises(TypeError, match="not both"):
        GranularIntruderEnv(TaskSpec(**KW), n_packings=3)
    with pytest.raises(TypeError, match="TaskSpec"):
        GranularIntruderEnv({"n_packings": 2})


@pytest.mark.parametrize("limit", [None, 3, 700])
def test_gym_makes_time_limit_is_gymnasiums(limit) -> None:
    """gym.make's TimeLimit limits the episode (no stack-frame search tells the env): the env
    never cuts it short, and EpisodeSummary, outside it, puts the summary into the last info."""
    kwargs = {} if limit is None else {"max_episode_steps": limit}
    env = EpisodeSummary(gym.make("GranularIntruder-v0", n_packings=2, **kwargs))
    assert env.spec.max_episode_steps == (500 if limit is None else limit)
    env.reset(seed=0)
    assert env.unwrapped.episode.max_episode_steps is None
    if limit == 3:
        for k in range(3):
            *_, truncated, info = env.step(np.zeros(1, dtype=np.float32))
            assert ("episode_summary" in info) == (k == 2)
        assert truncated and info["episode_summary"]["elapsed_steps"] == 3
        assert info["is_success"] is False


def test_a_bare_env_has_no_limit_unless_given() -> None:
    env = GranularIntruderEnv(n_packings=2)
    env.reset(seed=0)
    assert env.episode.max_episode_steps is None


def test_vector_rows_cannot_be_run_on_their_own() -> None:
    venv = GranularIntruderVectorEnv(num_envs=2, **KW)
    venv.reset(seed=0)
    row = venv.sims[1]
    assert isinstance(row, BatchRow)
    with pytest.raises(RuntimeError, match=r"sims\[1\] is row 1 .* cannot be run"):
        row.run(1)
    with pytest.raises(RuntimeError, match="strips"):
        row.strips = 2
    # a copy is an ordinary, runnable simulation with the row's bits, and leaves the row alone
    x_before = row.state.x.copy()
    copy = row.copy()
    assert not isinstance(copy, BatchRow)
    np.testing.assert_array_equal(copy.state.x, row.state.x)
    copy.run(10)
    np.testing.assert_array_equal(row.state.x, x_before)
    # after a step of the batch the row shows the batch's state
    venv.step(np.zeros((2, 1), dtype=np.float32))
    np.testing.assert_array_equal(venv.sims[1].state.x, venv.state.x[1])


def test_sb3_adapter_honours_indices() -> None:
    venv = make_sb3_vec_env(num_envs=3, max_episode_steps=2, **KW)
    venv.seed(0)
    venv.reset()
    assert venv.get_attr("render_mode", indices=[0, 2]) == [None, None]
    sims = venv.get_attr("sim", indices=[2, 0])
    inner = venv.venv.unwrapped
    assert sims[0] is inner.sims[2] and sims[1] is inner.sims[0]
    assert venv.get_attr("episode", indices=1) == [inner.episodes[1]]
    with pytest.raises(ValueError, match="shared by every env"):
        venv.set_attr("render_mode", "rgb_array", indices=[0])
    with pytest.raises(AttributeError, match="not settable"):
        venv.set_attr("sim", None)
    with pytest.raises(IndexError):
        venv.get_attr("render_mode", indices=[3])
    outcomes = venv.env_method("outcome_now", inner.sims[0], indices=[0])
    assert len(outcomes) == 1 and outcomes[0] in ("time_cap", "jammed", "reached_target")


def test_sb3_adapter_applies_per_env_reset_options() -> None:
    venv = make_sb3_vec_env(num_envs=2, **KW)
    venv.seed(5)
    venv.set_options([{"packing": 1}, {"packing": 0}])
    venv.reset()
    assert [info["packing_seed"] for info in venv.reset_infos] == [1, 0]
    venv.set_options({"packing": 1})
    venv.reset()
    assert [info["packing_seed"] for info in venv.reset_infos] == [1, 1]
