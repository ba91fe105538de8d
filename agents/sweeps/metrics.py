"""Per-run metrics of the paper (docs/model.md §11), pure numpy functions on sampled series.

Definitions (t: sample times; x, y, vx, vy: the intruder; forces in N, sampled at the same times):

* Delta S: ``net`` = |S(t_end) - S(t_0)| (the paper's "total displacement"; a completed run has
  Delta S ~ x_f - x_i) and ``path`` = sum of |S_{k+1} - S_k| over the samples (path length).
* Delta t = t_end - t_0, where t_end is the first sample at which the run is declared stopped: x_f
  reached, jammed (no forward progress of ``min_progress`` in x over a ``window`` of time; the
  jam is declared at the end of that window), or the time cap.
* <V> = Delta S / Delta t, with the net Delta S (``mean_velocity_path`` uses the path length).
* |V| = sqrt(vx^2 + vy^2), the instantaneous speed series, and its histogram.
* Powers (paper Sec. IV D): W_applied = F_h . u, W_res = F_res . u, W_diss = W_res - W_applied,
  where F_res = F_h + F_c + F_b is the resultant force on the intruder: drive F_h, contact force
  F_c (grains and lateral walls), and basal friction F_b by the run's rule (docs/model.md §4)
  evaluated at the sample (held intruder: F_res = 0). So W_diss = (F_c + F_b) . u, the power of
  the resisting forces, negative when they dissipate. Averages <.> are trapezoidal time averages.
* Names: ``W_applied``, ``W_res``, ``W_diss`` are these powers (W) wherever they appear (run
  files, summaries, figures). The energy the whole system dissipates (J, positive, from the core's
  ledger; the env's ``dissipated_energy``) is written E_diss, never W_diss (README, "Names and
  units").
* <F_drag,x> = time average of F_c,x, the longitudinal contact force on the intruder (grains and
  walls, basal friction excluded), negative when it resists forward motion.
"""

from __future__ import annotations

import math

import numpy as np

# How a run ends and when it is jammed: one definition for runs, sweeps and the env.
from dem_core.measurement.jam import (
    ERROR,
    JAMMED,
    OUTCOMES,
    REACHED,
    TIME_CAP,
    JamDetector,
    reached_target,
)
from dem_core.physics.basal import basal_force  # the kernel's force law, on samples

_trapezoid = getattr(np, "trapezoid", None) or np.trapz  # numpy < 2 has only trapz


def _arr(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64)


def displacement(x, y) -> tuple[float, float]:
    """(net, path): |S_end - S_0| and the summed length of the sampled path, m."""
    x, y = _arr(x), _arr(y)
    if x.size == 0:
        return 0.0, 0.0
    net = math.hypot(x[-1] - x[0], y[-1] - y[0])
    path = float(np.sum(np.hypot(np.diff(x), np.diff(y))))
    return float(net), path


def mean_velocity(delta_s: float, delta_t: float) -> float:
    """<V> = Delta S / Delta t (NaN when Delta t <= 0)."""
    return float(delta_s / delta_t) if delta_t > 0 else float("nan")


def speed(vx, vy) -> np.ndarray:
    """|V| series."""
    return np.hypot(_arr(vx), _arr(vy))


def time_average(t, f) -> float:
    """Trapezoidal time average of f(t); the plain mean if the samples span no time."""
    t, f = _arr(t), _arr(f)
    if f.size == 0:
        return float("nan")
    if f.size == 1 or t[-1] == t[0]:
        return float(np.mean(f))
    return float(_trapezoid(f, t) / (t[-1] - t[0]))


def power_series(fx, fy, vx, vy) -> np.ndarray:
    """F . u at each sample, W."""
    return _arr(fx) * _arr(vx) + _arr(fy) * _arr(vy)


