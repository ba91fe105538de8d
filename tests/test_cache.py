"""The packing cache (dem_core.preparation.cache) and the quality of prepared packings
(model.md §10)."""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import dem_core.preparation.cache as cache
from dem_core.configuration.config import load_config
from dem_core.engine.builders import two_disks
from dem_core.engine.simulation import Simulation, State
from dem_core.preparation.cache import (
    PACKING_ALGORITHM_VERSION,
    cache_path,
    cached_packing,
    default_cache_dir,
    packing_key,
    packing_quality,
)
from dem_core.preparation.packing import PackingProtocol
from dem_core.storage.snapshot import snapshot_attrs


@pytest.fixture
def builds(monkeypatch) -> list[tuple]:
    """Every call the cache makes to prepare_packing, recorded."""
    calls: list[tuple] = []
    real = cache.prepare_packing

    def counting(cfg, phi, seed, protocol, **kw):
        calls.append((phi, seed))
        return real(cfg, phi, seed, protocol, **kw)

    monkeypatch.setattr(cache, "prepare_packing", counting)
    return calls


def assert_same(a: Simulation, b: Simulation) -> None:
    for f in dataclasses.fields(State):
        va, vb = getattr(a.state, f.name), getattr(b.state, f.name)
        if f.name in ("nbr_j", "nbr_xi"):
            va, vb = va[: a.state.n_pairs], vb[: b.state.n_pairs]
        assert np.array_equal(va, vb), f.name
    assert np.array_equal(a.system.bodies.radius, b.system.bodies.radius)
    assert np.array_equal(a.system.bodies.fixed, b.system.bodies.fixed)


def test_second_request_is_a_hit(quick_protocol, tmp_path: Path, builds: list) -> None:
    t0 = time.perf_counter()
    first = cached_packing("small", 0.807, seed=4, protocol=quick_protocol, cache_dir=tmp_path)
    build_time = time.perf_counter() - t0
    path = cache_path("small", 0.807, 4, quick_protocol, tmp_path)
    assert path.is_file() and builds == [(0.807, 4)]
    key = packing_key("small", 0.807, 4, quick_protocol)
    assert path.name == f"small-phi0.807-seed4-{key[:16]}.h5"
    t0 = time.perf_counter()
    second = cached_packing("small", 0.807, seed=4, protocol=quick_protocol, cache_dir=tmp_path)
    hit_time = time.perf_counter() - t0
    assert builds == [(0.807, 4)]  # no rebuild: the behaviour under test
    # a hit only reads a file: far cheaper than a build even on a loaded machine (no absolute bound)
    assert hit_time < build_time / 3, (hit_time, build_time)
    assert_same(first, second)
    attrs = snapshot_attrs(path)
    assert attrs["packing_key"] == key
    assert attrs["packing_algorithm_version"] == PACKING_ALGORITHM_VERSION
    assert attrs["preparation_wall_time_s"] > 0
    quality = json.loads(attrs["quality"])
    assert quality["counts"] == {"small": 301, "large": 192, "unmatched": 0}
    # The cached packing runs exactly like the freshly prepared one.
    for sim in (first, second):
        sim.set_drive(F0=1.5, omega=125.0, phase=0.0)
        sim.run(500)
    assert_same(first, second)


def test_other_seed_or_phi_is_a_miss(quick_protocol, tmp_path: Path, builds: list) -> None:
    cached_packing("small", 0.807, seed=1, protocol=quick_protocol, cache_dir=tmp_path)
    cached_packing("small", 0.807, seed=2, protocol=quick_protocol, cache_dir=tmp_path)
    cached_packing("small", 0.81, seed=1, protocol=quick_protocol, cache_dir=tmp_path)
    cached_packing("small", 0.807, seed=1, protocol=quick_protocol, cache_dir=tmp_path)
    assert builds == [(0.807, 1), (0.807, 2), (0.81, 1)]
    assert len(list(tmp_path.glob("*.h5"))) == 3


