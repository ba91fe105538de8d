"""Run files and trajectories are H5MD 1.1, read here with pyh5md (an independent reader);
files written before H5MD (format version 1, kept in tests/data) still load."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pyh5md
import pytest

from agents.sweeps.metrics import METRIC_UNITS
from agents.sweeps.run import RUN_FORMAT_VERSION, RunSpec, execute, load_run, validate_run_file
from dem_core.storage.h5md import AUTHOR_ENV, missing_units
from dem_core.storage.trajectory import TRAJECTORY_VERSION, TrajectoryWriter, read_trajectory

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="module")
def run_file(tmp_path_factory, quick_protocol_overrides) -> tuple[Path, RunSpec]:
    spec = RunSpec(packing_fraction=0.807, omega=125.0, F0=0.8, time_cap=0.004,
                   packing_protocol=quick_protocol_overrides)  # fmt: skip
    path = tmp_path_factory.mktemp("h5md") / spec.filename
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(AUTHOR_ENV, "A. Tester")
        execute(spec, path)
    return path, spec


def _header(f: pyh5md.File) -> None:
    assert list(f["h5md"].attrs["version"]) == [1, 1]
    assert f["h5md/creator"].attrs["name"] == "undulate" and f["h5md/creator"].attrs["version"]
    assert f["h5md/modules/units"].attrs["system"] == "SI"
    assert missing_units(f) == [], "float datasets without a unit"


def _box(group: h5py.Group, edges: tuple[float, float]) -> None:
    assert group["box"].attrs["dimension"] == 2
    assert [b.decode() for b in group["box"].attrs["boundary"]] == ["none", "none"]
    edge = pyh5md.element(group["box"], "edges")
    assert np.allclose(edge.value[()], edges) and edge.value.attrs["unit"] == "m"


def test_a_run_file_reads_with_pyh5md(run_file) -> None:
    path, spec = run_file
    run = load_run(path)
    with pyh5md.File(path, "r") as f:  # asserts /h5md/author and /h5md/creator exist
        _header(f)
        assert f["h5md/author"].attrs["name"] == "A. Tester"
        intruder = f.particles_group("intruder")
        _box(intruder, (0.12, 0.08))
        pos = pyh5md.element(intruder, "position")
        assert pos.element_type == "TimeElement" and pos.value.attrs["unit"] == "m"
        assert pos.time.attrs["unit"] == "s" and pos.value.shape == (pos.step.shape[0], 1, 2)
        assert np.array_equal(pos.value[:, 0, 0], run["intruder"]["x"])
        assert np.array_equal(pos.time[()], run["intruder"]["time"])
        units = {n: pyh5md.element(intruder, n).value.attrs["unit"]
                 for n in ("velocity", "force", "drive_force", "contact_force")}  # fmt: skip
        assert units == {"velocity": "m s-1", "force": "N", "drive_force": "N",
                         "contact_force": "N"}  # fmt: skip
        vx = pyh5md.element(intruder, "velocity").value[:, 0, 0]
        assert np.array_equal(vx, run["intruder"]["vx"])
        everyone = f.particles_group("all")
        final = pyh5md.element(everyone, "position")
        assert final.value.shape == (1, run["attrs"]["n_bodies"], 2)
        assert final.step[()].tolist() == [run["attrs"]["steps"]]
        assert pyh5md.element(everyone, "radius").value.attrs["unit"] == "m"
        near = f["observables/intruder"]
        phi = pyh5md.element(near, "local_packing_fraction")
        assert phi.value.attrs["unit"] == "1" and np.all(phi.value[()] > 0.5)
        assert pyh5md.element(near, "contact_force_sectors").value.shape[1] == 16
        metrics = f["observables/metrics"]
        for name in metrics:
            assert name in METRIC_UNITS, f"metric {name!r} has no unit in agents.sweeps.metrics"
            element = pyh5md.element(metrics, name)
            assert element.element_type == "FixedElement"
            assert element.value.attrs.get("unit") == METRIC_UNITS[name]
        assert metrics["mean_velocity"][()] == run["metrics"]["mean_velocity"]
        assert f["observables/energy/drive_work"].attrs["unit"] == "J"
        # the project's own attributes stay on the root
        a = f.attrs
        assert a["format_version"] == RUN_FORMAT_VERSION == 2 and a["basal_rule"] == "coulomb"
        assert a["code_version"] and a["reduced_domain"] and a["run_key"] == spec.key


def test_a_trajectory_reads_with_pyh5md(make_packing, tmp_path) -> None:
    sim = make_packing(0.807, 0, "quick")
    sim.set_drive(F0=0.8, omega=125.0, phase=0.0)
    path = tmp_path / "traj.h5"
    with TrajectoryWriter(path, sim, intruder_every=100, frames_every=500) as tw:
        tw.run(sim, 1000)
    t = read_trajectory(path)
    with pyh5md.File(path, "r") as f:
        _header(f)
        intruder = f.particles_group("intruder")
        _box(intruder, (0.12, 0.08))
        pos = pyh5md.element(intruder, "position")
        assert pos.value.shape == (11, 1, 2) and pos.step[()].tolist() == list(range(0, 1001, 100))
        assert np.array_equal(pos.value[:, 0, 1], t["y"])
        assert pyh5md.element(intruder, "omega").value.attrs["unit"] == "rad s-1"
        frames = pyh5md.element(f.particles_group("all"), "position")
        assert frames.value.shape == (3, sim.system.n, 2) and frames.value.attrs["unit"] == "m"
        assert np.array_equal(frames.value[:, :, 0], t["frame_x"])
        ledger = pyh5md.element(f["observables/energy"], "ledger")
        assert ledger.value.attrs["unit"] == "J" and ledger.value.shape == (11, 5)
        assert f.attrs["format_version"] == TRAJECTORY_VERSION == 2


def test_files_of_format_version_1_still_load() -> None:
    run = load_run(DATA / "run_format1.h5")
    assert run["attrs"]["format_version"] == 1
    assert validate_run_file(DATA / "run_format1.h5") is not None  # its content hash checks out
    assert run["intruder"]["x"].shape == run["intruder"]["time"].shape == (11,)
    assert run["final"]["x"].shape == (run["attrs"]["n_bodies"],)
    assert np.isfinite(run["metrics"]["mean_velocity"]) and run["energy"]["drive_work"] > 0
    t = read_trajectory(DATA / "trajectory_format1.h5")
    assert t["step"].tolist() == list(range(0, 2001, 250))
    assert t["frame_x"].shape == (3, t["radius"].size) and t["attrs"]["note"] == "v1 fixture"
