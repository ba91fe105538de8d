"""The statistics of every report: Student-t intervals of a mean, Wilson intervals of a fraction
and BCa bootstrap intervals of any statistic.

Packings (and training seeds) are the units of replication, so a mean's interval is the
two-sided Student t interval over them; non-finite values (a run that did not finish, a missing
metric) are left out and the count says how many remained.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy import stats


def t_quantile(n: int, level: float = 0.95) -> float:
    """The two-sided Student t quantile for n - 1 degrees of freedom (nan for n < 2)."""
    return float(stats.t.ppf(0.5 + 0.5 * level, n - 1)) if n >= 2 else float("nan")


def _finite(values: Sequence[float | None]) -> np.ndarray:
    return np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)


def mean_ci(values: Sequence[float | None], level: float = 0.95) -> tuple[float, float, int]:
    """``(mean, half-width, n)`` of the finite values: the t interval is mean +- half-width
    (nan half-width for one value, nan mean for none)."""
    v = _finite(values)
    if v.size == 0:
        return float("nan"), float("nan"), 0
    if v.size == 1:
        return float(v[0]), float("nan"), 1
    half = t_quantile(v.size, level) * float(v.std(ddof=1)) / math.sqrt(v.size)
    return float(v.mean()), half, int(v.size)


def mean_interval(
    values: Sequence[float | None], level: float = 0.95
) -> tuple[float, float, float]:
    """``(mean, low, high)``: :func:`mean_ci` as the interval's ends."""
    m, half, _ = mean_ci(values, level)
    return m, m - half, m + half


def wilson(k: int, n: int, level: float = 0.95) -> tuple[float, float, float]:
    """A fraction k/n and its Wilson score interval (sound at k = 0 or n, unlike the normal one)."""
    if n == 0:
        return float("nan"), float("nan"), float("nan")
    z = float(stats.norm.ppf(0.5 + level / 2))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    lo = 0.0 if k == 0 else max(0.0, centre - half)  # exact at the ends (round-off otherwise)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return p, lo, hi


def jackknife_acceleration(values: Sequence[float] | np.ndarray,
                           statistic: Callable[[np.ndarray], float] = np.mean) -> float:
    """The BCa acceleration a = sum (m - t_i)^3 / (6 (sum (m - t_i)^2)^(3/2)), with t_i the
    ``statistic`` of the data without row i (the jackknife) and m their mean (Efron &
    Tibshirani 1993, eq. 14.15); 0 where every t_i is the same. For the mean it is the sample's
    skewness sum d^3 / (6 (sum d^2)^(3/2)), d the deviations from the mean."""
    x = np.asarray(values, dtype=float)
    n = len(x)
    jack = np.array([statistic(np.delete(x, i, axis=0)) for i in range(n)], dtype=float)
    d = jack.mean() - jack
    den = 6.0 * float(np.sum(d * d)) ** 1.5
    return float(np.sum(d**3) / den) if den > 0 else 0.0


def bca_interval(
    values: Sequence[float] | np.ndarray,
    statistic: Callable[[np.ndarray], float] = np.mean,
    *,
    n_resamples: int = 10_000,
    level: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """The two-sided bias-corrected and accelerated (BCa) bootstrap interval of ``statistic``
    (of the rows of ``values``: a 1-D sample, or a 2-D one resampled by rows, e.g. paired
    columns), from ``n_resamples`` resamples of the rows with replacement drawn by
    ``numpy.random.default_rng(seed)``.

    With theta the statistic of the data and theta*_b that of resample b: the bias correction
    z0 = Phi^-1((#{theta*_b < theta} + #{theta*_b <= theta}) / 2B) (ties count half, as in
    scipy), the acceleration a of :func:`jackknife_acceleration`, and the interval's ends are
    the percentiles alpha_j = Phi(z0 + (z0 + z_j) / (1 - a (z0 + z_j))) of the theta*_b (linear
    interpolation, numpy's default), z_j = Phi^-1 of (1 -+ level) / 2 (Efron & Tibshirani 1993,
    ch. 14; scipy.stats.bootstrap's ``method="BCa"`` is the same estimator). Plain numpy and the
    standard library's normal distribution. (nan, nan) for fewer than two rows or a theta
    outside every resample's; (theta, theta) when every resample gives theta."""
    from statistics import NormalDist

    x = np.asarray(values, dtype=float)
    n = len(x)
    if n < 2:
        return float("nan"), float("nan")
    theta = float(statistic(x))
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(int(n_resamples), n))
    if statistic is np.mean and x.ndim == 1:
        boot = x[idx].mean(axis=1)  # the same numbers, without a loop
    else:
        boot = np.array([statistic(x[i]) for i in idx], dtype=float)
    if np.all(boot == theta):
        return theta, theta
    # ties count half (scipy's "mean" percentile of score)
    below = float(np.mean(boot < theta) + np.mean(boot <= theta)) / 2.0
    if below in (0.0, 1.0):  # theta outside the bootstrap distribution: z0 infinite
        return float("nan"), float("nan")
    normal = NormalDist()
    z0 = normal.inv_cdf(below)
    a = jackknife_acceleration(x, statistic)
    ends = []
    for tail in (0.5 * (1.0 - level), 0.5 * (1.0 + level)):
        z = z0 + normal.inv_cdf(tail)
        ends.append(normal.cdf(z0 + z / (1.0 - a * z)))
    low, high = np.percentile(boot, [100.0 * ends[0], 100.0 * ends[1]])
    return float(low), float(high)


__all__ = ["bca_interval", "jackknife_acceleration", "mean_ci", "mean_interval", "t_quantile",
           "wilson"]
