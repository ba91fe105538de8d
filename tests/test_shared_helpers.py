"""The shared helpers of dem_core: atomic writes, code version, content hashes, jam detection,
and Simulation.copy()."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dem_core
from dem_core.engine.builders import two_disks
from dem_core.measurement.jam import (
    JAMMED,
    LEGACY_OUTCOMES,
    OUTCOMES,
    REACHED,
    TIME_CAP,
    JamDetector,
)
from dem_core.support.files import (
    atomic_path,
    clean_temp_files,
    hostname,
    parse_temp_name,
    temp_path,
    write_text_atomic,
)
from dem_core.support.hashing import content_hash, json_hash, to_json


# ------------------------------------------------------------------------------ atomic writes
def test_temp_names_say_whose_file_it_is(tmp_path: Path) -> None:
    tmp = temp_path(tmp_path / "run-a.h5")
    assert tmp.parent == tmp_path  # same folder: the rename stays on one filesystem
    parsed = parse_temp_name(tmp.name)
    assert parsed is not None
    assert (parsed.target, parsed.host, parsed.pid) == ("run-a.h5", hostname(), os.getpid())
    # Host names with dashes and dots still split: the pid and token are the last two fields.
    p = parse_temp_name(".x.h5.tmp-node-3.cluster-12345-00ff00ff")
    assert p is not None and (p.target, p.host, p.pid) == ("x.h5", "node-3.cluster", 12345)
    assert parse_temp_name("x.h5") is None and parse_temp_name(".x.h5.tmp-123-abcd") is None


def test_text_write_is_atomic_and_cleans_up_on_failure(tmp_path: Path) -> None:
    path = tmp_path / "summary.txt"
    write_text_atomic(path, "old\r\n")
    assert path.read_bytes() == b"old\r\n"  # newlines as given
    with pytest.raises(RuntimeError, match="full"), atomic_path(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("disk full")
    assert path.read_bytes() == b"old\r\n" and sorted(tmp_path.iterdir()) == [path]


def test_stale_temp_files_of_this_host_only_are_removed(tmp_path: Path) -> None:
    dead = int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                              capture_output=True, text=True).stdout)  # fmt: skip
    ours = tmp_path / f".a.tmp-{hostname()}-{dead}-0123abcd"
    theirs = tmp_path / f".a.tmp-elsewhere-{dead}-0123abcd"
    mine_alive = temp_path(tmp_path / "a")
    for p in (ours, theirs, mine_alive):
        p.write_bytes(b"")
    assert clean_temp_files(tmp_path) == [ours]
    assert theirs.exists() and mine_alive.exists()


# ------------------------------------------------------------------------------ version
def test_one_code_version_everywhere() -> None:
    from agents.sweeps import run

    v = dem_core.code_version()
    assert v.startswith(dem_core.__version__)
    # one function writes it into run files, sweeps and snapshots (test_io reads it back)
    assert run.code_version is dem_core.code_version


# ------------------------------------------------------------------------------ hashes
A = {"x": np.arange(5, dtype=np.float64), "k": np.array([[1, 2], [3, 4]], dtype=np.int64)}
B = {"t": np.linspace(0.0, 1.0, 3)}


def test_content_hashes_keep_the_digests_files_already_store() -> None:
    # Computed with the two former implementations (dem_core.storage.io and agents.sweeps.run):
    # snapshots and run files written before the merge must still verify.
    snapshot_style = content_hash(A, scalars={"dt": 3.2e-6, "names": ["a"]})
    assert snapshot_style == "06fcb084a9377d61adca2c2c143f4dc3cd625ed25447b950ab1973ad1f2be5c2"
    run_style = content_hash(A, B, {})
    assert run_style == "b96ed45901c08b657b8505a6939e9a278c0dcd78befee9d1514bbd9c469a1511"


def test_content_hash_sees_every_byte_and_the_layout() -> None:
    base = content_hash(A, B)
    changed = {**A, "x": A["x"].copy()}
    changed["x"][3] = np.nextafter(changed["x"][3], 10.0)
    assert content_hash(changed, B) != base
    assert content_hash({**A, "k": A["k"].reshape(4)}, B) != base  # same bytes, other shape
    assert content_hash(B, A) != base  # group order matters
    assert json_hash({"b": 1, "a": 0.1}) == json_hash({"a": 0.1, "b": 1})
    assert to_json({"a": np.float64(0.1)}) == '{"a":0.1}'


# ------------------------------------------------------------------------------ jam detection
def test_outcome_names_are_the_run_files_names() -> None:
    assert (REACHED, JAMMED, TIME_CAP) == ("reached_target", "jammed", "time_cap")
    assert set(LEGACY_OUTCOMES.values()) <= set(OUTCOMES)


def test_jam_is_declared_a_window_after_the_last_new_ground() -> None:
    det = JamDetector(window=3, min_progress=1.0)
    det.reset(0, 0.0)
    xs = [0.5, 1.2, 1.5, 1.9, 2.1, 2.1]  # new ground at t = 2 (x = 1.2); nothing after 2.2
    states = [det.update(t, x) for t, x in enumerate(xs, start=1)]
    assert states == [False, False, False, False, True, True] and det.jammed_at == 5
    assert not det.update(7, 2.3)  # new ground clears the jam
    assert det.jammed_at == 5  # the first jam since the reset is remembered


def test_rattling_without_advancing_is_a_jam() -> None:
    # Swings of 3 x min_progress around x = 0: a sliding difference x(t) - x(t - window) sees
    # "progress" at every forward swing; the anchor sees no new ground.
    det = JamDetector(window=4, min_progress=1.0)
    det.reset(0, 0.0)
    x = [1.5 * (-1) ** k for k in range(1, 13)]  # -1.5, +1.5, -1.5, ...
    jammed = [det.update(t, xi) for t, xi in enumerate(x, start=1)]
    assert jammed[1] is False  # the first swing to +1.5 is new ground
    assert all(jammed[5:])  # nothing beyond +1.5 after that: jammed one window later


def test_jam_progress_counts_toward_the_target_direction() -> None:
    det = JamDetector(window=2.0, min_progress=0.1, direction=-1.0)
    det.reset(0.0, 0.0)
    assert not det.update(1.0, -0.2) and not det.update(2.5, -0.35)
    assert det.update(4.5, 0.5)  # moving away from a target at negative x is no progress


def test_jam_detector_rejects_a_meaningless_window() -> None:
    with pytest.raises(ValueError, match="window"):
        JamDetector(window=0.0, min_progress=1.0)


# ------------------------------------------------------------------------------ copies
def test_simulation_copy_is_exact_and_independent() -> None:
    sim = two_disks("small", separation=0.0039, velocity_1=(0.05, 0.0), velocity_2=(-0.05, 0.0))
    sim.run(50)
    twin = sim.copy()
    mine = {**vars(sim), **vars(sim.state)}
    ids = {id(v) for v in mine.values() if isinstance(v, np.ndarray)}  # floats are immutable
    shared = [k for k, v in {**vars(twin), **vars(twin.state)}.items() if id(v) in ids]
    assert shared == []
    assert twin.system.bodies.radius is not sim.system.bodies.radius
    sim.run(200)
    twin.run(200)
    for name in ("x", "y", "vx", "vy", "omega", "ledger", "nbr_xi"):
        assert np.array_equal(getattr(sim.state, name), getattr(twin.state, name)), name
    assert sim.stats() == twin.stats()
    twin.state.x[0] += 1e-3
    assert sim.state.x[0] != twin.state.x[0]


# ------------------------------------------------------------------------------ one home each
def test_each_formula_has_one_home() -> None:
    """The disk mass, Herman's stiffness and the frequency mode's log map: every user gets the
    value of the one function (bit for bit), not a copy of the formula."""
    from dem_core import disk_mass, load_config
    from dem_core.measurement.minimum_model import herman_contact_stiffness, natural_frequency
    from dem_core.physics.contact import normal_stiffness
    from undulate_env.schedules import action_of_omega, omega_of_action
    from undulate_env.task import TaskSpec

    cfg = load_config("small")
    intr = cfg.intruder
    m_int = disk_mass(cfg.materials[intr.material].density, 0.5 * intr.diameter, intr.height)
    assert TaskSpec().intruder_mass == m_int == natural_frequency(cfg).m_int
    assert herman_contact_stiffness(2.0e9, 1e-3, 2e-3, 1e-6) == normal_stiffness(
        1e-6, 2e-3, 1e-3, 2.0e9)
    for a in (-1.0, -0.3, 0.0, 0.7, 1.0):
        assert action_of_omega(omega_of_action(a, 1.0, 1000.0), 1.0, 1000.0) == pytest.approx(
            a, abs=1e-12)


# ------------------------------------------------------------------------------ agents.common
def test_one_line_errors_of_the_report_commands(capsys) -> None:
    """The wrapper the leaderboard, PPO study and report commands share: a failed write exits 1
    naming the file, a missing or wrong-kind path or an expected error exits 2, one line each;
    anything else propagates."""
    import errno

    from agents.common.cli_args import run_with_one_line_errors

    def raising(exc: Exception):
        def run() -> int:
            raise exc

        return run

    assert run_with_one_line_errors("cmd", lambda: 0) == 0
    full = OSError(errno.ENOSPC, "No space left on device", "out/table.csv")
    assert run_with_one_line_errors("cmd", raising(full)) == 1
    err = capsys.readouterr().err
    assert err.startswith("cmd: a write failed: ") and "out/table.csv" in err
    assert err.count("\n") == 1
    for exc in (FileNotFoundError(errno.ENOENT, "No such file or directory", "in.csv"),
                IsADirectoryError(errno.EISDIR, "Is a directory", "docs"),
                NotADirectoryError(errno.ENOTDIR, "Not a directory", "f/x")):  # fmt: skip
        assert run_with_one_line_errors("cmd", raising(exc)) == 2
        assert capsys.readouterr().err == f"cmd: {exc.filename}: {exc.strerror}\n"
    assert run_with_one_line_errors("cmd", raising(ValueError("--csv: empty"))) == 2
    assert capsys.readouterr().err == "cmd: --csv: empty\n"
    with pytest.raises(PermissionError):  # not a path given wrong: the system's, with its trace
        run_with_one_line_errors("cmd", raising(PermissionError(errno.EACCES, "denied", "x")))
    with pytest.raises(KeyError):
        run_with_one_line_errors("cmd", raising(KeyError("bug")), (ValueError,))


def test_csv_rows_are_read_and_appended_by_key(tmp_path: Path) -> None:
    from agents.common.outputs import append_rows, read_rows

    path = tmp_path / "sub" / "rows.csv"
    assert read_rows(path) == []
    fields = ("name", "value")
    append_rows(path, [{"name": "a", "value": 1}, {"name": "b", "value": None}], fields,
                lambda r: r["name"])  # fmt: skip
    append_rows(path, [{"name": "a", "value": 3}], fields, lambda r: r["name"])
    assert read_rows(path) == [{"name": "b", "value": ""}, {"name": "a", "value": "3"}]
