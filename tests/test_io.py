"""HDF5 snapshots and trajectories (dem_core.storage.snapshot and .trajectory): exact restart,
round trips, atomic writes."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import h5py
import numpy as np
import pytest

import dem_core
from dem_core.configuration.config import load_config
from dem_core.configuration.system import Bodies, ContactTable, System
from dem_core.engine.builders import two_disks
from dem_core.engine.simulation import Simulation, State
from dem_core.storage.snapshot import (
    SNAPSHOT_FORMAT,
    SNAPSHOT_VERSION,
    SnapshotError,
    load_snapshot,
    read_snapshot,
    save_snapshot,
)
from dem_core.storage.trajectory import LEDGER_COLUMNS, TrajectoryWriter, read_trajectory
from dem_core.support.files import write_hdf5_atomic as write_atomic

COMPARED = ("x", "y", "vx", "vy", "omega", "ledger")


@pytest.fixture(scope="module")
def driven(make_packing) -> Simulation:
    """A small dense packing (494 bodies, phi = 0.807) with the drive on, at step 0."""
    sim = make_packing(0.807, 11, "quick")
    sim.set_drive(F0=1.5, omega=125.0, phase=0.0)
    return sim


def live(state: State, name: str) -> np.ndarray:
    """A state array, restricted to the live part for the neighbour-list arrays."""
    a = getattr(state, name)
    return a[: state.n_pairs] if name in ("nbr_j", "nbr_xi") else a


def assert_same_state(a: State, b: State) -> None:
    for f in dataclasses.fields(State):
        va, vb = live(a, f.name), live(b, f.name)
        if isinstance(va, np.ndarray):
            assert va.dtype == vb.dtype, f.name
            assert np.array_equal(va, vb), f.name
        else:
            assert va == vb, f.name


def assert_same_system(a: System, b: System) -> None:
    for f in dataclasses.fields(System):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, (Bodies, ContactTable)):
            for g in dataclasses.fields(va):
                xa, xb = getattr(va, g.name), getattr(vb, g.name)
                assert xa.dtype == xb.dtype and np.array_equal(xa, xb), (f.name, g.name)
        else:
            assert va == vb and type(va) is type(vb), f.name


def temp_files(directory: Path) -> list[Path]:
    return [p for p in directory.iterdir() if ".tmp-" in p.name]


# ------------------------------------------------------------------------------ restart
def test_restart_is_bitwise(driven: Simulation, tmp_path: Path) -> None:
    a = driven.copy()
    a.run(3000)
    b = driven.copy()
    b.run(1500)
    path = tmp_path / "restart.h5"
    save_snapshot(b, path)
    c = load_snapshot(path)
    assert_same_state(b.state, c.state)
    x_ref = c.state.x_ref.copy()
    rebuilds = c.stats().neighbour_rebuilds
    c.run(1500)
    # The restored neighbour list was used and then rebuilt after the restart point.
    assert not np.array_equal(x_ref, c.state.x_ref)
    assert c.stats().neighbour_rebuilds > rebuilds
    assert c.state.step == a.state.step == 3000
    for name in COMPARED:
        assert np.array_equal(getattr(a.state, name), getattr(c.state, name)), name
    assert_same_state(a.state, c.state)
    assert c.stats() == a.stats()


def test_restart_with_a_pending_rebuild(driven: Simulation, tmp_path: Path) -> None:
    """Saved just after a step that flagged a rebuild: the flag (counters[1]) must survive."""
    a = driven.copy()
    a.run(3000)
    b = driven.copy()
    b.run(1500)
    while b.state.counters[1] == 0:
        b.run(1)
        assert b.state.step < 3000, "no rebuild flagged between steps 1500 and 3000"
    split = b.state.step
    path = tmp_path / "pending.h5"
    save_snapshot(b, path)
    c = load_snapshot(path)
    assert c.state.counters[1] == 1 and c.state.step == split
    c.run(3000 - split)
    for name in COMPARED:
        assert np.array_equal(getattr(a.state, name), getattr(c.state, name)), name
    assert_same_state(a.state, c.state)


# ------------------------------------------------------------------------------ round trip
def test_snapshot_round_trip_of_every_field(driven: Simulation, tmp_path: Path) -> None:
    sim = driven.copy()
    sim.run(700)
    sim.set_external_force(5, 1e-3, -2e-3)
    sim.state.initial_mechanical = 1.2345e-3  # not what the constructor would compute
    sim.system.metadata["note"] = {"nested": [1, 2.5, "x"]}
    path = tmp_path / "snap.h5"
    save_snapshot(sim, path, attrs={"run": "abc", "phi": 0.807, "extra": {"k": 1}})
    loaded, attrs = read_snapshot(path)
    assert_same_state(sim.state, loaded.state)
    assert_same_system(sim.system, loaded.system)
    assert loaded.state.nbr_j.shape == sim.state.nbr_j.shape  # capacity kept too
    assert loaded.state.initial_mechanical == 1.2345e-3
    assert loaded.energy().as_dict() == sim.energy().as_dict()
    assert attrs["format"] == SNAPSHOT_FORMAT and attrs["format_version"] == SNAPSHOT_VERSION
    assert attrs["code_version"] == dem_core.code_version() and "created" in attrs
    assert (attrs["run"], attrs["phi"], attrs["extra"]) == ("abc", 0.807, '{"k":1}')
    assert attrs["step"] == 700 and attrs["n_bodies"] == sim.system.n


def test_round_trip_without_box_or_target(tmp_path: Path) -> None:
    sim = two_disks("small", separation=0.0039, velocity_1=(0.01, 0.0))
    assert sim.system.box is None and sim.system.intruder == -1
    sim.system.target_x = None
    sim.run(10)
    save_snapshot(sim, tmp_path / "two.h5")
    loaded = load_snapshot(tmp_path / "two.h5")
    assert_same_system(sim.system, loaded.system)
    assert_same_state(sim.state, loaded.state)
    sim.run(50)
    loaded.run(50)
    assert_same_state(sim.state, loaded.state)


def test_reserved_attrs_are_refused(driven: Simulation, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="reserved"):
        save_snapshot(driven, tmp_path / "x.h5", attrs={"format": "mine"})
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------------------ atomic writes
def test_interrupted_write_keeps_the_old_file(tmp_path: Path) -> None:
    path = tmp_path / "data.h5"
    write_atomic(path, lambda f: f.create_dataset("v", data=np.arange(10)))
    before = path.read_bytes()

    def half_then_fail(f: h5py.File) -> None:
        f.create_dataset("v", data=np.arange(1000))
        f.flush()
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        write_atomic(path, half_then_fail)
    assert path.read_bytes() == before
    assert temp_files(tmp_path) == []

    def interrupted(f: h5py.File) -> None:
        f.create_dataset("v", data=np.arange(5))
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_atomic(path, interrupted)
    assert path.read_bytes() == before
    assert temp_files(tmp_path) == []
    with h5py.File(path) as f:
        assert np.array_equal(f["v"][()], np.arange(10))
    # A first write that fails leaves nothing behind.
    with pytest.raises(RuntimeError):
        write_atomic(tmp_path / "new.h5", half_then_fail)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.h5"]


def test_snapshot_write_failure_keeps_the_old_snapshot(
    driven: Simulation, tmp_path: Path, monkeypatch
) -> None:
    path = tmp_path / "snap.h5"
    save_snapshot(driven, path)
    before = path.read_bytes()
    import dem_core.storage.snapshot as snapshot_mod

    def boom(group, arrays):
        raise OSError("no space left on device")

    monkeypatch.setattr(snapshot_mod, "write_arrays", boom)
    with pytest.raises(OSError, match="no space"):
        save_snapshot(driven, path)
    assert path.read_bytes() == before and temp_files(tmp_path) == []


# ------------------------------------------------------------------------------ validation
@pytest.fixture
def saved(driven: Simulation, tmp_path: Path) -> Path:
    path = tmp_path / "snap.h5"
    save_snapshot(driven, path)
    return path


def test_truncated_file_raises(saved: Path) -> None:
    data = saved.read_bytes()
    saved.write_bytes(data[: len(data) // 2])
    with pytest.raises(SnapshotError) as info:
        load_snapshot(saved)
    assert info.value.path == str(saved) and "unreadable" in info.value.reason


def test_overwritten_data_raises(saved: Path) -> None:
    with h5py.File(saved) as f:
        offset = f["state/x"].id.get_offset() + 1000
    with open(saved, "r+b") as fh:
        fh.seek(offset)
        fh.write(b"\x7f" * 16)
    with pytest.raises(SnapshotError, match="checksum"):
        load_snapshot(saved)


def test_no_damage_goes_unnoticed(driven: Simulation, saved: Path) -> None:
    """Overwrite 16 bytes at offsets across the whole file: each load raises or is unchanged."""
    data = saved.read_bytes()
    detected = 0
    for offset in range(0, len(data) - 16, 1537):
        damaged = bytearray(data)
        damaged[offset : offset + 16] = b"\xa5" * 16
        saved.write_bytes(bytes(damaged))
        try:
            sim = load_snapshot(saved)
        except SnapshotError:
            detected += 1
            continue
        assert_same_state(driven.state, sim.state)  # the bytes hit padding or a free-form attr
        assert_same_system(driven.system, sim.system)
    assert detected > 0


def test_wrong_format_and_missing_parts(saved: Path, tmp_path: Path) -> None:
    with pytest.raises(SnapshotError, match="no such file"):
        load_snapshot(tmp_path / "absent.h5")
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(SnapshotError, match="format"):
        load_snapshot(other)
    with h5py.File(saved, "r+") as f:
        f.attrs["format_version"] = SNAPSHOT_VERSION + 1
    with pytest.raises(SnapshotError, match="version"):
        load_snapshot(saved)
    with h5py.File(saved, "r+") as f:
        f.attrs["format_version"] = SNAPSHOT_VERSION
        del f["state/nbr_xi"]
    with pytest.raises(SnapshotError, match="nbr_xi"):
        load_snapshot(saved)


# ------------------------------------------------------------------------------ trajectories
def test_trajectory_samples_and_frames(driven: Simulation, tmp_path: Path) -> None:
    cfg = load_config("small")
    sim = driven.copy()
    path = tmp_path / "traj.h5"
    with TrajectoryWriter(
        path, sim, intruder_every=100, frames_every=500, attrs={"policy": "sinusoid"}, config=cfg
    ) as tw:
        tw.run(sim, 1250)
        sim.run(30)
        tw.record(sim)  # manual sample off the grid (step 1280), no frame
        tw.run(sim, 720)
    assert sim.state.step == 2000

    # Reference: the same run without a writer, sampled by hand.
    ref = driven.copy()
    expected: dict[str, list] = {k: [] for k in ("step", "x", "vx", "omega", "fy", "ledger")}
    frames: list[np.ndarray] = []
    steps = [*range(0, 1201, 100), 1280, *range(1300, 2001, 100)]
    for step in steps:
        ref.run(step - ref.state.step)
        i = ref.system.intruder
        expected["step"].append(step)
        expected["x"].append(ref.state.x[i])
        expected["vx"].append(ref.state.vx[i])
        expected["omega"].append(ref.state.omega[i])
        expected["fy"].append(ref.drive_force()[1])
        expected["ledger"].append(ref.state.ledger.copy())
        if step % 500 == 0:
            frames.append(ref.state.y.copy())
    assert_same_state(ref.state, sim.state)  # recording did not perturb the run

    t = read_trajectory(path)
    assert t["step"].tolist() == steps
    assert np.array_equal(t["time"], np.asarray(steps) * sim.system.dt)
    for key in ("x", "vx", "omega", "fy"):
        assert np.array_equal(t[key], np.asarray(expected[key])), key
    assert np.array_equal(t["ledger"], np.asarray(expected["ledger"]))
    assert t["ledger_columns"] == LEDGER_COLUMNS and t["mechanical"].shape == (len(steps), 4)
    assert t["frame_step"].tolist() == [0, 500, 1000, 1500, 2000]
    assert t["frame_x"].shape == (5, sim.system.n)
    assert np.array_equal(t["frame_y"], np.asarray(frames))
    assert np.array_equal(t["radius"], sim.system.bodies.radius)
    a = t["attrs"]
    assert a["policy"] == "sinusoid" and a["code_version"] == dem_core.code_version()
    assert load_config(a["config"]) == cfg  # the config travels as JSON and loads back
    assert a["intruder_every"] == 100 and a["frames_every"] == 500 and a["final_step"] == 2000
    with h5py.File(path) as f:
        assert f["particles/all/position/value"].shape == (5, sim.system.n, 2)
        intruder = f["particles/intruder"]  # one sampling: the elements share step and time
        assert intruder["velocity/step"] == intruder["position/step"]
        assert f["observables/energy/ledger/time"] == intruder["position/time"]
        assert intruder["position/value"].shape == (len(steps), 1, 2)
        assert f["particles/all/position/value"].compression == "gzip"
    assert temp_files(tmp_path) == []


def test_trajectory_exception_keeps_the_previous_file(driven: Simulation, tmp_path: Path) -> None:
    path = tmp_path / "traj.h5"
    sim = driven.copy()
    with TrajectoryWriter(path, sim, intruder_every=50) as tw:
        tw.run(sim, 100)
    before = path.read_bytes()
    with pytest.raises(RuntimeError, match="policy crashed"):
        with TrajectoryWriter(path, sim, intruder_every=50, frames_every=50) as tw:
            tw.run(sim, 200)
            assert temp_files(tmp_path)  # writing goes to a temporary file
            raise RuntimeError("policy crashed")
    assert path.read_bytes() == before
    assert temp_files(tmp_path) == []
    assert read_trajectory(path)["step"].tolist() == [0, 50, 100]


def test_trajectory_without_energies_or_initial_sample(driven: Simulation, tmp_path: Path) -> None:
    sim = driven.copy()
    sim.run(10)
    path = tmp_path / "t.h5"
    with TrajectoryWriter(path, sim, intruder_every=7, energies=False, record_initial=False) as tw:
        tw.run(sim, 30)
    t = read_trajectory(path)
    assert t["step"].tolist() == [14, 21, 28, 35]
    assert "mechanical" not in t and "frame_x" not in t
    assert os.path.getsize(path) > 0
