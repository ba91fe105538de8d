"""The bookkeeping of benchmarks/throughput.py's interleaved rounds (not its timings).

The aggregation on hand-made rounds (medians, [min, max], ratios formed within a round, failed
rounds left out), the /proc/stat arithmetic, and a whole run of ``main`` on a 20-body system with
tiny windows: its JSON line has the keys, and its ratios are the per-round quotients of its rates.
"""

from __future__ import annotations

import json
import shutil
import statistics

import pytest
from test_benchmark_inputs import tiny_sim

from benchmarks import throughput as tp
from benchmarks import throughput_report as report
from benchmarks.windows import Window, cpu_window


def _windows(rates: dict[str, list[float | None]]) -> dict[str, list[Window | None]]:
    return {
        k: [None if r is None else Window(rate=r, wall_s=1.0, cpu_s=0.5) for r in rs]
        for k, rs in rates.items()
    }


def test_median_range():
    assert report.median_range([3.0, 1.0, 2.0]) == (2.0, [1.0, 3.0])
    assert report.median_range([4.0, 1.0]) == (2.5, [1.0, 4.0])
    assert report.median_range([None, 5.0, float("nan")]) == (5.0, [5.0, 5.0])
    assert report.median_range([None, None]) == (None, None)


def test_ratios_are_formed_within_each_round():
    # The median of the per-round ratios (2.0) differs from the ratio of the medians
    # (3 / 1.5 = 2.0 would hide it, so use numbers where they differ): 4/1, 2/1, 3/2
    rates = {"ours_1t": [4.0, 2.0, 3.0], "lammps_1t": [1.0, 1.0, 2.0],
             "ours_all": [8.0, None, 5.0]}  # fmt: skip
    out = report.aggregate(_windows(rates), 3)
    assert out["ratio_lammps_1t_rounds"] == [4.0, 2.0, 1.5]
    assert out["ratio_lammps_1t"] == 2.0 != out["ours_1t"] / out["lammps_1t"]
    assert out["ratio_lammps_1t_range"] == [1.5, 4.0]
    # a failed round (None) is left out of the median, and of the ratios of that round only
    assert out["speedup_all_threads_rounds"] == [2.0, None, 5.0 / 3.0]
    assert out["speedup_all_threads"] == pytest.approx(statistics.median([2.0, 5.0 / 3.0]))
    assert out["ours_all"] == 6.5 and out["ours_all_range"] == [5.0, 8.0]
    # variants that never ran: null figures, rounds of nulls
    assert out["liggghts_2p"] is None and out["liggghts_2p_rounds"] == [None, None, None]
    assert out["ratio_liggghts_2p"] is None and out["ratio_liggghts_2p_range"] is None
    assert out["ours_1t_cpu_use_rounds"] == [0.5, 0.5, 0.5]
    assert out["ours_1t_runs"] == out["ours_1t_rounds"] == [4.0, 2.0, 3.0]


def test_cpu_window_from_proc_stat():
    # user nice system idle iowait irq softirq steal guest guest_nice (guest counted in user)
    before = (100, 0, 20, 500, 0, 0, 0, 10, 7, 0)
    after = (160, 0, 30, 520, 10, 0, 0, 20, 50, 0)  # +60 user +10 sys +20 idle +10 io +10 steal
    w = cpu_window(before, after, n_cpus=2)
    assert w["steal_frac"] == pytest.approx(10 / 110)
    assert w["busy_cpus"] == pytest.approx(70 / 110 * 2)
    assert cpu_window(None, after, 2) == {"steal_frac": None, "busy_cpus": None}
    assert cpu_window(before, before, 2)["busy_cpus"] is None  # no tick elapsed


