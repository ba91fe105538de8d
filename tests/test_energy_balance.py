"""Energy bookkeeping on a driven dense packing (docs/model.md §7).

The ledger books the drive work and every dissipation channel independently of the kinetic and
elastic energies, which are recomputed from the state (Herman's normal potential in closed form,
tangential springs 1/2 k_t xi^2). If any force were booked to the wrong channel, had the wrong
sign, or did not derive from the potential used for the elastic energy, the balance would not close.
"""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def dense_small(make_packing):
    # ~500 disks in the small box at phi = 0.807: a jammed, contact-rich packing.
    return make_packing(0.807, 3, "settled")


def test_prepared_packing_is_dense_and_at_rest(dense_small):
    sim = dense_small
    assert sim.system.n == 494
    assert sum(sim.kinetic_energy()) == 0.0  # velocities are zeroed at hand-over
    sim.run(1)
    assert sim.stats().contacts > sim.system.n  # contact-rich: more contacts than bodies


@pytest.mark.parametrize("dt", [3.2e-6, 6.25e-6])  # the paper's dt, and the env's larger option
@pytest.mark.parametrize("omega", [20.0, 125.0])
def test_drive_work_balances_energy_change_plus_dissipation(make_packing, dense_small, omega, dt):
    sim = make_packing(0.807, 3, "settled")
    sim.set_time_step(dt)
    sim.set_drive(F0=1.5, omega=omega, phase=0.0)
    sim.reset_ledger()
    sim.run(round(0.048 / dt))  # 48 ms of physical time, several drive periods at 125 rad/s
    e = sim.energy()
    assert e.drive_work > 1e-5  # the drive really did work on the system
    # Every channel is active in this run, so each one is exercised by the balance.
    for channel in (
        e.dissipated_basal,
        e.dissipated_normal_damping,
        e.dissipated_tangential_damping,
        e.dissipated_coulomb_slip,
    ):
        assert channel > 1e-3 * e.drive_work
    assert abs(e.relative_balance_error) < 0.01, e.as_dict()
    # The scheme is second order in the elastic part: in practice the error is far below 1%.
    assert abs(e.relative_balance_error) < 1e-3, e.as_dict()


def test_balance_breaks_if_a_channel_is_dropped(make_packing, dense_small):
    """The check is sensitive: dropping one dissipation channel violates it by far more than 1%."""
    sim = make_packing(0.807, 3, "settled")
    sim.set_drive(F0=1.5, omega=125.0, phase=0.0)
    sim.reset_ledger()
    sim.run(15_000)
    e = sim.energy()
    d = e.as_dict()
    for channel in ("dissipated_basal", "dissipated_normal_damping", "dissipated_coulomb_slip"):
        missing = e.balance_error + d[channel]
        assert abs(missing) / e.drive_work > 0.01
    assert np.isfinite(e.mechanical)
