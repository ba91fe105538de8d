"""Strips (``Simulation.strips > 1``): threads change nothing, physics is the same.

The one kernel splits the bodies into index strips (spatial bands, packings are sorted); each
strip writes only to its own bodies and parks crossing pairs' partner shares in share slots. So a
run must be bitwise the same on 1 and 2 threads, agree with one strip (the serial run) to
round-off, close the same energy balance, and report blow-ups with the same diagnostics.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from dem_core import SimulationError
from dem_core.storage.snapshot import load_snapshot, save_snapshot


@pytest.fixture(scope="module")
def packing(make_packing):
    sim = make_packing(0.807, 3, "settled")
    sim.set_drive(F0=1.5, omega=125.0, phase=0.0)
    sim.run(500)  # driven, contacting, moving
    return sim


def _state(sim):
    # Only the live part of the neighbour list: past nbr_start[-1] the arrays are spare capacity,
    # zero in a restored snapshot but left over from earlier lists in a running simulation.
    st = sim.state
    live = st.n_pairs
    return [st.x, st.y, st.vx, st.vy, st.omega, st.held, st.nbr_start, st.nbr_j[:live],
            st.nbr_xi[:live], st.wall_xi, st.ledger]  # fmt: skip


def _run(base, strips: int, threads: int, steps: int):
    sim = base.copy()
    sim.strips = strips
    old = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        sim.run(steps)
    finally:
        numba.set_num_threads(old)
    return sim


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 threads")
@pytest.mark.parametrize("strips", [2, 8])
def test_threads_do_not_change_a_single_bit(packing, strips):
    one = _run(packing, strips, 1, 2_000)
    two = _run(packing, strips, 2, 2_000)
    assert one.stats().neighbour_rebuilds > packing.stats().neighbour_rebuilds  # lists rebuilt
    for a, b in zip(_state(one), _state(two), strict=True):
        assert np.array_equal(a, b)


def test_strips_agree_with_one_strip_to_round_off(packing):
    serial = _run(packing, 1, 1, 300)
    strips = _run(packing, 8, 2, 300)
    scale = np.abs(serial.state.vx).max()
    assert scale > 1e-4  # the bodies really move
    assert np.abs(strips.state.x - serial.state.x).max() < 1e-12
    assert np.abs(strips.state.vx - serial.state.vx).max() < 1e-9 * scale
    assert strips.stats().contacts == serial.stats().contacts
    np.testing.assert_allclose(strips.state.ledger, serial.state.ledger, rtol=1e-9, atol=1e-18)


def test_energy_balance_closes_with_strips(make_packing):
    sim = make_packing(0.807, 3, "settled")
    sim.strips = 8
    sim.set_drive(F0=1.5, omega=125.0, phase=0.0)
    sim.reset_ledger()
    sim.run(15_000)
    e = sim.energy()
    assert e.drive_work > 1e-5
    assert abs(e.relative_balance_error) < 2e-3


def test_overlap_is_reported_by_the_strip_kernel(packing):
    sim = packing.copy()
    sim.strips = 4
    sim.state.vx[:] = 0.0
    sim.state.vy[:] = 0.0
    # Push two touching grains into each other far beyond the overlap bound.
    i = sim.system.n // 2
    j = int(np.argmin(np.hypot(sim.state.x - sim.state.x[i], sim.state.y - sim.state.y[i])
                      + 1e9 * (np.arange(sim.system.n) == i)))  # fmt: skip
    sim.state.vx[i] = (sim.state.x[j] - sim.state.x[i]) / sim.system.dt
    sim.state.vy[i] = (sim.state.y[j] - sim.state.y[i]) / sim.system.dt
    with pytest.raises(SimulationError, match="overlap") as err:
        sim.run(5)
    assert i in err.value.bodies


def test_strips_survive_snapshot_and_copy(packing, tmp_path):
    sim = packing.copy()
    sim.strips = 8
    assert sim.copy().strips == 8
    save_snapshot(sim, tmp_path / "s.h5")
    back = load_snapshot(tmp_path / "s.h5")
    assert back.strips == 8
    sim.run(300)
    back.run(300)
    for a, b in zip(_state(sim), _state(back), strict=True):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("bad", [0, -1, 2.5, 10**9])
def test_bad_strip_count_is_rejected(packing, bad):
    sim = packing.copy()
    with pytest.raises(ValueError, match="strips"):
        sim.strips = bad