def test_key_covers_what_determines_the_packing(quick_protocol) -> None:
    cfg = load_config("small")
    base = packing_key(cfg, 0.807, 0, quick_protocol)
    assert base == packing_key("small", 0.807, 0, quick_protocol)  # deterministic, name or object
    changed = {
        "seed": packing_key(cfg, 0.807, 1, quick_protocol),
        "phi": packing_key(cfg, 0.81, 0, quick_protocol),
        "protocol": packing_key(
            cfg, 0.807, 0, dataclasses.replace(quick_protocol, relax_steps=3000)
        ),
        "friction": packing_key(
            load_config("small", {"contacts": {"grain_grain": {"friction": 1.0}}}), 0.807, 0,
            quick_protocol,
        ),
        "counts": packing_key(
            load_config("small", {"packings": {"0.807": {"small": 300}}}), 0.807, 0, quick_protocol
        ),
        "dt": packing_key(load_config("small", {"time_step": 3.0e-6}), 0.807, 0, quick_protocol),
    }
    assert len(set(changed.values()) | {base}) == len(changed) + 1, changed
    # What the preparation does not use does not invalidate the cache.
    same = (
        load_config("small", {"drive": {"F0": 1.5, "omega": 10.0}}),
        load_config("small", {"packing_fraction": 0.81}),
        load_config("small", {"packings": {"0.76": {"small": 281}}}),
    )
    for other in same:
        assert packing_key(other, 0.807, 0, quick_protocol) == base


