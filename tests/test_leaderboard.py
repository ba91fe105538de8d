"""The schedule search and the leaderboard (agents.rl.leaderboard, agents.rl.leaderboard_report):
a resumable CMA-ES search on the sweep engine's executors (inline, local processes, a real Dask
LocalCluster), the held-out evaluation, and the report's statistics against scipy."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import optuna
import pytest
from scipy import stats

from agents.common import stats as S
from agents.rl import leaderboard as lb
from agents.rl import leaderboard_report as rep
from undulate_env import Schedule

FAST = {"max_episode_steps": 2}
ROOT = Path(__file__).resolve().parents[1]


def test_search_resumes_and_reevaluates_cut_trials(tmp_path) -> None:
    out = tmp_path / "tune"
    best = lb.tune(out, trials=3, packings=[0, 1], workers=0, env_kwargs=FAST, verbose=False)
    rows = lb.read_rows(out / "trials.csv")
    assert sorted({int(r["trial"]) for r in rows}) == [0, 1, 2] and len(rows) == 6
    means = {}
    for r in rows:
        means.setdefault(int(r["trial"]), []).append(float(r["return"]))
    assert best["value"] == pytest.approx(max(np.mean(v) for v in means.values()))
    # the return of every episode is its progress per energy (v1's identity)
    for r in rows:
        assert float(r["return"]) == pytest.approx(float(r["progress_per_energy"]), rel=1e-9)
    # a trial cut short by a kill (asked, never told) is evaluated again on resume
    study = optuna.load_study(study_name="schedules", storage=f"sqlite:///{out / 'study.db'}")
    cut = study.ask({k: optuna.distributions.FloatDistribution(0.0, 1.0)
                     for k in ("u_omega", "u_amplitude", "u_bias", "u_waveform")})  # fmt: skip
    lb.tune(out, trials=4, packings=[0, 1], workers=0, env_kwargs=FAST, verbose=False)
    study = optuna.load_study(study_name="schedules", storage=f"sqlite:///{out / 'study.db'}")
    states = [t.state for t in study.get_trials()]
    assert states.count(optuna.trial.TrialState.COMPLETE) == 4 and len(states) == 4
    assert cut.number in {int(r["trial"]) for r in lb.read_rows(out / "trials.csv")}
    # finished trials were not run again
    again = [r for r in lb.read_rows(out / "trials.csv") if int(r["trial"]) < 3]
    assert [r["return"] for r in again] == [r["return"] for r in rows]
    names = [n for n, _ in lb.tuned_entries(out)]
    assert names[0] == "tuned_best" and len(set(names)) == len(names)


def test_search_on_dask_and_local_processes(tmp_path) -> None:
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster:  # fmt: skip
        res = lb.tune(tmp_path / "dask", trials=2, packings=[0], env_kwargs=FAST,
                      scheduler=cluster.scheduler_address, verbose=False)  # fmt: skip
    assert len(lb.read_rows(tmp_path / "dask" / "trials.csv")) == 2
    res2 = lb.tune(tmp_path / "local", trials=2, packings=[0], workers=1, env_kwargs=FAST,
                   verbose=False)  # fmt: skip
    # same seed, same sampler: the same trials whatever the executor
    assert res2["params"] == res["params"] and res2["value"] == pytest.approx(res["value"])


def test_trial_parameters_cover_the_family() -> None:
    assert lb.trial_schedule({"u_omega": 0, "u_amplitude": 0, "u_bias": 0.5,
                              "u_waveform": 0.1}).waveform == "sine"  # fmt: skip
    s = lb.trial_schedule({"u_omega": 1, "u_amplitude": 1, "u_bias": 0.5, "u_waveform": 1.0})
    assert s.waveform == "square" and s.omega == pytest.approx(500.0)
    assert s.amplitude == pytest.approx(math.pi / 2) and s.bias == pytest.approx(0.0)


def test_evaluate_and_report(tmp_path) -> None:
    tune_dir = tmp_path / "tune"
    lb.tune(tune_dir, trials=2, packings=[0], workers=0, env_kwargs=FAST, verbose=False)
    csv_path = tmp_path / "episodes.csv"
    held_out = {**FAST, "n_packings": 2}  # trained on packings 0 and 1
    lb.evaluate(csv_path, tune_dir, packings=(2, 3), env_kwargs=held_out, verbose=False)
    rows = lb.read_rows(csv_path)
    entries = lb.leaderboard_entries(tune_dir)
    assert len(rows) == 2 * len(entries)
    assert {r["family"] for r in rows} == {"constant", "sinusoid", "schedule"}
    assert sum(r["family"] == "sinusoid" for r in rows) == 2 * len(lb.SINUSOID_OMEGAS) >= 20
    assert any(r["policy"].startswith("tuned") for r in rows)
    for col in ("policy", "family", "train_seed", "packing", "return", "mean_velocity",
                "progress_per_energy", "outcome"):  # fmt: skip
        assert col in rows[0]
    for r in rows:  # the recorded return is the ratio recomputed from the recorded W+ and T
        assert rep.ratio(r) == pytest.approx(float(r["return"]), rel=1e-9, abs=1e-12)
    # resumed: nothing to do, the file is unchanged
    before = csv_path.read_text()
    lb.evaluate(csv_path, tune_dir, packings=(2, 3), env_kwargs=held_out, verbose=False)
    assert csv_path.read_text() == before
    with pytest.raises(ValueError, match=r"--packings: got 1; packings 0-1 are the task's"):
        lb.evaluate(csv_path, tune_dir, packings=(1, 2), env_kwargs=held_out, verbose=False)

    md = tmp_path / "leaderboard.md"
    md.write_text("# Leaderboard\n\nprose kept\n\n<!-- tables -->\n<!-- /tables -->\n\nend\n")
    text = rep.write_report(csv_path, md, tune_dir=tune_dir)
    full = md.read_text()
    assert full.startswith("# Leaderboard\n\nprose kept") and full.rstrip().endswith("end")
    assert "`tuned_best`" in text and "P0/2" in text and "Tuned best vs the best sinusoid" in text
    summary = rep.summary_table(rows)
    best = next(s for s in summary if s["policy"] == "tuned_best")
    other = next(s for s in summary if s["policy"] == "constant_push")
    a = {int(r["packing"]): float(r["return"]) for r in best["rows"]}
    b = {int(r["packing"]): float(r["return"]) for r in other["rows"]}
    d = np.array([b[k] - a[k] for k in sorted(a)])
    half = stats.t.ppf(0.975, d.size - 1) * d.std(ddof=1) / math.sqrt(d.size)
    assert other["diff_best"] == pytest.approx(d.mean()) and other["diff_best_ci"] == (
        pytest.approx(half))
    assert sorted(s["rank_return"] for s in summary) == list(range(1, len(summary) + 1))


def test_statistics() -> None:
    m, h, n = S.mean_ci([1.0, 2.0, 3.0, 4.0])
    assert (m, n) == (2.5, 4)
    assert h == pytest.approx(stats.t.ppf(0.975, 3) * np.std([1, 2, 3, 4], ddof=1) / 2)
    assert S.t_quantile(16) == pytest.approx(2.131, rel=1e-3)
    assert rep.iqm([1, 2, 3, 4, 100, -100, 2.5, 2.5]) == pytest.approx(2.5)
    point, lo, hi = rep.stratified_iqm_ci({0: [1.0, 2.0, 3.0, 4.0], 1: [2.0, 3.0, 4.0, 5.0]})
    assert lo <= point <= hi and point == pytest.approx(3.0)
    # a ratio recomputed at another resting cost
    r = {"F0": 1.0, "net_progress": 2.0, "total_positive_work": 1.0, "resting_power": 2.0,
         "episode_time": 0.5}  # fmt: skip
    assert rep.ratio(r) == pytest.approx(1.0) and rep.ratio(r, 2.0) == pytest.approx(2 / 3)


def test_schedule_rows_carry_their_parameters() -> None:
    s = Schedule(omega=250.0, amplitude=math.radians(25), bias=math.radians(-5),
                 waveform="square")  # fmt: skip
    row = {k: str(v) for k, v in lb.episode_row("x", "schedule", s, {
        "packing": 3, "return": 0.1, "mean_velocity": 0.0, "progress_per_energy": 0.1,
        "outcome": "time_cap", "net_progress": 0.0, "episode_time": 0.5,
        "total_positive_work": 0.0, "total_charged_energy": 0.0, "total_dissipated_energy": 0.0,
        "resting_power": 0.01, "elapsed_steps": 250}).items()}  # fmt: skip
    assert lb._same_schedule(row, s)
    assert not lb._same_schedule(row, Schedule(omega=250.0, amplitude=math.radians(25)))


def test_learned_rows_are_described_as_policies() -> None:
    row = {"family": "learned", "train_seed": 1, "waveform": "", "omega": ""}
    assert rep.describe_schedule(row) == "closed-loop policy, training seed 1"
    assert "nan" not in rep.describe_schedule(row)


def test_learned_seeds_are_aggregated_per_method() -> None:
    rng = np.random.default_rng(3)
    packs = range(8, 14)
    base = {p: 0.3 + 0.01 * p for p in packs}
    rows = [{"policy": "tuned_best", "family": "schedule", "packing": p, "return": base[p]}
            for p in packs]  # fmt: skip
    scores = {k: {p: base[p] + 0.02 * k + rng.normal(0, 0.01) for p in packs} for k in range(3)}
    rows += [{"policy": f"ppo_x_s{k}", "family": "learned", "train_seed": k, "packing": p,
              "return": v} for k, by in scores.items() for p, v in by.items()]  # fmt: skip
    rows += [{"policy": "ppo_lonely_s0", "family": "learned", "packing": p, "return": 1.0}
             for p in packs]  # one seed: no aggregate  # fmt: skip
    (agg,) = rep.learned_aggregates(rows)
    assert agg["method"] == "ppo_x" and agg["seeds"] == [0, 1, 2] and agg["n_packings"] == 6
    everything = [v for by in scores.values() for v in by.values()]
    assert agg["iqm"] == pytest.approx(stats.trim_mean(everything, 0.25))
    assert agg["iqm_lo"] <= agg["iqm"] <= agg["iqm_hi"]
    d = np.array([np.mean([scores[k][p] for k in range(3)]) - base[p] for p in packs])
    assert agg["diff_best"] == pytest.approx(d.mean())  # about +0.02, the middle seed's shift
    assert agg["diff_best_ci"] == pytest.approx(S.t_quantile(6) * d.std(ddof=1) / math.sqrt(6))
    assert "`ppo_x` | 0, 1, 2 |" in rep.learned_table([agg])


def test_report_never_shrinks_the_committed_leaderboard(tmp_path, capsys) -> None:
    """A report of fewer episodes or policies than the tables it would replace is refused before
    anything is drawn; the committed episodes give the committed tables' counts again."""
    docs = tmp_path / "docs"
    docs.mkdir()
    md = docs / "leaderboard.md"
    shutil.copy(ROOT / "docs" / "leaderboard.md", md)
    committed = ROOT / "docs" / "leaderboard_episodes.csv"
    one = tmp_path / "one.csv"
    one.write_text("".join(committed.read_text().splitlines(keepends=True)[:2]))
    before = md.read_text()
    assert lb.main(["report", "--csv", str(one), "--out", str(md)]) == 2
    err = capsys.readouterr().err
    assert "its tables hold 336 episodes of 21 policies; the report would hold 1 of 1" in err
    assert md.read_text() == before and not (docs / "figures").exists()
    assert lb.main(["report", "--csv", str(committed), "--out", str(md)]) == 0
    assert "; 336 episodes." in md.read_text() and (docs / "figures" / "leaderboard.png").is_file()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["report", "--csv", "{tmp}/none.csv"], "--csv {tmp}/none.csv: no such file"),
        (["report", "--csv", "{tmp}/empty.csv"], "no episode rows"),
        (["report", "--csv", "{tmp}/garbage.csv"], "not a leaderboard episodes file (no column"),
        (["learned", "--model", "{tmp}/none", "--name", "x", "--csv", "{tmp}/e.csv"],
         "{tmp}/none: no such model"),
        (["evaluate", "--tune", "{tmp}/none", "--csv", "{tmp}/e.csv"], "no finished trial"),
    ],
)  # fmt: skip
def test_leaderboard_errors_are_one_line(tmp_path, capsys, args, message) -> None:
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "garbage.csv").write_text("a,b\n1,2\n")
    argv = [a.format(tmp=tmp_path) for a in args]
    if argv[0] == "report":
        argv += ["--out", str(tmp_path / "leaderboard.md")]
    assert lb.main(argv) == 2
    err = capsys.readouterr().err
    assert message.format(tmp=tmp_path) in err and "Traceback" not in err
    assert err.startswith(f"python -m agents.rl.leaderboard {argv[0]}: ")
    assert not (tmp_path / "leaderboard.md").exists()


