"""Neighbour list: the half list holds exactly the pairs within reach, once each; history kept."""

from __future__ import annotations

import numpy as np
import pytest

from dem_core.physics.neighbors import build_half_list, carry_history, classify_large


@pytest.fixture(scope="module")
def packing(make_packing):
    sim = make_packing(0.807, 5, "settled")
    sim.set_drive(F0=1.5, omega=125.0, phase=0.0)
    sim.run(300)
    return sim


def _pairs_brute_force(x, y, r, skin):
    dx = x[:, None] - x[None, :]
    dy = y[:, None] - y[None, :]
    reach = r[:, None] + r[None, :] + skin
    i, j = np.nonzero(np.triu(dx * dx + dy * dy < reach * reach, k=1))
    return set(zip(i.tolist(), j.tolist(), strict=True))


def _build(x, y, r, skin, cap):
    is_large, r_small_max = classify_large(r)
    n = x.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    nbr_j = np.zeros(cap, dtype=np.int64)
    scratch = (np.zeros(cap, dtype=np.int64), np.zeros(cap, dtype=np.int64))
    n_pairs = build_half_list(x, y, r, is_large, skin, r_small_max, start, nbr_j, *scratch)
    return n_pairs, start, nbr_j, is_large


@pytest.mark.parametrize("skin_factor", [0.0, 0.25, 1.0])
def test_half_list_is_every_pair_within_reach_once(packing, skin_factor):
    st, r = packing.state, packing.system.bodies.radius
    skin = skin_factor * float(np.median(r))
    n_pairs, start, nbr_j, is_large = _build(st.x, st.y, r, skin, 20 * r.size)
    assert is_large.sum() == 1  # the intruder is searched directly, outside the cell grid
    rows = np.repeat(np.arange(r.size), np.diff(start))
    listed = list(zip(rows.tolist(), nbr_j[:n_pairs].tolist(), strict=True))
    assert start[-1] == n_pairs
    assert len(listed) == len(set(listed))  # no pair twice
    assert all(i < j for i, j in listed)  # half list: the partner has the larger index
    assert set(listed) == _pairs_brute_force(st.x, st.y, r, skin)
    intruder = int(np.flatnonzero(is_large)[0])
    assert any(intruder in p for p in listed)


def test_short_capacity_reports_the_pairs_needed(packing):
    st, r = packing.state, packing.system.bodies.radius
    full, *_ = _build(st.x, st.y, r, 1e-4, 20 * r.size)
    short, *_ = _build(st.x, st.y, r, 1e-4, full // 2)
    assert short == -full


def test_history_follows_the_pair_across_a_rebuild(packing):
    st, r = packing.state, packing.system.bodies.radius
    n = r.size
    n_old, old_start, old_j, _ = _build(st.x, st.y, r, 2e-4, 20 * n)
    old_xi = np.arange(1, n_old + 1, dtype=np.float64)  # a distinct spring per old pair
    x2 = st.x + 1e-4 * np.sin(np.arange(n))  # bodies moved: pairs appear and vanish
    y2 = st.y + 1e-4 * np.cos(np.arange(n))
    n_new, new_start, new_j, _ = _build(x2, y2, r, 2e-4, 20 * n)
    new_xi = np.full(new_j.shape[0], np.nan)
    carry_history(old_start, old_j, old_xi, new_start, new_j, new_xi)
    old = {}
    for i in range(n):
        for k in range(old_start[i], old_start[i + 1]):
            old[(i, int(old_j[k]))] = old_xi[k]
    kept = 0
    for i in range(n):
        for k in range(new_start[i], new_start[i + 1]):
            expected = old.get((i, int(new_j[k])), 0.0)
            assert new_xi[k] == expected
            kept += expected != 0.0
    assert 0 < kept < n_new  # some pairs survive, some are new


def test_rebuild_puts_touching_pairs_first_in_each_row(packing):
    sim = packing.copy()
    before = _pairs_brute_force(sim.state.x, sim.state.y, sim.system.bodies.radius, sim.system.skin)
    sim.build_neighbour_list()
    st, r = sim.state, sim.system.bodies.radius
    rows = np.repeat(np.arange(r.size), np.diff(st.nbr_start))
    j = st.nbr_j[: st.n_pairs]
    touching = (st.x[rows] - st.x[j]) ** 2 + (st.y[rows] - st.y[j]) ** 2 < (r[rows] + r[j]) ** 2
    assert touching.any() and not touching.all()
    for i in range(r.size):
        flags = touching[st.nbr_start[i] : st.nbr_start[i + 1]]
        assert np.all(np.diff(flags.astype(int)) <= 0), f"row {i}: {flags}"
    assert set(zip(rows.tolist(), j.tolist(), strict=True)) == before
