"""Oracles of the tests: the resultant force and the stop rule, written out on sampled series.

They restate, on a run's stored samples, what the kernel and the run loop compute, so that tests
can check the stored results against them.
"""

from __future__ import annotations

import numpy as np

from dem_core.measurement.jam import JAMMED, REACHED, TIME_CAP, JamDetector, reached_target
from dem_core.physics.basal import basal_force


def _arr(v) -> np.ndarray:
    return np.asarray(v, dtype=np.float64)


def resultant_force(
    fhx, fhy, fcx, fcy, vx, vy, mass, gravity, mu_s, mu_d, speed_threshold,
    basal_rule: str = "coulomb",
):  # fmt: skip
    """F_res = F_h + F_c + F_b on the intruder (zero while ``coulomb`` basal friction holds it)."""
    fx = _arr(fhx) + _arr(fcx)
    fy = _arr(fhy) + _arr(fcy)
    bx, by, _ = basal_force(
        fx, fy, vx, vy, mass, gravity, mu_s, mu_d, speed_threshold, basal_rule, fhx, fhy
    )
    return fx + bx, fy + by


def stop_index(
    t, x, target_x: float, window: float, min_progress: float, time_cap: float | None = None
) -> tuple[int, str]:
    """(index of the sample at which a run stops, outcome), as the run loop decides it.

    Checked at each sample in order: target reached, then jam, then the time cap (t - t_0 >= cap).
    A series that never stops returns its last index with outcome ``time_cap``.
    """
    t, x = _arr(t), _arr(x)
    x0 = float(x[0])
    det = JamDetector(window, min_progress, 1.0 if target_x >= x0 else -1.0)
    det.reset(t[0], x0)
    for k in range(t.size):
        if reached_target(x0, x[k], target_x):
            return k, REACHED
        if k > 0 and det.update(t[k], x[k]):
            return k, JAMMED
        if time_cap is not None and t[k] - t[0] >= time_cap - 1e-12:
            return k, TIME_CAP
    return t.size - 1, TIME_CAP