def test_a_resumed_search_draws_what_the_uninterrupted_one_draws(tmp_path) -> None:
    def params(out):
        rows = lb.read_rows(out / "trials.csv")
        return {int(r["trial"]): [float(r[k]) for k in ("u_omega", "u_amplitude", "u_bias")]
                for r in rows}  # fmt: skip

    kw = {"packings": [0], "workers": 0, "env_kwargs": FAST, "verbose": False, "seed": 5}
    lb.tune(tmp_path / "whole", trials=5, **kw)
    lb.tune(tmp_path / "parts", trials=2, **kw)
    lb.tune(tmp_path / "parts", trials=5, **kw)
    whole = params(tmp_path / "whole")
    assert sorted(whole) == [0, 1, 2, 3, 4] and params(tmp_path / "parts") == whole
    with pytest.raises(ValueError, match=r"--seed: got 6; the search in .* with seed 5"):
        lb.tune(tmp_path / "parts", trials=6, **{**kw, "seed": 6})


def test_a_search_over_conditions_scores_the_mean_over_every_medium(tmp_path) -> None:
    """With ``conditions`` each trial plays every packing under every condition (one row each,
    keyed by packing fraction) and its value is the mean of all of them; the rows of one medium
    are that medium's own episodes."""
    QUICK = {**FAST, "warmup_time": 0.0}  # from rest: no warm-up to build per medium
    conds = [{"packing_fraction": 0.79}, {"packing_fraction": 0.80}]
    out = tmp_path / "mixture"
    best = lb.tune(out, trials=2, packings=[0], workers=0, env_kwargs=QUICK, verbose=False,
                   conditions=conds)  # fmt: skip
    rows = lb.read_rows(out / "trials.csv")
    assert sorted((int(r["trial"]), float(r["packing_fraction"])) for r in rows) == [
        (0, 0.79), (0, 0.80), (1, 0.79), (1, 0.80)]
    by_trial: dict[int, list[float]] = {}
    for r in rows:
        by_trial.setdefault(int(r["trial"]), []).append(float(r["return"]))
    assert best["value"] == pytest.approx(max(np.mean(v) for v in by_trial.values()))
    sched = lb.trial_schedule(best["params"])
    alone = lb.run_schedules([sched], [0], {**QUICK, "packing_fraction": 0.79})[0]
    mine = [r for r in rows if int(r["trial"]) == best["number"]
            and float(r["packing_fraction"]) == 0.79]  # fmt: skip
    assert float(mine[0]["return"]) == alone["return"]
    # a finished search resumed asks for nothing more and keeps its rows
    lb.tune(out, trials=2, packings=[0], workers=0, env_kwargs=QUICK, verbose=False,
            conditions=conds)  # fmt: skip
    assert lb.read_rows(out / "trials.csv") == rows


def test_a_failed_write_of_the_report_is_one_line(tmp_path) -> None:
    """A full disk or a file-size limit while the report is written: one line naming the file
    (exit 1), no traceback, the tables as they were and no partial figure."""
    import subprocess
    import sys

    md = tmp_path / "leaderboard.md"
    md.write_text("# Leaderboard\n\n<!-- tables -->\n<!-- /tables -->\n")
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_FSIZE, (8192, 8192)); "
            "from agents.rl.leaderboard import main; sys.exit(main(sys.argv[1:]))")  # fmt: skip
    csv_path = ROOT / "docs" / "leaderboard_episodes.csv"
    argv = [sys.executable, "-c", code, "report", "--csv", str(csv_path), "--out", str(md)]
    proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=600)
    figure = tmp_path / "figures" / "leaderboard.png"
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert proc.stderr.strip().splitlines() == [
        f"python -m agents.rl.leaderboard report: a write failed: {figure}: File too large (disk "
        "full or file-size limit; nothing partial was left under the name)"]  # fmt: skip
    assert md.read_text() == "# Leaderboard\n\n<!-- tables -->\n<!-- /tables -->\n"
    assert not [p for p in tmp_path.rglob("*") if p.is_file() and p != md]