def test_rounds_rotate_the_order():
    seen: list[str] = []

    def fake(key: str) -> Window:
        seen.append(key)
        return Window(rate=1.0)

    windows, durations = tp.run_rounds({k: fake for k in ("ours_1t", "lammps_1t", "ours_all")}, 3)
    assert seen[:3] == ["ours_1t", "lammps_1t", "ours_all"]
    assert seen[3:6] == ["lammps_1t", "ours_all", "ours_1t"]
    assert len(durations) == 3 and all(len(ws) == 3 for ws in windows.values())


def _run_main(monkeypatch, capsys, *extra: str) -> dict:
    # A 20-body system instead of the preset's packing: the bookkeeping, not the speed
    def prepare(cfg, packing_fraction, seed):
        return tiny_sim(), 0.0, {"preparation_cached_s": None, "cache": "test"}

    monkeypatch.setattr(tp, "prepare", prepare)
    tp.main(["--preset", "small", "--steps", "40", "--warmup", "40", "--rounds", "2",
             "--no-jit-probe", *extra])  # fmt: skip
    out = capsys.readouterr().out
    assert "| engine | parallelism |" in out and "Commit " in out
    return json.loads(out.strip().splitlines()[-1])


KEYS = ["ours_1t", "ours_strips_1t", "ours_all", "lammps_1t", "lammps_2p", "liggghts_1t",
        "liggghts_2p", "ratio_lammps_1t", "ratio_lammps_2p", "ratio_liggghts_1t",
        "ratio_liggghts_2p", "speedup_all_threads", "contacts_per_body", "dem_core_revision",
        "steps", "warmup", "rounds", "nproc", "cpu_model"]  # fmt: skip


def _check_ratios(r: dict, name: str, num: str, den: str) -> None:
    a, b = r[f"{num}_rounds"], r[f"{den}_rounds"]
    assert r[f"{name}_rounds"] == pytest.approx([x / y for x, y in zip(a, b, strict=True)])
    assert r[name] == pytest.approx(statistics.median(r[f"{name}_rounds"]))
    assert r[f"{name}_range"] == pytest.approx([min(r[f"{name}_rounds"]), max(r[f"{name}_rounds"])])


def test_main_no_peers(monkeypatch, capsys):
    r = _run_main(monkeypatch, capsys, "--no-peers")
    for key in KEYS:
        assert key in r, key
    for key in report.OURS:
        rounds = r[f"{key}_rounds"]
        assert len(rounds) == 2 and all(v > 0 for v in rounds)
        assert r[key] == pytest.approx(statistics.median(rounds))
        assert all(c is not None and c >= 0 for c in r[f"{key}_cpu_s_rounds"])
        assert len(r[f"load_avg_before_{key}"]) == 2
    _check_ratios(r, "speedup_all_threads", "ours_all", "ours_1t")
    assert r["lammps_1t"] is None and r["ratio_lammps_1t"] is None
    assert r["lammps_1t_rounds"] == [None, None]
    assert r["all_threads_same_state"] is True


@pytest.mark.skipif(
    shutil.which("lmp") is None
    or shutil.which("liggghts") is None
    or shutil.which("mpirun") is None,
    reason="the peer engines (lmp, liggghts, mpirun) are not installed",
)
def test_main_with_peers(monkeypatch, capsys):
    r = _run_main(monkeypatch, capsys)
    assert r["peer_errors"] == {}, r["peer_errors"]
    assert set(r["peer_warmups"]) == {"lammps", "liggghts"}
    for engine in ("lammps", "liggghts"):
        for suffix, ours in (("1t", "ours_1t"), ("2p", "ours_all")):
            key = f"{engine}_{suffix}"
            assert all(v > 0 for v in r[f"{key}_rounds"]), key
            # the loop time is inside the engine process's wall time (start-up left out)
            for loop, wall in zip(r[f"{key}_wall_s_rounds"], r[f"{key}_process_wall_s_rounds"],
                                  strict=True):  # fmt: skip
                assert 0 < loop < wall
            _check_ratios(r, f"ratio_{key}", ours, key)
