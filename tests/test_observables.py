"""Near-intruder observables (dem_core.measurement.observables) against the integrator and
independent geometry: force sums equal advance's, areas exact, contacts and sectors as defined."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from dem_core.configuration.system import GRAIN
from dem_core.engine.builders import disk_against_wall
from dem_core.engine.simulation import Simulation
from dem_core.measurement.observables import (
    WALL_X_HI,
    body_forces,
    circle_box_area,
    circle_overlap_area,
    contact_force_sectors,
    contact_forces,
    coordination_number,
    grain_contacts_within,
    intruder_contact_force,
    local_packing_fraction,
)
from dem_core.preparation.cache import cached_packing

D_INT = 0.016


@pytest.fixture(scope="module")
def driven() -> Simulation:
    """The small preset's packing 0 after 0.01 s of the paper's forcing (contacts with history)."""
    sim = cached_packing("small", 0.80, 0).copy()
    sim.set_drive(F0=0.8, omega=100.0, phase=0.0)
    sim.run(3125)
    return sim


def _snapshot(sim: Simulation) -> dict[str, np.ndarray]:
    st = sim.state
    names = ("x", "y", "vx", "vy", "omega", "wall_xi", "counters", "nbr_start", "nbr_j",
             "nbr_xi", "x_ref", "y_ref", "ledger")  # fmt: skip
    return {n: getattr(st, n).copy() for n in names}


def _assert_sums_match(sim: Simulation) -> None:
    probe = sim.copy()
    forces = contact_forces(probe)
    sim.run(1)
    fx, fy = body_forces(forces, sim.system.n)
    last = sim.last_contact_forces()
    scale = np.abs(last[0]).max()
    np.testing.assert_allclose(fx, last[0], rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(fy, last[1], rtol=0, atol=1e-12 * scale)


def test_force_sums_equal_advance(driven: Simulation) -> None:
    sim = driven.copy()
    assert sim.state.counters[1] == 0
    _assert_sums_match(sim)


def test_force_sums_equal_advance_on_a_stale_list(driven: Simulation) -> None:
    """When advance would rebuild the list first, contact_forces rebuilds a private copy."""
    sim = driven.copy()
    for _ in range(20_000):
        if sim.state.counters[1]:
            break
        sim.run(1)
    assert sim.state.counters[1] == 1, "no rebuild was requested"
    before = _snapshot(sim)
    contact_forces(sim)
    for name, value in before.items():
        np.testing.assert_array_equal(getattr(sim.state, name), value, err_msg=name)
    _assert_sums_match(sim)


def test_contact_forces_leave_the_state_alone(driven: Simulation) -> None:
    sim = driven.copy()
    before = _snapshot(sim)
    f = contact_forces(sim)
    assert len(f) > sim.system.n  # a dense packing
    for name, value in before.items():
        np.testing.assert_array_equal(getattr(sim.state, name), value, err_msg=name)
    pair = f.j >= 0
    assert np.all(f.i[pair] < f.j[pair]) and np.all(f.overlap > 0)
    # contact point on the line of centres, r_i - delta/2 from i
    i, j = f.i[pair], f.j[pair]
    st, r = sim.state, sim.system.bodies.radius
    d_i = np.hypot(f.px[pair] - st.x[i], f.py[pair] - st.y[i])
    d_j = np.hypot(f.px[pair] - st.x[j], f.py[pair] - st.y[j])
    np.testing.assert_allclose(d_i, r[i] - 0.5 * f.overlap[pair], rtol=1e-9)
    np.testing.assert_allclose(d_j, r[j] - 0.5 * f.overlap[pair], rtol=1e-9)
    np.testing.assert_allclose(np.hypot(f.fx, f.fy), np.hypot(f.fn, f.ft), rtol=1e-12)


def test_wall_contact_codes() -> None:
    sim = disk_against_wall("small", overlap=1e-5)
    f = contact_forces(sim)
    assert f.j.tolist() == [WALL_X_HI]
    assert f.fx[0] < 0 and f.fn[0] > 0  # pushed back into the box
    assert f.px[0] == pytest.approx(sim.system.box[1] + 0.5e-5)  # mid-overlap


def test_intruder_contact_force(driven: Simulation) -> None:
    f = contact_forces(driven)
    fx, fy = body_forces(f, driven.system.n)
    k = driven.system.intruder
    assert intruder_contact_force(driven) == pytest.approx((fx[k], fy[k]), rel=1e-12, abs=1e-15)
    assert intruder_contact_force(driven, forces=f) == intruder_contact_force(driven)


def _grid_fraction(inside, x0, x1, y0, y1, n=1500) -> float:
    xs = np.linspace(x0, x1, n, endpoint=False) + 0.5 * (x1 - x0) / n
    ys = np.linspace(y0, y1, n, endpoint=False) + 0.5 * (y1 - y0) / n
    gx, gy = np.meshgrid(xs, ys)
    return float(inside(gx, gy).mean() * (x1 - x0) * (y1 - y0))


def test_circle_areas_are_exact() -> None:
    assert circle_overlap_area(3.0, 1.0, 1.0) == 0.0
    assert circle_overlap_area(0.1, 1.0, 0.2) == pytest.approx(math.pi * 0.04)
    lens = _grid_fraction(lambda x, y: (x**2 + y**2 < 1) & ((x - 1.2) ** 2 + y**2 < 0.49),
                          0.5, 1.0, -0.7, 0.7)  # fmt: skip
    assert circle_overlap_area(1.2, 1.0, 0.7) == pytest.approx(lens, rel=2e-3)
    for box in [(-2, 2, -2, 2), (0, 2, 0, 2), (-0.5, 2, -2, 0.3), (-0.9, 0.4, -0.2, 0.95)]:
        grid = _grid_fraction(lambda x, y: x**2 + y**2 < 1, *box)
        assert circle_box_area(0.0, 0.0, 1.0, *box) == pytest.approx(grid, rel=2e-3), box
    assert circle_box_area(0.0, 0.0, 1.0, -2, 2, -2, 2) == pytest.approx(math.pi)


def test_local_packing_fraction(driven: Simulation) -> None:
    st, r = driven.state, driven.system.bodies.radius
    lx = driven.system.box[1] - driven.system.box[0]
    ly = driven.system.box[3] - driven.system.box[2]
    whole = local_packing_fraction(driven, (0.0, 0.0), 1.0, clip_to_box=True)
    assert whole == pytest.approx(np.sum(np.pi * r**2) / (lx * ly), rel=1e-12)
    c = (st.x[0], st.y[0])
    R = 2.5 * D_INT
    phi = local_packing_fraction(driven, c, R)
    clipped = local_packing_fraction(driven, c, R, clip_to_box=True)
    assert 0.5 < phi <= clipped < 0.95
    # independent: pixel coverage of the circle
    n = 1200
    xs = np.linspace(c[0] - R, c[0] + R, n)
    gx, gy = np.meshgrid(xs, np.linspace(c[1] - R, c[1] + R, n))
    in_circle = (gx - c[0]) ** 2 + (gy - c[1]) ** 2 < R * R
    tree = cKDTree(np.column_stack([st.x, st.y]))
    pts = np.column_stack([gx[in_circle], gy[in_circle]])
    dist, idx = tree.query(pts, k=4)
    covered = np.any(dist < r[idx], axis=1)
    assert covered.sum() / in_circle.sum() == pytest.approx(phi, abs=0.01)
    without = local_packing_fraction(driven, c, R, include_intruder=False)
    assert without == pytest.approx(phi - 1.0 / 25.0, rel=1e-9)  # the intruder lies inside


def _overlapping_pairs(sim: Simulation) -> np.ndarray:
    st, r = sim.state, sim.system.bodies.radius
    pairs = cKDTree(np.column_stack([st.x, st.y])).query_pairs(2 * r.max(), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    touching = np.hypot(st.x[i] - st.x[j], st.y[i] - st.y[j]) < r[i] + r[j]
    return pairs[touching]


def test_coordination_number(driven: Simulation) -> None:
    st, kind = driven.state, driven.system.bodies.kind
    pairs = _overlapping_pairs(driven)
    counts = np.bincount(pairs.ravel(), minlength=driven.system.n)
    c = (st.x[0], st.y[0])
    R = 2 * D_INT
    members = (kind == GRAIN) & (np.hypot(st.x - c[0], st.y - c[1]) <= R)
    expected = counts[members].mean()
    assert coordination_number(driven, c, R) == pytest.approx(expected, rel=1e-12)
    assert 1.0 < expected < 6.0
    assert coordination_number(driven, (10.0, 10.0), 1e-3) == 0.0


def test_grain_contacts_and_sectors(driven: Simulation) -> None:
    st, r, kind = driven.state, driven.system.bodies.radius, driven.system.bodies.kind
    pairs = _overlapping_pairs(driven)
    pairs = pairs[(kind[pairs[:, 0]] == GRAIN) & (kind[pairs[:, 1]] == GRAIN)]
    i, j = pairs[:, 0], pairs[:, 1]
    d = np.hypot(st.x[i] - st.x[j], st.y[i] - st.y[j])
    delta = r[i] + r[j] - d
    t = (r[i] - 0.5 * delta) / d
    px = st.x[i] + t * (st.x[j] - st.x[i])
    py = st.y[i] + t * (st.y[j] - st.y[i])
    c = (st.x[0], st.y[0])
    R = 2.5 * D_INT
    within = np.hypot(px - c[0], py - c[1]) <= R
    assert grain_contacts_within(driven, c, R) == int(within.sum())

    f = contact_forces(driven)
    sectors = contact_force_sectors(driven, c, R, forces=f)
    assert sectors.shape == (16,) and np.all(sectors >= 0)
    gg = (f.j >= 0) & (kind[f.i] == GRAIN) & (kind[np.maximum(f.j, 0)] == GRAIN)
    inside = gg & (np.hypot(f.px - c[0], f.py - c[1]) <= R)
    assert sectors.sum() == pytest.approx(f.magnitude[inside].sum(), rel=1e-12)
    # sector k is centred on the angle k 2 pi / n, counter-clockwise from +x
    for n_sectors in (8, 16):
        angle = np.arctan2(f.py[inside] - c[1], f.px[inside] - c[0])
        k = np.floor((angle + np.pi / n_sectors) / (2 * np.pi / n_sectors)).astype(int) % n_sectors
        expected = np.bincount(k, weights=f.magnitude[inside], minlength=n_sectors)
        got = contact_force_sectors(driven, c, R, n_sectors)
        np.testing.assert_allclose(got, expected, rtol=1e-12)


def test_sector_orientation() -> None:
    """A single grain-grain contact straight above the centre lands in sector n/4."""
    from dem_core.engine.builders import two_disks

    sim = two_disks("small", separation=0.0039)  # overlapping along x at the origin
    f = contact_forces(sim)
    assert len(f) == 1
    s = contact_force_sectors(sim, (0.0, -0.001), 0.01, 8, forces=f)
    assert np.flatnonzero(s).tolist() == [2] and s[2] == pytest.approx(f.magnitude[0])
    s = contact_force_sectors(sim, (-0.001, 0.0), 0.01, 8, forces=f)
    assert np.flatnonzero(s).tolist() == [0]
    s = contact_force_sectors(sim, (0.0, 0.001), 0.01, 8, forces=f)
    assert np.flatnonzero(s).tolist() == [6]


def test_bad_arguments(driven: Simulation) -> None:
    with pytest.raises(ValueError, match="radius"):
        local_packing_fraction(driven, (0.0, 0.0), -1.0)
    with pytest.raises(ValueError, match="center"):
        coordination_number(driven, (math.nan, 0.0), 0.01)
    with pytest.raises(ValueError, match="n_sectors"):
        contact_force_sectors(driven, (0.0, 0.0), 0.01, 0)
