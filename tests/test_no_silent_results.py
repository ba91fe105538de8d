"""Issue 15: no silent wrong results. Each test fails on bb1a066 and passes after the fix.

Inputs are checked before any work starts (one line naming the option, non-zero exit), a run that
blows up is a failure everywhere (CLI, sweep, rerun), outputs are not overwritten without
--overwrite, a plot describes exactly one sweep (seeds averaged with their spread), temporary
files are cleaned safely across hosts, and gym.make's max_episode_steps gets its summary
(EpisodeSummary).
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from agents.cli import build_parser, main
from agents.sweeps.sweep import clean_temp_files, load_sweep, run_sweep
from dem_core.configuration.config import ConfigError, load_config
from dem_core.preparation.cache import cached_packing
from dem_core.preparation.packing import PackingProtocol

ROOT = Path(__file__).resolve().parent.parent
FAST = {"growth_stages": 20, "steps_per_stage": 200, "relax_steps": 2000}
#: 500 N on the 16 mm intruder drives it through a grain within ~50 steps: a real blow-up
BLOW_UP_F0 = 500.0


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> str:
    d = tmp_path_factory.mktemp("packings")
    cached_packing("small", 0.807, 0, PackingProtocol(**FAST), cache_dir=d)
    cached_packing("small", 0.807, 1, PackingProtocol(**FAST), cache_dir=d)
    return str(d)


def _cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "agents.cli", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)  # fmt: skip


def _one_line_error(capsys, exc: pytest.ExceptionInfo, *needles: str) -> str:
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n in err, err
    return err


def _sweep_file(tmp_path: Path, **kw) -> Path:
    raw = {"name": "t", "preset": "small", "packing_fractions": [0.807], "omegas": [50, 125],
           "F0": [0.8], "seeds": [0], "time_cap": 0.005, "packing_protocol": FAST}  # fmt: skip
    raw.update(kw)
    path = tmp_path / f"sweep_{len(list(tmp_path.glob('sweep_*.yaml')))}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


# ------------------------------------------------------------------------------ inputs
@pytest.mark.parametrize(
    "args, option, accepted",
    [
        (["--F0", "-1"], "--F0", ">= 0"),
        (["--omega", "nan"], "--omega", "finite"),
        (["--omega", "-5"], "--omega", ">= 0"),
        (["--seed", "-3"], "--seed", "in [0, 4294967295]"),
        (["--time-cap", "0"], "--time-cap", "> 0"),
    ],
)
def test_bad_run_arguments_are_one_line_errors(capsys, tmp_path, args, option, accepted) -> None:
    out = tmp_path / "x.h5"
    with pytest.raises(SystemExit) as exc:
        main(["run", "--phi", "0.807", *args, "--out", str(out)])
    _one_line_error(capsys, exc, option, accepted)
    assert not out.exists()


def test_bad_omega0_overlap_is_a_one_line_error(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["omega0", "--overlap", "-1"])
    _one_line_error(capsys, exc, "--overlap", ">= 0")
    assert main(["omega0", "--preset", "no_such_preset"]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_bad_train_env_kwargs_fail_before_training(tmp_path, capsys) -> None:
    out = tmp_path / "ppo"
    cfg = str(ROOT / "configs" / "ppo" / "smoke.yaml")
    t0 = time.perf_counter()
    assert main(["train", cfg, "--out", str(out), "--set", "env_kwargs.action_mode=foo"]) == 2
    err = capsys.readouterr().err
    assert "env_kwargs.action_mode" in err and "angle" in err and len(err.splitlines()) == 1
    assert main(["train", cfg, "--out", str(out), "--set", "env_kwargs.colour=1"]) == 2
    assert "env_kwargs.colour: unknown key" in capsys.readouterr().err
    assert main(["train", cfg, "--out", str(out), "--set", "hyperparameters.n_stepz=3"]) == 2
    assert "hyperparameters.n_stepz" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 60 and not out.exists()  # nothing trained or written


def test_unreachable_scheduler_is_a_one_line_error(tmp_path) -> None:
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "out"
    res = _cli("sweep", str(_sweep_file(tmp_path)), "--out", str(out), "--no-progress",
               "--scheduler", f"tcp://127.0.0.1:{port}", "--connect-timeout", "2")  # fmt: skip
    assert res.returncode == 2, res.stderr[-2000:]
    assert "Traceback" not in res.stderr
    assert f"--scheduler tcp://127.0.0.1:{port}: cannot reach" in res.stderr
    assert not out.exists()  # checked before anything was written


def test_set_drive_rejects_a_negative_amplitude() -> None:
    import dem_core as dc

    sim = dc.two_disks(velocity_1=(0.05, 0.0), velocity_2=(-0.05, 0.0), separation=0.0041)
    sim.system.intruder = 0
    with pytest.raises(ValueError, match="F0: got -1"):
        sim.set_drive(F0=-1.0)
    sim.set_drive(F0=0.8, omega=100.0)


def test_time_step_is_checked_against_contact_and_rayleigh_times(tmp_path, capsys) -> None:
    from dem_core.configuration.timestep import TimeStepWarning, time_scales

    ts = time_scales(load_config("paper"))
    assert 8e-5 < ts.rayleigh_time < 9e-5 and "intruder" in ts.rayleigh_body
    assert 1e-4 < ts.contact_time < 2e-4 and ts.contact_pair == "intruder-wall"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the paper's dt (3.7% of T_R) passes silently
        load_config("paper")
    with pytest.warns(TimeStepWarning, match="Rayleigh time"):
        load_config("small", {"time_step": 1.0e-5})  # 11% of T_R: near the paper's rule
    with pytest.raises(ConfigError, match=r"time_step: got 0.0001 s; must be <= 1.5e-05 s"):
        load_config("small", {"time_step": 1.0e-4})
    # the CLI refuses such a preset before building anything
    raw = yaml.safe_load((ROOT / "configs" / "small.yaml").read_text())
    raw["time_step"] = 1.0e-4
    preset = tmp_path / "coarse.yaml"
    preset.write_text(yaml.safe_dump(raw))
    assert main(["run", "--preset", str(preset), "--phi", "0.807", "--out",
                 str(tmp_path / "x.h5")]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "time_step" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.h5").exists()


# ------------------------------------------------------------------------------ failures
def test_a_run_that_blows_up_fails_and_says_why(tmp_path, cache) -> None:
    out = tmp_path / "blow.h5"
    res = _cli("run", "--phi", "0.807", "--F0", str(BLOW_UP_F0), "--time-cap", "0.01",
               "--cache-dir", cache, "--packing-protocol", json.dumps(FAST),
               "--out", str(out))  # fmt: skip
    assert res.returncode == 1, res.stderr[-2000:]
    assert "undulate run: the run failed: overlap" in res.stderr and "bodies 0 and" in res.stderr
    with h5py.File(out) as f:  # the partial run and its reason are kept
        assert f.attrs["outcome"] == "error" and "overlap" in f.attrs["error"]


def test_a_blown_up_sweep_run_is_failed_then_retried(tmp_path, cache) -> None:
    sweep = load_sweep(_sweep_file(tmp_path, F0=[0.8, BLOW_UP_F0], omegas=[125]))
    out = tmp_path / "out"
    quiet = {"workers": 0, "cache_dir": cache, "progress": False, "echo": lambda s: None}
    first = run_sweep(sweep, out, **quiet)
    assert first.computed == 1 and len(first.failed) == 1
    (run_id, reason), = first.failed
    assert f"_F{BLOW_UP_F0:g}_" in run_id and "overlap" in reason
    lines = []
    again = run_sweep(sweep, out, **{**quiet, "echo": lines.append})
    assert again.skipped == 1 and len(again.failed) == 1  # retried, not skipped as finished
    assert any("failed last time" in ln and "overlap" in ln for ln in lines)
    assert list(out.glob("*.h5.failed"))  # the previous attempt and its reason are kept
    summary = (out / "summary.csv").read_text()
    assert "error" in summary.splitlines()[0] and "overlap" in summary
    # through the CLI: a non-zero exit, the reason on stderr
    res = _cli("sweep", str(tmp_path / "sweep_0.yaml"), "--out", str(out), "--workers", "0",
               "--cache-dir", cache, "--no-progress")  # fmt: skip
    assert res.returncode == 1 and "0 skipped" not in res.stdout and "1 failed" in res.stdout
    assert "overlap" in res.stderr


# ------------------------------------------------------------------------------ overwrites
def test_run_out_is_checked_before_the_run(tmp_path, cache, capsys) -> None:
    out = tmp_path / "one.h5"
    out.write_bytes(b"precious")
    base = ["run", "--phi", "0.807", "--time-cap", "0.002", "--cache-dir", cache,
            "--packing-protocol", json.dumps(FAST), "--no-progress"]  # fmt: skip
    t0 = time.perf_counter()
    assert main([*base, "--out", str(out)]) == 2
    assert "exists; pass --overwrite" in capsys.readouterr().err
    assert out.read_bytes() == b"precious" and time.perf_counter() - t0 < 5
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main([*base, "--out", str(blocker / "sub" / "x.h5")]) == 2  # folder not creatable
    assert "--out" in capsys.readouterr().err
    assert main([*base, "--out", str(out), "--overwrite"]) == 0
    with h5py.File(out) as f:
        assert f.attrs["complete"]


def test_run_shows_progress_of_packing_and_run(tmp_path) -> None:
    res = _cli("run", "--phi", "0.807", "--time-cap", "0.004", "--cache-dir",
               str(tmp_path / "fresh_cache"), "--packing-protocol", json.dumps(FAST),
               "--out", str(tmp_path / "p.h5"))  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    assert "preparing packing" in res.stderr and "100%" in res.stderr
    assert "run: 100%" in res.stderr


def test_train_refuses_an_existing_training(tmp_path, capsys) -> None:
    out = tmp_path / "ppo"
    (out / "eval").mkdir(parents=True)
    (out / "model.zip").write_bytes(b"old model")
    cfg = str(ROOT / "configs" / "ppo" / "smoke.yaml")
    assert main(["train", cfg, "--out", str(out), "--quiet"]) == 2
    assert "pass --overwrite" in capsys.readouterr().err
    assert (out / "model.zip").read_bytes() == b"old model"
    from agents.rl.train import ConfigError, check_out_dir, set_aside

    # no manifest and no train_info.json: not a training's folder, --overwrite leaves it alone
    with pytest.raises(ConfigError, match="not written by undulate train"):
        check_out_dir(out, overwrite=True)
    (out / "train_info.json").write_text("{}")
    check_out_dir(out, overwrite=True)  # a finished training's folder: accepted, nothing deleted
    assert (out / "model.zip").read_bytes() == b"old model"
    aside = set_aside(out)  # what --overwrite does once the new training is built
    assert not (out / "model.zip").exists() and not (out / "eval").exists()
    assert (aside / "model.zip").read_bytes() == b"old model"


# ------------------------------------------------------------------------------ one sweep
def test_plot_draws_exactly_one_sweep_with_seed_spread(tmp_path, cache, capsys) -> None:
    from agents.sweeps.plots import load_sweep_runs, seed_stats

    out = tmp_path / "out"
    cfg = _sweep_file(tmp_path, seeds=[0, 1])
    args = ["sweep", str(cfg), "--out", str(out), "--workers", "0", "--cache-dir", cache,
            "--no-progress"]  # fmt: skip
    assert main(args) == 0
    loaded = load_sweep_runs(out)
    assert len(loaded.runs) == 4 and not loaded.missing and not loaded.failed
    # seeds are averaged per omega with their spread, not joined into one zigzag line
    stats = seed_stats(loaded.runs, lambda r: r["metrics"]["mean_velocity"])
    assert [(w, n) for w, _, _, n in stats] == [(50.0, 2), (125.0, 2)]
    for w, mean, std, _ in stats:
        vs = [r["metrics"]["mean_velocity"] for r in loaded.runs if r["attrs"]["omega"] == w]
        assert mean == pytest.approx(np.mean(vs)) and std == pytest.approx(np.std(vs))
    before = (out / "sweep.yaml").read_text()
    # a rerun with other settings into the same folder is refused, sweep.yaml untouched
    assert main([*args, "--time-cap", "0.004"]) == 2
    assert "holds another sweep" in capsys.readouterr().err
    assert (out / "sweep.yaml").read_text() == before
    # with --overwrite: the new sweep only; the old runs stay on disk but are not plotted
    assert main([*args, "--time-cap", "0.004", "--overwrite"]) == 0
    assert len(list(out.glob("*.h5"))) == 8
    loaded = load_sweep_runs(out)
    assert len(loaded.runs) == 4 and {r["attrs"]["time_cap"] for r in loaded.runs} == {0.004}
    assert main(["plot", str(out)]) == 0
    assert len(list((out / "figures").glob("*.png"))) == 6


def test_plot_of_a_sweep_whose_runs_all_failed_says_so(tmp_path, cache, capsys) -> None:
    out = tmp_path / "out"
    cfg = _sweep_file(tmp_path, F0=[BLOW_UP_F0], omegas=[125])
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "0", "--cache-dir", cache,
                 "--no-progress"]) == 1  # fmt: skip
    capsys.readouterr()
    assert main(["plot", str(out)]) == 1  # no crash (log scale of nothing), a message
    err = capsys.readouterr().err
    assert "nothing to plot" in err and "1 failed" in err and "overlap" in err
    assert main(["plot", str(tmp_path)]) == 1  # not a sweep folder
    assert "no sweep.yaml" in capsys.readouterr().err


def test_a_file_where_a_folder_goes_is_one_line(tmp_path, cache, capsys) -> None:
    """sweep --out, plot --figures, the packing cache: a file there is named before any work."""
    afile = tmp_path / "afile"
    afile.write_text("mine\n")
    cfg = _sweep_file(tmp_path, omegas=[125])
    base = ["--workers", "0", "--no-progress"]
    assert main(["sweep", str(cfg), "--out", str(afile), "--cache-dir", cache, *base]) == 2
    assert "exists and is not a directory" in capsys.readouterr().err
    out = tmp_path / "out"
    assert main(["sweep", str(cfg), "--out", str(out), "--cache-dir", str(afile), *base]) == 2
    assert f"packing cache {afile}: exists and is not a directory" in capsys.readouterr().err
    assert not out.exists() or not list(out.glob("*.h5"))
    assert main(["run", "--phi", "0.807", "--time-cap", "0.002", "--cache-dir", str(afile),
                 "--out", str(tmp_path / "x.h5"), "--no-progress"]) == 2  # fmt: skip
    assert f"packing cache {afile}: exists" in capsys.readouterr().err
    assert main(["sweep", str(cfg), "--out", str(out), "--cache-dir", cache, *base]) == 0
    capsys.readouterr()
    assert main(["plot", str(out), "--figures", str(afile)]) == 1
    assert f"--figures {afile}: exists and is not a directory" in capsys.readouterr().err
    assert afile.read_text() == "mine\n"


# ------------------------------------------------------------------------------ temp files
def test_temp_cleanup_never_judges_another_hosts_pid(tmp_path) -> None:
    from dem_core.support.files import temp_path

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()  # fmt: skip
    from dem_core.support.files import hostname

    mine = temp_path(tmp_path / "a.h5").name
    assert f".tmp-{hostname()}-" in mine
    other = tmp_path / f".b.h5.tmp-otherhost-{dead}-0123abcd"  # a live writer elsewhere
    legacy = tmp_path / f".c.h5.tmp-{dead}-0123abcd"  # no host in the name: unknown
    old_other = tmp_path / f".d.h5.tmp-otherhost-{dead}-0123abcd"
    for p in (other, legacy, old_other):
        p.write_bytes(b"x")
    day_ago = time.time() - 2 * 86400
    os.utime(old_other, (day_ago, day_ago))
    assert clean_temp_files(tmp_path) == [old_other]
    assert other.exists() and legacy.exists()


# ------------------------------------------------------------------------------ env
def test_gym_make_max_episode_steps_gives_the_summary_at_truncation() -> None:
    import gymnasium as gym

    from undulate_env import EpisodeSummary

    env = EpisodeSummary(gym.make("GranularIntruder-v0", max_episode_steps=3))
    env.reset(seed=0)
    for k in range(3):
        _, _, terminated, truncated, info = env.step(np.zeros(1, dtype=np.float32))
        assert ("episode_summary" in info) == (k == 2)
    assert truncated and not terminated
    assert info["episode_summary"]["elapsed_steps"] == 3
    assert info["episode_summary"]["outcome"] in ("time_cap", "jammed")
    env.close()
    # a limit above the registered 500 is the caller's alone: the env never cuts at 500
    long = gym.make("GranularIntruder-v0", max_episode_steps=700)
    long.reset(seed=0)
    assert long.spec.max_episode_steps == 700 and long.unwrapped.episode.max_episode_steps is None
    long.close()


# ------------------------------------------------------------------------------ help, version
def test_version_and_help_on_every_option(capsys) -> None:
    from agents.common.cli_args import undocumented_options
    from agents.rl import evaluate, feedback_value, train
    from agents.sweeps import reproduce

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.startswith("undulate ")
    for parser in (build_parser(), train.build_parser(), evaluate.build_parser(),
                   reproduce.build_parser(), feedback_value.build_parser()):  # fmt: skip
        assert undocumented_options(parser) == [], parser.prog


def test_paper_system_uses_the_packing_cache(tmp_path) -> None:
    from dem_core.preparation.cache import paper_system

    a = paper_system("small", 0.807, seed=3, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*.h5"))) == 1
    t0 = time.perf_counter()
    b = paper_system("small", 0.807, seed=3, cache_dir=tmp_path)
    assert time.perf_counter() - t0 < 1.0  # from the cache, not prepared again
    assert np.array_equal(a.state.x, b.state.x) and b.drive_amplitude == 0.8


# ------------------------------------------------------------------------------ names, units
def test_w_diss_means_one_thing() -> None:
    """W_diss (and W_applied, W_res) are the paper's powers in W; energies are E_*, in J."""
    import re

    pattern = re.compile(r"W_diss[^|\n]{0,12}\((m?J)\)|W_diss[^\n]{0,40}\benergy\b")
    offenders = []
    for path in [*ROOT.glob("*.md"), *ROOT.glob("docs/*.md"), *ROOT.glob("agents/*.py"),
                 *ROOT.glob("undulate_env/*.py"), *ROOT.glob("configs/**/*.yaml")]:  # fmt: skip
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if pattern.search(line):
                offenders.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert offenders == []
