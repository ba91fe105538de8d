"""The kernel's public interface (dem_core.engine.kernel): input bundles, the workspace allocator,
the single and the batched step entry points."""

from __future__ import annotations

import numpy as np

from dem_core.configuration.system import Bodies
from dem_core.engine.kernel import (
    BodyArrays,
    Parameters,
    StateArrays,
    Workspace,
    advance_batch,
    allocate_workspace,
    resize_workspace,
)
from dem_core.engine.layout import OK
from dem_core.engine.simulation import State


def test_bundles_mirror_their_owners() -> None:
    import dataclasses

    state_fields = [f.name for f in dataclasses.fields(State) if f.name != "initial_mechanical"]
    assert list(StateArrays._fields) == state_fields
    assert list(BodyArrays._fields) == [f.name for f in dataclasses.fields(Bodies)]


def test_workspace_shapes_stacking_and_resizing() -> None:
    w = allocate_workspace(10, 50, strips=1)
    assert w.capacity == 50 and w.strips == 1 and w.share.shape == (0, 8)
    assert w.fx.shape == (10,) and w.r_small_max.shape == (1,)
    stacked = allocate_workspace(10, 50, strips=1, n_envs=3)
    assert all(a.shape == (3, *b.shape) for a, b in zip(stacked, w, strict=True))
    row = stacked.row(2)
    assert isinstance(row, Workspace) and np.shares_memory(row.fx, stacked.fx)
    w.stats[2] = 7
    grown = resize_workspace(w, 10, capacity=80, strips=2)
    assert grown.capacity == 80 and grown.strips == 2 and grown.share.shape == (80, 8)
    assert grown.stats is w.stats  # counters and derived tables carry over


def test_batched_rows_equal_single_runs(make_packing) -> None:
    """advance_batch on stacked copies = Simulation.run on each, bit for bit; inactive rows stay."""
    sims = [make_packing(0.8, 0) for _ in range(3)]
    for k, sim in enumerate(sims):
        sim.set_drive(F0=0.8, omega=50.0 * (k + 1), phase=0.0)
    cap = max(s.state.nbr_j.shape[0] for s in sims)
    n = sims[0].system.n
    state = StateArrays(*(
        np.stack([np.resize(getattr(s.state, f), (cap,)) if f in ("nbr_j", "nbr_xi")
                  else getattr(s.state, f) for s in sims])
        for f in StateArrays._fields
    ))  # fmt: skip
    for f in ("nbr_j", "nbr_xi"):
        for e, s in enumerate(sims):
            getattr(state, f)[e, s.state.n_pairs :] = 0
    bodies = BodyArrays(*(np.stack([getattr(s.system.bodies, f) for s in sims])
                          for f in BodyArrays._fields))  # fmt: skip
    work = allocate_workspace(n, cap, 1, n_envs=3)
    for e, s in enumerate(sims):
        for name in ("is_large", "r_small_max", "near_wall", "n_near", "stats"):
            getattr(work, name)[e] = getattr(s.workspace, name)
    active = np.array([True, False, True])
    codes, done = np.zeros(3, dtype=np.int64), np.zeros(3, dtype=np.int64)
    x_before = state.x.copy()
    advance_batch(active, codes, done, state, bodies, Parameters.of(sims[0].system), work, 300)
    assert codes.tolist() == [OK] * 3 and done.tolist() == [300] * 3
    np.testing.assert_array_equal(state.x[1], x_before[1])
    for e in (0, 2):
        sims[e].run(300)
        for f in ("x", "y", "vx", "vy", "omega", "ledger", "counters"):
            np.testing.assert_array_equal(getattr(state, f)[e], getattr(sims[e].state, f))
