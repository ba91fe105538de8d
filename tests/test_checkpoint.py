"""Run checkpoints: a run cut after a checkpoint and resumed is the same run, bit for bit.

Every test compares whole run files: every dataset (the intruder's series, the near-intruder
series, the final state of every body, the metrics, the energy ledger, the histogram) byte for
byte, and every root attribute except those that record when and how fast the run went.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from agents.cli import main
from agents.sweeps import checkpoint as ckpt
from agents.sweeps.run import RunInterrupted, RunSpec, execute, steps_of

ROOT = Path(__file__).resolve().parent.parent
DT = 3.2e-6  # the small preset's time step
#: Root attributes that say when and how fast a run went, or how often it was resumed.
TIMING = {"created", "wall_time_s", "particle_steps_per_s", "packing_wall_time_s", "resumes_json"}


class Killed(Exception):
    """Stands in for the process dying: nothing after it is run or written."""


def kill_at(t_kill: float):
    """A progress callback that 'kills' the run at the first step boundary past ``t_kill``."""

    def progress(stage: str, done: float, total: float) -> None:
        if stage == "run" and done >= t_kill:
            raise Killed

    return progress


def datasets(path: Path) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)  # fmt: skip
    return out


def attrs(path: Path) -> dict:
    with h5py.File(path, "r") as f:
        return {k: v for k, v in f.attrs.items() if k not in TIMING}


def assert_same_run(a: Path, b: Path) -> None:
    da, db = datasets(a), datasets(b)
    assert sorted(da) == sorted(db)
    for name in da:
        x, y = np.asarray(da[name]), np.asarray(db[name])
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), f"{name} differs"
    aa, ab = attrs(a), attrs(b)
    assert sorted(aa) == sorted(ab)
    for k in aa:
        x, y = np.asarray(aa[k]), np.asarray(ab[k])
        if x.dtype.kind in "fiub":  # numbers bit for bit (NaN included)
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), k
        else:
            assert aa[k] == ab[k], k


def resumes(path: Path) -> list[dict]:
    with h5py.File(path, "r") as f:
        return json.loads(f.attrs["resumes_json"])


@pytest.fixture
def spec(quick_protocol_overrides) -> RunSpec:
    # `stop`, from rest, the paper's force: the intruder is held, creeps and is loaded by the
    # packing, so the held flags, the per-step log and the contact series all carry information.
    # The cap (0.0301 s) falls between two intruder samples, so the run ends on an extra sample.
    return RunSpec(
        packing_fraction=0.8, omega=125.0, F0=0.8, seed=0, time_cap=0.0301,
        packing_protocol=quick_protocol_overrides, basal_rule="stop",
    )  # fmt: skip


def test_cut_after_a_checkpoint_and_resumed_is_bitwise_the_same_run(spec, tmp_path) -> None:
    whole = tmp_path / "whole.h5"
    execute(spec, whole)
    ck = ckpt.Checkpointing(directory=str(tmp_path / "ck"), every=0.01, minutes=None)
    cut = tmp_path / "cut.h5"
    with pytest.raises(Killed):
        execute(spec, cut, checkpoint=ck, progress=kill_at(0.025))
    assert not cut.exists()
    # checkpoints at 0.01 and 0.02 s (3125 and 6250 steps); the 0.02-0.025 s after the last one
    # are lost with the process and must be recomputed
    assert [k for k, _ in ckpt.checkpoints(ck.directory)] == [6250, 3125]
    execute(spec, cut, checkpoint=ck, resume=True)
    assert [r["step"] for r in resumes(cut)] == [6250]
    assert_same_run(whole, cut)
    # when the run has ended only its newest checkpoint is left: the state at the cap
    assert [k for k, _ in ckpt.checkpoints(ck.directory)] == [steps_of(0.0301, DT)]


def test_resume_is_bitwise_with_a_policy_and_jam_detector_that_change_state(
    quick_protocol_overrides, tmp_path
) -> None:
    # after_jam: a constant push until the jam detector fires (every 5 ms window without 1 m of
    # progress), then the sinusoid; a second jam ends the run. The cut falls after the switch,
    # so the policy's switch time and the detector's anchor must come back from the checkpoint.
    spec = RunSpec(
        packing_fraction=0.8, omega=125.0, F0=0.8, seed=0, time_cap=0.05, policy="after_jam",
        jam_window=0.005, jam_min_progress=1.0, packing_protocol=quick_protocol_overrides,
    )  # fmt: skip
    whole = tmp_path / "whole.h5"
    row = execute(spec, whole)
    assert row["outcome"] == "jammed"
    with h5py.File(whole, "r") as f:
        switch = float(f.attrs["switch_time"])
    assert 0.0 < switch < 0.008
    ck = ckpt.Checkpointing(directory=str(tmp_path / "ck"), every=0.002, minutes=None)
    cut = tmp_path / "cut.h5"
    with pytest.raises(Killed):
        execute(spec, cut, checkpoint=ck, progress=kill_at(0.0085))
    assert ckpt.checkpoints(ck.directory)[0][0] == 2500  # 8 ms: after the switch
    execute(spec, cut, checkpoint=ck, resume=True)
    assert resumes(cut)[0]["step"] == 2500
    assert_same_run(whole, cut)


def test_a_graceful_stop_writes_a_checkpoint_and_resumes_bitwise(spec, tmp_path) -> None:
    whole = tmp_path / "whole.h5"
    execute(spec, whole)
    ck = ckpt.Checkpointing(directory=str(tmp_path / "ck"), every=None, minutes=60.0)
    calls = {"n": 0}

    def stop_on_the_20th_boundary() -> bool:
        calls["n"] += 1
        return calls["n"] == 20

    cut = tmp_path / "cut.h5"
    with pytest.raises(RunInterrupted) as info:
        execute(spec, cut, checkpoint=ck, should_stop=stop_on_the_20th_boundary)
    assert [k for k, _ in ckpt.checkpoints(ck.directory)] == [info.value.step]
    execute(spec, cut, checkpoint=ck, resume=True)
    assert_same_run(whole, cut)


def test_a_finished_run_extends_to_a_longer_cap_bitwise(spec, tmp_path) -> None:
    longer = RunSpec(**{**spec.to_dict(), "time_cap": 0.045})
    whole = tmp_path / "whole_longer.h5"
    execute(longer, whole)
    ck = ckpt.Checkpointing(directory=str(tmp_path / "ck"), final=True, minutes=None)
    short = tmp_path / "short.h5"
    execute(spec, short, checkpoint=ck)
    cap = steps_of(spec.time_cap, DT)
    assert [k for k, _ in ckpt.checkpoints(ck.directory)] == [cap]
    # the same cap again from its final state (as if its file were lost): only the cap's own
    # sample is redone
    again = tmp_path / "short_again.h5"
    execute(spec, again, checkpoint=ck, resume=True)
    assert resumes(again)[0]["step"] == cap
    assert_same_run(short, again)
    extended = tmp_path / "extended.h5"
    execute(longer, extended, checkpoint=ck, resume=True)
    assert resumes(extended)[0]["step"] == cap  # the first 0.0301 s were not recomputed
    assert_same_run(whole, extended)
    # the short run's extra sample at its cap is not in the longer run
    with h5py.File(short, "r") as fs, h5py.File(extended, "r") as fe:
        ts = fs["particles/intruder/position/step"][()]
        te = fe["particles/intruder/position/step"][()]
    assert ts[-1] == cap and cap not in te


def test_a_damaged_newest_checkpoint_is_skipped(spec, tmp_path, capsys) -> None:
    whole = tmp_path / "whole.h5"
    execute(spec, whole)
    ck = ckpt.Checkpointing(directory=str(tmp_path / "ck"), every=0.01, minutes=None)
    cut = tmp_path / "cut.h5"
    with pytest.raises(Killed):
        execute(spec, cut, checkpoint=ck, progress=kill_at(0.025))
    newest = ckpt.checkpoints(ck.directory)[0][1]
    with h5py.File(newest, "r+") as f:  # one velocity changed on disk after the write
        f["state/vx"][0] += 1.0e-3
    execute(spec, cut, checkpoint=ck, resume=True)
    assert "skipped" in capsys.readouterr().err
    assert resumes(cut)[0]["step"] == 3125  # the older, intact one
    assert_same_run(whole, cut)
    # every checkpoint damaged: refused, rather than starting the whole run again unasked
    (only,) = ckpt.checkpoints(ck.directory)
    only[1].write_bytes(only[1].read_bytes()[:2000])  # truncated
    with pytest.raises(ckpt.CheckpointError, match="none of the 1 checkpoint"):
        execute(spec, tmp_path / "again.h5", checkpoint=ck, resume=True)


def test_resume_with_other_settings_is_refused_and_names_them(spec, tmp_path) -> None:
    ck = ckpt.Checkpointing(directory=str(tmp_path / "ck"), every=0.01, minutes=None)
    with pytest.raises(Killed):
        execute(spec, tmp_path / "a.h5", checkpoint=ck, progress=kill_at(0.015))
    other = RunSpec(**{**spec.to_dict(), "basal_rule": "coulomb", "omega": 20.0})
    with pytest.raises(ckpt.CheckpointError) as info:
        execute(other, tmp_path / "b.h5", checkpoint=ck, resume=True)
    text = str(info.value)
    assert "basal_rule (--basal-rule)" in text and "omega (--omega)" in text
    assert "'stop'" in text and "125.0" in text and "20.0" in text
    assert "F0" not in text  # only what differs
    # a cap shorter than the newest checkpoint cannot continue from it
    shorter = RunSpec(**{**spec.to_dict(), "time_cap": 0.005})
    with pytest.raises(ckpt.CheckpointError, match="beyond this run's time cap"):
        execute(shorter, tmp_path / "c.h5", checkpoint=ck, resume=True)


def test_checkpointing_rejects_bad_values_by_name(tmp_path) -> None:
    with pytest.raises(ValueError, match="every"):
        ckpt.Checkpointing(directory=str(tmp_path), every=0.0)
    with pytest.raises(ValueError, match="minutes"):
        ckpt.Checkpointing(directory=str(tmp_path), minutes=-1.0)
    with pytest.raises(ValueError, match="keep"):
        ckpt.Checkpointing(directory=str(tmp_path), keep=0)


def _cli(spec: RunSpec, out: Path, *extra: str) -> list[str]:
    return [
        "run", "--preset", "small", "--phi", "0.8", "--omega", f"{spec.omega:g}", "--F0", "0.8",
        "--time-cap", f"{spec.time_cap:g}", "--basal-rule", spec.basal_rule,
        "--packing-protocol", json.dumps(dict(spec.packing_protocol)), "--out", str(out),
        "--no-progress", *extra,
    ]  # fmt: skip


def test_cli_resume(spec, tmp_path, capsys) -> None:
    whole = tmp_path / "whole.h5"
    assert main(_cli(spec, whole, "--no-checkpoint")) == 0
    assert not (tmp_path / "whole.checkpoints").exists()
    # by default (every 10 wall-clock minutes) a short run leaves no checkpoint folder behind
    assert main(_cli(spec, tmp_path / "default.h5")) == 0
    assert not (tmp_path / "default.checkpoints").exists()
    assert_same_run(whole, tmp_path / "default.h5")
    cut = tmp_path / "cut.h5"
    ck = ckpt.Checkpointing(directory=str(tmp_path / "cut.checkpoints"), every=0.01, minutes=None)
    with pytest.raises(Killed):  # the CLI's default folder, as if an earlier command died
        execute(spec, cut, checkpoint=ck, progress=kill_at(0.025))
    capsys.readouterr()
    assert main(_cli(spec, cut, "--checkpoint-every", "0.01", "--resume")) == 0
    assert resumes(cut)[0]["step"] == 6250
    assert_same_run(whole, cut)
    # the same command again: already finished, nothing recomputed
    assert main(_cli(spec, cut, "--checkpoint-every", "0.01", "--resume")) == 0
    assert "already finished" in capsys.readouterr().err
    # other settings against the same folder: refused, naming the setting
    other = tmp_path / "other.h5"
    code = main(_cli(spec, other, "--checkpoint-dir", ck.directory, "--resume",
                     "--omega", "20"))  # fmt: skip
    assert code == 2
    assert "omega (--omega)" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("option", "value", "words"),
    [
        ("--checkpoint-every", "0", "--checkpoint-every"),
        ("--checkpoint-every", "-1", "> 0"),
        ("--checkpoint-minutes", "nan", "--checkpoint-minutes"),
    ],
)
def test_cli_rejects_bad_checkpoint_options(option, value, words, tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["run", "--phi", "0.8", "--out", str(tmp_path / "x.h5"), option, value])
    assert info.value.code == 2
    assert words in capsys.readouterr().err


def test_cli_resume_without_checkpoints_is_refused(tmp_path, capsys) -> None:
    code = main(["run", "--phi", "0.8", "--out", str(tmp_path / "x.h5"), "--resume",
                 "--no-checkpoint"])  # fmt: skip
    assert code == 2
    assert "--no-checkpoint" in capsys.readouterr().err


def test_a_sweep_extends_to_a_longer_cap_from_its_runs_final_states(
    quick_protocol_overrides, tmp_path, capsys
) -> None:
    from agents.sweeps.sweep import SweepError, run_sweep, sweep_from_dict

    def sweep(cap: float):
        return sweep_from_dict({
            "preset": "small", "packing_fractions": [0.8], "omegas": [125], "F0": [0.8],
            "basal_rules": ["stop"], "time_cap": cap, "packing_protocol": quick_protocol_overrides,
            "checkpoint": {"final": True, "minutes": None}, "workers": 0,
        })  # fmt: skip

    quiet = {"progress": False, "echo": lambda s: None}
    out, fresh = tmp_path / "out", tmp_path / "fresh"
    run_sweep(sweep(0.02), out, **quiet)
    with pytest.raises(SweepError, match="--extend"):  # a longer cap is asked for explicitly
        run_sweep(sweep(0.03), out, **quiet)
    result = run_sweep(sweep(0.03), out, extend=True, **quiet)
    assert result.computed == 1 and not result.failed
    run_sweep(sweep(0.03), fresh, **quiet)
    (spec,) = sweep(0.03).specs()
    assert resumes(out / spec.filename)[0]["step"] == steps_of(0.02, DT)
    assert not resumes(fresh / spec.filename)
    assert_same_run(fresh / spec.filename, out / spec.filename)


def test_cli_killed_with_sigkill_resumes_bitwise(spec, tmp_path) -> None:
    longer = RunSpec(**{**spec.to_dict(), "time_cap": 0.2})
    whole = tmp_path / "whole.h5"
    execute(longer, whole)
    cut = tmp_path / "cut.h5"
    folder = tmp_path / "cut.checkpoints"
    cmd = [sys.executable, "-m", "agents.cli", *_cli(longer, cut, "--checkpoint-every", "0.01")]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not ckpt.checkpoints(folder) and time.monotonic() < deadline:
            assert proc.poll() is None, "the run ended before it could be killed"
            time.sleep(0.01)
        assert proc.poll() is None, "the run ended before it could be killed"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # as a crash or the end of a session would
        proc.wait()
    assert not cut.exists()
    newest = ckpt.checkpoints(folder)[0][0]
    assert main(_cli(longer, cut, "--checkpoint-every", "0.01", "--resume")) == 0
    assert [r["step"] for r in resumes(cut)] == [newest]
    assert_same_run(whole, cut)


def test_cli_sigterm_checkpoints_exits_3_and_resumes_bitwise(spec, tmp_path) -> None:
    longer = RunSpec(**{**spec.to_dict(), "time_cap": 0.2})
    whole = tmp_path / "whole.h5"
    execute(longer, whole)
    cut = tmp_path / "cut.h5"
    folder = tmp_path / "cut.checkpoints"
    cmd = [sys.executable, "-m", "agents.cli", *_cli(longer, cut, "--checkpoint-every", "0.05")]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not ckpt.checkpoints(folder) and time.monotonic() < deadline:  # the run is going
            assert proc.poll() is None, "the run ended before it could be stopped"
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 3, err
    assert "--resume" in err.decode()
    assert not cut.exists()
    newest = ckpt.checkpoints(folder)[0][0]  # written at the first step boundary after SIGTERM
    assert f"stopped at step {newest}" in err.decode()
    assert main(_cli(longer, cut, "--checkpoint-every", "0.05", "--resume")) == 0
    assert [r["step"] for r in resumes(cut)] == [newest]
    assert_same_run(whole, cut)
