"""The evaluation tool of GranularIntruderUnknownForce-v0 (agents.rl.force_leaderboard), on short
episodes (3 control intervals, no warm-up) of packing 8 and a tiny TQC run: the test packings
are refused without ``--test`` and always by ``curve`` and ``distill``; ``evaluate`` and
``curve`` resume (a second call plays nothing); the zero action of the residual mode plays its
base schedule to the bit; the distillation of a policy whose action is a known function of the
schedule's phase recovers that function; the wall times of the curve."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.common.outputs import read_rows
from agents.rl import force_entries as fe
from agents.rl import force_leaderboard as fl

ROOT = Path(__file__).resolve().parents[1]
STEPS = 3
#: Short episodes from rest (tests only); the horizon of t/T follows the episode limit.
FAST = {"warmup_time": 0.0, "max_episode_steps": STEPS, "observation_horizon": STEPS}
BASE = {"omega": 359.519097459905, "amplitude": 0.4234794583932502, "bias": 0.06752373088763586,
        "waveform": "sine", "phase": 0.0}  # fmt: skip


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    """A TQC training of 8 env steps on the task in schedule_residual mode (the plan's config,
    shrunk; packing 0), checkpoints at 0, 4 and 8 steps."""
    from agents.rl.train import load_train_config, train

    cfg = load_train_config(ROOT / "configs" / "ppo" / "tqc_unknown_force.yaml")
    cfg.update(n_envs=1, n_timesteps=8, checkpoint_freq=4,
               hyperparameters={**cfg["hyperparameters"], "learning_starts": 4,
                                "batch_size": 4, "buffer_size": 64, "gradient_steps": 1},
               policy_kwargs={**cfg["policy_kwargs"], "net_arch": [8, 8], "n_quantiles": 5},
               env_kwargs={**cfg["env_kwargs"], "n_packings": 1, "max_episode_steps": 4,
                           "observation_horizon": 4, "warmup_time": 0.0})  # fmt: skip
    out = tmp_path_factory.mktemp("force_board") / "tqc_s0"
    train(cfg, out, verbose=0)
    return out


@pytest.fixture(scope="module")
def base_json(tmp_path_factory) -> Path:
    """The run's base schedule as a search's best.json."""
    path = tmp_path_factory.mktemp("force_board_base") / "best.json"
    path.write_text(json.dumps({"schedule": BASE}))
    return path


def test_test_packings_need_test_and_are_never_played_by_curve_or_distill(tmp_path, capsys):
    entry = [fe.parse_entry(f"bar=schedule:{tmp_path / 'best.json'}")]
    with pytest.raises(ValueError, match=r"100-163 are the held-out test set.*pass --test"):
        fl.evaluate(entry, [8, 100], csv=tmp_path / "x.csv", verbose=False)
    with pytest.raises(ValueError, match=r"training packings"):
        fl.evaluate(entry, [3, 8], csv=tmp_path / "x.csv", verbose=False)
    for command in (fl.curve, fl.distill):
        with pytest.raises(ValueError, match=r"held-out test set, played once per entry by "
                                             r"`evaluate --test`"):  # fmt: skip
            command(tmp_path, packings=[8, 163], verbose=False)
    assert not (tmp_path / "x.csv").exists()
    # the command line: one line, exit 2, nothing played
    assert fl.main(["evaluate", "--entry", f"bar=schedule:{tmp_path / 'b.json'}",
                    "--packings", "120", "--csv", str(tmp_path / "x.csv")]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "held-out test set" in err and "--test" in err and len(err.splitlines()) == 1
    assert fl.main(["curve", "--run", str(tmp_path), "--packings", "100"]) == 2
    assert "`curve` chooses things" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        fl.main(["curve", "--run", str(tmp_path), "--test"])  # no such option there
    from agents.common.cli_args import undocumented_options

    assert undocumented_options(fl.build_parser()) == []


def test_the_test_flag_plays_a_test_packing(tmp_path, base_json):
    entry = [fe.parse_entry(f"bar=schedule:{base_json}")]
    assert fl.evaluate(entry, [100], csv=tmp_path / "t.csv", test=True, overrides=FAST,
                       verbose=False) == 3  # fmt: skip
    rows = read_rows(tmp_path / "t.csv")
    assert {(r["split"], r["packing"]) for r in rows} == {("test", "100")}
    assert sorted(float(r["F0"]) for r in rows) == list(fe.FORCES)


def test_zero_action_is_the_base_schedule_and_evaluate_resumes(tmp_path, tiny_run, base_json,
                                                               monkeypatch):  # fmt: skip
    csv = tmp_path / "board.csv"
    entries = [fe.parse_entry(t) for t in (
        f"tuned_force_mixture=schedule:{base_json}", f"zero=zero_action:{tiny_run}",
        f"untrained=learned:{tiny_run}@0", f"tqc=learned:{tiny_run}@final")]  # fmt: skip
    assert fl.evaluate(entries, [8], csv=csv, overrides=FAST, verbose=False) == 12
    rows = read_rows(csv)
    by = {(r["policy"], float(r["F0"])): r for r in rows}
    metrics = ("return", "mean_velocity", "progress_per_energy", "net_progress",
               "total_positive_work", "total_charged_energy", "total_dissipated_energy",
               "elapsed_steps", "outcome")  # fmt: skip
    for f in fe.FORCES:
        sched, zero = by[("tuned_force_mixture", f)], by[("zero", f)]
        # action 0 in the residual mode plays the base schedule: the same episode, to the bit
        assert all(zero[m] == sched[m] for m in metrics), f
        # so does the untrained model (zero_init_action: its deterministic action is 0)
        assert all(by[("untrained", f)][m] == sched[m] for m in metrics), f
        assert int(sched["elapsed_steps"]) == STEPS
        # the task's reward: the return is the episode's progress per energy
        assert float(sched["return"]) == pytest.approx(float(sched["progress_per_energy"]),
                                                       rel=1e-9)  # fmt: skip
    assert {r["family"] for r in rows if r["policy"] == "zero"} == {"control"}
    assert {r["train_seed"] for r in rows if r["policy"] == "tqc"} == {"0"}
    assert {r["checkpoint"] for r in rows if r["policy"] == "tqc"} == {"8"}
    assert {r["train_seed"] for r in rows if r["policy"] == "tuned_force_mixture"} == {""}
    # a second call plays nothing new
    text = csv.read_text()

    def boom(*args, **kwargs):
        raise AssertionError("played again")

    monkeypatch.setattr(fl, "play_job", boom)
    assert fl.evaluate(entries, [8], csv=csv, overrides=FAST, verbose=False) == 0
    assert csv.read_text() == text
    # the same name for another policy is refused, not mixed in
    with pytest.raises(ValueError, match=r"entry 'zero' .* was played as 'zero_action"):
        fl.evaluate([fe.parse_entry(f"zero=learned:{tiny_run}@4")], [8], csv=csv,
                    overrides=FAST, verbose=False)  # fmt: skip


def test_curve_resumes_and_names_the_best_checkpoint(tiny_run, monkeypatch):
    best = fl.curve(tiny_run, every=4, packings=[8], overrides=FAST, verbose=False)
    rows = read_rows(tiny_run / fl.CURVE_FILE)
    assert sorted({int(r["steps"]) for r in rows}) == [0, 4, 8]
    assert len(rows) == 3 * len(fe.FORCES)
    means = {t: np.mean([float(r["return"]) for r in rows if int(r["steps"]) == t])
             for t in (0, 4, 8)}  # fmt: skip
    assert best["steps"] == max(means, key=lambda t: (means[t], -t))
    assert best["validation_mean"] == pytest.approx(means[best["steps"]], rel=1e-12)
    assert best["final_steps"] == 8 and best["checkpoint"].startswith("checkpoints/")
    saved = json.loads((tiny_run / fl.BEST_FILE).read_text())
    assert saved["steps"] == best["steps"] and saved["validation_ci95"] is None  # one packing
    walls = [float(r["wall_time_s"]) for r in sorted(rows, key=lambda r: int(r["steps"]))]
    assert walls[0] == 0.0 and walls == sorted(walls)
    assert {r["wall_time_source"] for r in rows} <= {"progress.csv", "mtime"}
    # the learned kind's default checkpoint is now validation_best's
    (player,) = fe.players(fe.parse_entry(f"tqc=learned:{tiny_run}"), FAST)
    assert player.checkpoint == best["steps"]
    text = (tiny_run / fl.CURVE_FILE).read_text()
    monkeypatch.setattr(fl, "play_job", lambda *a, **k: pytest.fail("played again"))
    assert fl.curve(tiny_run, every=4, packings=[8], overrides=FAST,
                    verbose=False)["steps"] == best["steps"]  # fmt: skip
    assert (tiny_run / fl.CURVE_FILE).read_text() == text
    # every=8 keeps 0 and 8 (the last one is always played)
    assert [t for t, _ in fl.curve_checkpoints(tiny_run, 8)] == [0, 8]


class PhaseModel:
    """A fake model: its action's swing is 0.3 cos of the base schedule's phase at the control
    interval's midpoint, read from the observed waveform argument (index 5 of the schedule
    modes' observation: (omega t mod 2 pi)/pi - 1 at the interval's start)."""

    def __init__(self, omega: float, dt: float) -> None:
        self.omega, self.dt = omega, dt

    def predict(self, obs, deterministic=True):
        start = math.pi * (float(obs[0, 5]) + 1.0)
        mid = start + 0.5 * self.omega * self.dt
        return np.array([[0.0, 0.3 * math.cos(mid), 0.0]]), None


def test_the_distillation_recovers_a_known_function_of_the_phase(tmp_path, monkeypatch):
    run = tmp_path / "fake_run"
    run.mkdir()
    controller = {"action_mode": "schedule_residual", "residual_schedule": BASE,
                  "residual_scale": 0.5, "omega_min": 40.0, "omega_max": 500.0}  # fmt: skip
    cfg = {"env_id": fe.ENV_ID, "seed": 3, "env_kwargs": controller}
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    dt = 0.002  # the task's control interval (checked below)
    steps = 9  # 9 x 0.72 rad: every one of 4 bins is visited

    def build(spec, overrides):
        policy = fe.ModelPolicy(PhaseModel(BASE["omega"], dt), None, cfg)
        return [fe.Player(fe.controller_kwargs(cfg, run, overrides), policy.episode,
                          identity="phase model", train_seed=3)]  # fmt: skip

    monkeypatch.setitem(fe.KINDS, "phase_model", fe.Kind("learned", build))
    fast = {**FAST, "max_episode_steps": steps, "observation_horizon": steps}
    out = fl.distill(run, packings=[8], n_bins=4, overrides=fast, verbose=False,
                     spec=fe.EntrySpec("phase", "phase_model", str(run)))  # fmt: skip
    assert fe.task_env(controller, fast, 8).task.control_interval == dt
    phases = [fe.schedule_phase(BASE["omega"], k, dt) for k in range(steps)]
    bins = [fe.phase_bin(BASE["omega"], k, dt, 4) for k in range(steps)]
    for b in range(4):
        expected = np.mean([0.3 * math.cos(p) for p, bb in zip(phases, bins, strict=True)
                            if bb == b])
        assert out["mean_action"][b][1] == pytest.approx(expected, abs=1e-5)
        assert out["mean_action"][b][0] == 0.0 and out["mean_action"][b][2] == 0.0
        assert out["count"][b] == 3 * bins.count(b)  # three forces
    assert set(out["by_force"]) == {f"{f:g}" for f in fe.FORCES}
    saved = json.loads((run / fl.DISTILLATION_FILE).read_text())
    assert saved["mean_action"] == out["mean_action"] and saved["base_schedule"] == BASE
    # the distilled entry plays the bin of each step's phase, open loop
    act = fe.distilled_actor(saved)(8, 0.5)

    class Task:
        control_interval = dt

    for k in range(20):
        b = fe.phase_bin(BASE["omega"], k, dt, 4)
        assert list(act(Task, k, None)) == saved["mean_action"][b]
    (player,) = fe.players(fe.parse_entry(f"d=distilled:{run}"), fast)
    assert player.train_seed == 3 and player.identity.startswith("distilled ")


def test_the_phase_is_the_midpoint_of_the_interval():
    dt, omega = 0.002, 300.0
    assert fe.schedule_phase(omega, 0, dt) == pytest.approx(omega * 0.5 * dt)
    k = 11  # 11.5 x 0.6 rad = 6.9 rad: one period later
    assert fe.schedule_phase(omega, k, dt) == pytest.approx(omega * 11.5 * dt - 2 * math.pi)
    assert fe.phase_bin(omega, k, dt) == int(16 * (omega * 11.5 * dt - 2 * math.pi)
                                             / (2 * math.pi))  # fmt: skip


def test_wall_times_add_resumed_segments_and_fall_back_to_mtimes(tmp_path):
    run = tmp_path / "run"
    (run / "tb").mkdir(parents=True)
    (run / "tb" / "progress.csv").write_text(
        "time/total_timesteps,time/time_elapsed,x\n1000,10,a\n2000,20,b\n3000,12,c\n4000,22,d\n")
    walls, source = fl.wall_times(run, [0, 1500, 3500, 4000, 5000])
    assert source == "progress.csv"
    assert walls == {0: 0.0, 1500: 15.0, 3500: 37.0, 4000: 42.0, 5000: None}
    (run / "train_info.json").write_text(json.dumps({"timesteps": 5000, "wall_time_s": 50.0}))
    assert fl.wall_times(run, [4500])[0] == {4500: 46.0}
    other = tmp_path / "other"
    (other / "checkpoints").mkdir(parents=True)
    for n, t in ((0, 100.0), (10, 160.0)):
        p = other / "checkpoints" / f"ppo_{n}_steps.zip"
        p.write_bytes(b"")
        os.utime(p, (t, t))
    assert fl.wall_times(other, [0, 10]) == ({0: 0.0, 10: 60.0}, "mtime")


def test_the_rule_and_harmonics_entries_play_what_a_hand_rollout_plays(tmp_path) -> None:
    """A closed-loop rule with non-zero gains and a harmonics schedule, as board entries, return
    what stepping the registered task by hand with the same actions returns (the rule reads each
    step's observation)."""
    import gymnasium as gym

    from agents.rl.medium_bars import FeedbackRule, HarmonicSchedule
    from undulate_env.schedules import HALF_PI

    rule = FeedbackRule(omega=BASE["omega"], amplitude=BASE["amplitude"], bias=BASE["bias"],
                        swing_boost=0.3, slow_speed=0.05, lateral_gain=0.2, waveform="sine")
    harm = HarmonicSchedule(omega=300.0, bias=0.05, a1=0.4, a2=0.1, a3=0.05)
    paths = {}
    for name, policy in (("rule", rule), ("harm", harm)):
        paths[name] = tmp_path / f"{name}.json"
        paths[name].write_text(json.dumps({"schedule": policy.as_dict()}))
    entries = [fe.parse_entry(f"rule=feedback_rule:{paths['rule']}"),
               fe.parse_entry(f"harm=harmonics:{paths['harm']}")]
    csv = tmp_path / "board.csv"
    assert fl.evaluate(entries, [8], csv=csv, overrides=FAST, verbose=False) == 6
    rows = {(r["policy"], float(r["F0"])): float(r["return"]) for r in read_rows(csv)}
    assert {r["family"] for r in read_rows(csv)} == {"closed_loop_rule", "open_loop"}
    for force in fe.FORCES:
        kw = {k: v for k, v in FAST.items() if k != "observation_horizon"}  # no interval block
        env = gym.make(fe.ENV_ID, n_packings=fe.N_PACKINGS, **kw)
        task = env.unwrapped.task
        for name in ("rule", "harm"):
            obs, _ = env.reset(seed=8, options={"F0": force})
            total = 0.0
            for k in range(STEPS):
                if name == "rule":
                    offset = 0 if task.exclude_current_positions_from_observation else 1
                    th = rule.angles(k, obs, task.control_interval, task.velocity_scale, offset)
                    action = (th / HALF_PI).astype(np.float32)
                else:
                    action = np.array([harm.action_at_step(k, task.control_interval)],
                                      dtype=np.float32)  # fmt: skip
                obs, r, *_ = env.step(action)
                total += r
            assert rows[(name, force)] == total, (name, force)
        env.close()
