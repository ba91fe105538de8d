"""The hyperparameter search of the unknown-force task's learned controllers (agents.rl.hp_search):
a real tiny PPO search (the recipe shrunk: 2 envs, 8-step episodes from rest, training packing 0,
2 trials x 64 env steps) writes its trials and best, continues a trial cut short without training
it again, and reruns without redoing finished trials; only training packings 0-7 are played; bad
--trials / --steps / --packings are one line; TQC's space maps onto its recipe."""

from __future__ import annotations

import json
from pathlib import Path

import optuna
import pytest

from agents.common.outputs import read_rows
from agents.rl import force_leaderboard as fl
from agents.rl import hp_search as hs
from agents.rl import train as train_module
from agents.rl.hp_search_report import report

ROOT = Path(__file__).resolve().parents[1]
PPO = ROOT / "configs" / "ppo" / "ppo_unknown_force.yaml"
TQC = ROOT / "configs" / "ppo" / "tqc_unknown_force.yaml"
FAST = {"warmup_time": 0.0, "max_episode_steps": 8, "observation_horizon": 8}
TINY = ["n_envs=2", "hyperparameters.n_steps=16", "hyperparameters.batch_size=32",
        "policy_kwargs.net_arch=[8]", "checkpoint_freq=32", "env_kwargs.n_packings=1"]  # fmt: skip
STEPS = 64


def _search(out: Path, trials: int, **kw):
    return hs.search(PPO, out, trials=trials, steps=STEPS, packings=[0], sets=TINY,
                     task_overrides=FAST, verbose=False, **kw)  # fmt: skip


class Counter:
    """Wraps a function, counting its calls; ``fail_on``: raise KeyboardInterrupt at that call."""

    def __init__(self, fn, fail_on: int | None = None) -> None:
        self.fn, self.calls, self.fail_on = fn, [], fail_on

    def __call__(self, *args, **kwargs):
        self.calls.append(args)
        if self.fail_on is not None and len(self.calls) == self.fail_on:
            raise KeyboardInterrupt("killed")
        return self.fn(*args, **kwargs)


def test_a_tiny_search_resumes_and_keeps_finished_trials(tmp_path, monkeypatch, capsys):
    out = tmp_path / "search"
    trains = Counter(train_module.train)
    monkeypatch.setattr(train_module, "train", trains)
    best = _search(out, 1)
    assert len(trains.calls) == 1 and best["budget"]["trials"] == 1
    # trial 0 is the recipe as written
    assert best["best"]["params"] == {"learning_rate": 3e-4, "log_std_init": -1.0,
                                      "n_epochs": 10, "gamma": 0.995, "residual_scale": 0.5}
    # the second trial is killed after its training, during its second episode
    plays = Counter(fl.play_job, fail_on=2)
    monkeypatch.setattr(fl, "play_job", plays)
    with pytest.raises(KeyboardInterrupt):
        _search(out, 2)
    assert len(trains.calls) == 2
    study = optuna.load_study(study_name=hs.STUDY_NAME, storage=hs.storage_url(out))
    cut = study.trials[1]
    assert cut.state == optuna.trial.TrialState.RUNNING
    # rerun: the cut trial goes on with its parameters, neither trained nor played again
    plays = Counter(fl.play_job)
    monkeypatch.setattr(fl, "play_job", plays)
    best = _search(out, 2)
    assert len(trains.calls) == 2 and len(plays.calls) == 2  # the two episodes it lacked
    rows = read_rows(out / "trials.csv")
    assert [r["number"] for r in rows] == ["0", "1"]
    assert float(rows[1]["learning_rate"]) == pytest.approx(cut.params["learning_rate"])
    for r in rows:
        assert int(r["env_steps"]) == STEPS and float(r["wall_s"]) > 0
        assert float(r["minus_zero_action"]) == pytest.approx(
            float(r["score"]) - best["zero_action"]["score"])
    # the score: packing 0's mean return over the three forces, each episode the board's
    eps = read_rows(out / "trial_001" / "training_episodes.csv")
    assert sorted(float(e["F0"]) for e in eps) == [0.5, 0.8, 1.5]
    assert {e["packing"] for e in eps} == {"0"} and {e["split"] for e in eps} == {"training"}
    mean = sum(float(e["return"]) for e in eps) / 3
    assert float(rows[1]["score"]) == pytest.approx(mean)
    # best.json: the best trial, the zero-action reference, the budget
    on_disk = json.loads((out / "best.json").read_text())
    assert on_disk["best"]["number"] == int(max(rows, key=lambda r: float(r["score"]))["number"])
    assert on_disk["budget"]["train_env_steps"] == 2 * STEPS
    assert on_disk["budget"]["eval_env_steps"] == 3 * 3 * FAST["max_episode_steps"]
    assert on_disk["zero_action"]["score"] == best["zero_action"]["score"]
    assert on_disk["best"]["config_entries"]["hyperparameters.n_epochs"] in (5, 10, 20)
    assert on_disk["packings"] == [0] and on_disk["sampler_resumes"] == []
    # a third run does nothing: no training, no episode, the same outputs
    text = (out / "trials.csv").read_text()
    _search(out, 2)
    assert len(trains.calls) == 2 and len(plays.calls) == 2
    assert (out / "trials.csv").read_text() == text
    # a lost sampler is said, not silent
    (out / hs.SAMPLER_FILE).unlink()
    capsys.readouterr()
    assert _search(out, 2)["sampler_resumes"]
    assert "sampler.pkl is missing" in capsys.readouterr().err
    # another seed or budget is another search
    with pytest.raises(ValueError, match=r"--seed: the search in .* was started with another"):
        _search(out, 2, seed=1)
    md = report(out)
    assert "Zero-action start" in md and md.count("\n| ") == 3
    assert hs.main(["report", "--out", str(out)]) == 0