def test_default_cache_dir(quick_protocol, monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv("UNDULATE_CACHE_DIR", str(tmp_path / "c"))
    assert default_cache_dir() == tmp_path / "c"
    assert cache_path("small", 0.807, 0, quick_protocol).parent == tmp_path / "c"
    monkeypatch.delenv("UNDULATE_CACHE_DIR")
    assert default_cache_dir() == Path.home() / ".cache" / "undulate" / "packings"


def _overwrite_x(path: Path) -> None:
    with h5py.File(path) as f:
        offset = f["state/x"].id.get_offset() + f["state/x"].id.get_storage_size() // 2
    with open(path, "r+b") as fh:
        fh.seek(offset)
        fh.write(b"\x5a" * 24)


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _stale_key(path: Path) -> None:
    with h5py.File(path, "r+") as f:
        f.attrs["packing_key"] = "0" * 64


def _bad_checksum(path: Path) -> None:
    with h5py.File(path, "r+") as f:
        f.attrs["checksum"] = "f" * 64


def _garbage(path: Path) -> None:
    path.write_bytes(b"not an hdf5 file at all")


@pytest.mark.parametrize(
    "damage",
    [_overwrite_x, _truncate, _stale_key, _bad_checksum, _garbage],
    ids=lambda f: f.__name__,
)
def test_bad_entry_is_detected_and_rebuilt(
    quick_protocol, tmp_path: Path, builds: list, caplog, damage
) -> None:
    good = cached_packing("small", 0.807, seed=6, protocol=quick_protocol, cache_dir=tmp_path)
    path = cache_path("small", 0.807, 6, quick_protocol, tmp_path)
    damage(path)
    with caplog.at_level(logging.WARNING, logger="dem_core.preparation.cache"):
        again = cached_packing("small", 0.807, seed=6, protocol=quick_protocol, cache_dir=tmp_path)
    assert len(builds) == 2  # rebuilt, not used
    assert any("bad entry" in r.getMessage() for r in caplog.records)
    assert_same(good, again)
    # The rebuilt entry is valid and is now a hit.
    hit = cached_packing("small", 0.807, seed=6, protocol=quick_protocol, cache_dir=tmp_path)
    assert len(builds) == 2
    assert_same(good, hit)


# ------------------------------------------------------------------------------ quality
SMALL = load_config("small")

# Max overlap bounds, as a fraction of the small diameter (4 mm), measured with the default
# PackingProtocol (seeds 0, 1, 2; see the numbers below). 1 % holds only where the packing is loose.
# From phi ~ 0.79 on, the small box is jammed: its wall layer (the box is only 30 x 20 small
# diameters) packs looser than the bulk, so the bulk must hold more than the nominal phi and takes
# the excess as elastic overlap of the soft polyurethane grains. We measured (max over seeds 0-2):
# 0.76: 0.01 %, 0.79: 1.30 %, 0.80: 1.67 %, 0.805: 2.35 %, 0.807: 1.77 %, 0.81: 1.94 %,
# 0.82: 3.09 %. These overlaps (<= 0.12 mm) are far inside the integrator's guard (40 % of the
# radius = 20 % of the diameter) and Herman's stiffness at them is within 20 % of its delta -> 0
# value, so the contact law is still in its nearly linear regime. The bounds leave ~10 % headroom
# over the worst seed; 0.82 is denser than any row of the paper's Table III.
MAX_OVERLAP_FRACTION = {0.76: 0.01, 0.79: 0.025, 0.80: 0.025, 0.805: 0.025, 0.807: 0.025,
                        0.81: 0.025, 0.82: 0.035}  # fmt: skip


@pytest.fixture(scope="module")
def default_packings(tmp_path_factory) -> dict[float, tuple[Simulation, float]]:
    """Every small-preset packing fraction, default protocol, seed 0, through the cache."""
    root = tmp_path_factory.mktemp("packings")
    out = {}
    for phi in sorted(SMALL.packings):
        t0 = time.perf_counter()
        sim = cached_packing(SMALL, phi, seed=0, cache_dir=root)
        out[phi] = (sim, time.perf_counter() - t0)
    return out


@pytest.mark.parametrize("phi", sorted(SMALL.packings))
def test_packing_quality(default_packings, phi: float) -> None:
    sim, seconds = default_packings[phi]
    q = packing_quality(sim, SMALL)
    print(
        f"phi {phi}: prepared in {seconds:.2f} s, max overlap {q['max_overlap'] * 1e3:.4f} mm "
        f"({100 * q['max_overlap_fraction']:.2f} % of d_small), max wall overlap "
        f"{q['max_wall_overlap'] * 1e6:.1f} um, KE/grain {q['kinetic_energy_per_grain']:.3g} J"
    )
    assert q["counts"] == {**SMALL.packings[phi].counts, "unmatched": 0}
    assert q["n_bodies"] == sum(SMALL.packings[phi].counts.values()) + 1
    assert q["small_diameter"] == 0.004
    assert q["max_overlap_fraction"] < MAX_OVERLAP_FRACTION[phi], q
    assert q["max_wall_overlap_fraction"] < MAX_OVERLAP_FRACTION[phi], q
    # prepare_packing zeroes every velocity at hand-over, so this holds by construction; the
    # test below checks whether the packing actually stays at rest.
    assert q["kinetic_energy_per_grain"] < PackingProtocol().kinetic_energy_per_grain
    assert q["n_outside_box"] == 0
    # The intruder is pinned at its start while the grains grow, then relaxes with them: in the
    # jammed small box the packing pushes it by up to ~0.5 mm (measured), far below the 80 mm
    # path; at phi = 0.76 (unjammed) it does not move.
    assert q["intruder_displacement"] < 1e-3
    assert q["intruder_position"] == pytest.approx(list(SMALL.intruder.start), abs=1e-3)
    if phi == 0.76:
        assert q["intruder_displacement"] < 1e-6


def test_overlaps_are_computed_independently() -> None:
    """The k-d tree finds an overlap that the simulation's neighbour list does not hold."""
    sim = two_disks("small", separation=0.0039)
    sim.state.nbr_start[:] = 0  # empty the list: the check must not rely on it
    q = packing_quality(sim)
    assert q["max_overlap"] == pytest.approx(1e-4, rel=1e-9)
    assert q["max_overlap_fraction"] == pytest.approx(0.025, rel=1e-9)
    assert q["n_overlapping_pairs"] == 1 and q["counts"] == {"small": 2, "large": 0, "unmatched": 0}


# Released without drive for 5000 steps (16 ms), a relaxed packing stays put: static basal
# friction holds every grain. The final relaxation runs with the intruder free and stops on the
# translational kinetic energy (free spinners keep their spin: there is no basal torque).


@pytest.mark.parametrize("phi", sorted(SMALL.packings))
def test_packing_stays_at_rest_when_released(default_packings, phi: float) -> None:
    sim, _ = default_packings[phi]
    q = packing_quality(sim, SMALL, settle_steps=5000)
    ke = q["kinetic_energy_per_grain_after_settle"]
    moved = q["max_displacement_after_settle"]
    print(f"phi {phi}: after 5000 free steps KE/grain {ke:.3g} J, max displacement {moved:.3g} m")
    assert q["kinetic_energy_per_grain_after_settle"] < PackingProtocol().kinetic_energy_per_grain
    assert q["max_displacement_after_settle"] < 1e-6