def burst_statistics(t, speed, threshold: float) -> dict[str, float]:
    """Bursts of a speed series: maximal runs of consecutive samples above ``threshold`` (v').

    ``fast_sample_fraction``: the fraction of samples above it; ``n_bursts`` and
    ``mean_burst_duration`` (s, a burst of k samples lasting k sample intervals) describe the
    intermittent motion of the paper's Fig. 3. The first sample (the start) is not counted.
    """
    t, fast = _arr(t)[1:], _arr(speed)[1:] > threshold
    if t.size == 0:
        return {"fast_sample_fraction": float("nan"), "n_bursts": 0, "mean_burst_duration": 0.0}
    edges = np.diff(np.concatenate([[0], fast.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    interval = float(np.median(np.diff(_arr(t)))) if t.size > 1 else 0.0
    lengths = ends - starts
    return {
        "fast_sample_fraction": float(fast.mean()),
        "n_bursts": int(starts.size),
        "mean_burst_duration": float(lengths.mean() * interval) if starts.size else 0.0,
    }


def powers(t, vx, vy, fhx, fhy, frx, fry) -> dict[str, float]:
    """<W_applied>, <W_res>, <W_diss> (W) from the drive and resultant forces."""
    w_app = time_average(t, power_series(fhx, fhy, vx, vy))
    w_res = time_average(t, power_series(frx, fry, vx, vy))
    return {"W_applied": w_app, "W_res": w_res, "W_diss": w_res - w_app}


def drag(t, fcx) -> float:
    """<F_drag,x>: time average of the longitudinal contact force on the intruder, N."""
    return time_average(t, fcx)


def speed_histogram(v, bins: int = 50, vmax: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(counts, edges) of |V| on ``bins`` linear bins over [0, vmax] (default: the maximum)."""
    v = _arr(v)
    top = float(vmax) if vmax is not None else (float(v.max()) if v.size else 1.0)
    if not top > 0:
        top = 1.0
    counts, edges = np.histogram(v, bins=bins, range=(0.0, top))
    return counts.astype(np.int64), edges


def run_metrics(
    t,
    x,
    y,
    vx,
    vy,
    fhx,
    fhy,
    fcx,
    fcy,
    frx,
    fry,
    *,
    bins: int = 50,
) -> dict[str, float]:
    """Scalar metrics of a run from its intruder series (already cut at the stop sample)."""
    t = _arr(t)
    net, path = displacement(x, y)
    dt = float(t[-1] - t[0]) if t.size else 0.0
    v = speed(vx, vy)
    out = {
        "delta_s": net,
        "delta_s_path": path,
        "delta_x": float(_arr(x)[-1] - _arr(x)[0]) if t.size else 0.0,
        "delta_t": dt,
        "mean_velocity": mean_velocity(net, dt),
        "mean_velocity_path": mean_velocity(path, dt),
        "mean_speed": time_average(t, v),
        "max_speed": float(v.max()) if v.size else float("nan"),
        "drag_x": drag(t, fcx),
        "drag_y": drag(t, fcy),
        "n_samples": int(t.size),
    }
    out.update(powers(t, vx, vy, fhx, fhy, frx, fry))
    return out


#: Unit (H5MD notation, "1": dimensionless) of every scalar a run file stores among its metrics;
#: None for a count. A metric missing here is written without a unit and fails
#: tests/test_h5md.py: add it here with the metric.
METRIC_UNITS: dict[str, str | None] = {
    "delta_s": "m",
    "delta_s_path": "m",
    "delta_x": "m",
    "delta_t": "s",
    "mean_velocity": "m s-1",
    "mean_velocity_path": "m s-1",
    "mean_speed": "m s-1",
    "max_speed": "m s-1",
    "drag_x": "N",
    "drag_y": "N",
    "n_samples": None,
    "first_breakout_time": "s",
    "unheld_fraction": "1",
    "max_speed_per_step": "m s-1",
    "fast_sample_fraction": "1",
    "n_bursts": None,
    "mean_burst_duration": "s",
    "W_applied": "W",
    "W_res": "W",
    "W_diss": "W",
    "W_applied_ledger": "W",
    "energy_balance_error": "1",
    "mean_grain_contacts": "1",
    "mean_local_packing_fraction": "1",
    "mean_Z": "1",
}


__all__ = [
    "METRIC_UNITS",
    "ERROR",
    "JAMMED",
    "OUTCOMES",
    "REACHED",
    "TIME_CAP",
    "JamDetector",
    "basal_force",
    "burst_statistics",
    "displacement",
    "drag",
    "mean_velocity",
    "power_series",
    "powers",
    "reached_target",
    "run_metrics",
    "speed",
    "speed_histogram",
    "time_average",
]