def test_only_training_packings_and_one_line_errors(tmp_path, capsys):
    for bad in ([8], [0, 23], [100], [0, 0], []):
        with pytest.raises(ValueError, match=r"--packings"):
            hs.search(PPO, tmp_path / "x", trials=1, packings=bad, verbose=False)
    assert not (tmp_path / "x").exists()
    for argv, needs in (
        (["--packings", "8"], "training packings only, 0-7"),
        (["--trials", "0"], "--trials: got '0'; must be an integer in [1, 1000]"),
        (["--steps", "0"], "--steps: got '0'; must be an integer in [1, 10000000]"),
        (["--steps", "100"], "--steps: got 100; must be an integer in [2000, 10000000]"),
        (["--set", "hyperparameters.gamma=0.9"], "is searched or held by the search"),
    ):
        args = ["run", "--config", str(PPO), "--out", str(tmp_path / "y"), "--trials", "1",
                *argv]  # fmt: skip
        try:
            rc = hs.main(args)
        except SystemExit as exc:  # argparse's own checks
            rc = exc.code
        assert rc == 2
        err = capsys.readouterr().err
        assert needs in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "y").exists()
    from agents.common.cli_args import undocumented_options

    assert undocumented_options(hs.build_parser()) == []


def test_tqc_space_maps_onto_its_recipe():
    base = hs.base_config(TQC)
    start = hs.recipe_params(base)
    assert start == {"learning_rate": 3e-4, "log_std_init": -2.0, "gradient_steps": 4,
                     "tau": 0.005, "ent_coef_init": 0.1, "residual_scale": 0.5}  # fmt: skip
    params = {**start, "ent_coef_init": 0.05, "gradient_steps": 2, "residual_scale": 0.25}
    cfg = hs.trial_config(base, params, 5000, 3)
    hp = cfg["hyperparameters"]
    assert hp["ent_coef"] == "auto_0.05" and hp["gradient_steps"] == 2 and hp["train_freq"] == 1
    assert cfg["env_kwargs"]["residual_scale"] == 0.25 and cfg["seed"] == 3
    assert cfg["n_timesteps"] == 5000
    # every draw of the space is a valid training file
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=0))
    for _ in range(5):
        trial = study.ask()
        drawn = {p.name: p.suggest(trial) for p in hs.SPACES["tqc"]}
        hs.trial_config(base, drawn, 5000, 0)
        study.tell(trial, 0.0)
