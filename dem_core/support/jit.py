"""The one place for Numba compilation flags: every kernel is compiled through :func:`njit`, and
a kernel cached on disk that calls the core's is guarded by :func:`guard` (the cache is flushed
when ``dem_core`` changes, :mod:`dem_core.support.jit_cache`).

Kernels are compiled ahead of their first call and cached on disk (``cache=True``) so that a second
process starts in about a second instead of recompiling. ``fastmath`` stays off: the runtime guard
relies on NaN/inf checks that fast-math would be allowed to remove, and bitwise determinism is a
tested property.

Threads: a run with ``Simulation.strips > 1`` launches two short parallel regions per time step
(the batched env one per env step), so the cost of waking the thread team matters. GNU OpenMP
does it in a few microseconds; TBB took ~650 us per region on the project's 2-core VMs (slower
than the step itself). OpenMP is therefore preferred when available; ``NUMBA_THREADING_LAYER``
still overrides. GNU OpenMP's default wait policy spins briefly before sleeping, which covers the
microseconds between regions; ``OMP_WAIT_POLICY=active`` (spin forever) measured no better.
"""

from __future__ import annotations

import os

import numba

from .jit_cache import guard  # public here: kernels built on the core guard their caches too

if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]

JIT_FLAGS: dict = {"cache": True, "fastmath": False, "error_model": "numpy"}


def njit(func=None, **extra):
    """Compile ``func`` with the project's flags (``@njit`` or ``@njit(parallel=True)``)."""
    flags = {**JIT_FLAGS, **extra}
    if func is None:
        return lambda f: numba.njit(**flags)(f)
    return numba.njit(**flags)(func)


__all__ = ["JIT_FLAGS", "guard", "njit"]
