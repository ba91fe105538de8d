"""The statistics of every report: Student-t intervals of a mean and Wilson intervals of a fraction.

Packings (and training seeds) are the units of replication, so a mean's interval is the
two-sided Student t interval over them; non-finite values (a run that did not finish, a missing
metric) are left out and the count says how many remained.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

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


__all__ = ["mean_ci", "mean_interval", "t_quantile", "wilson"]
