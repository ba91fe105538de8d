"""The one place for Numba compilation flags (PySDM style).

Kernels are compiled ahead of their first call and cached on disk (``cache=True``) so that a second
process starts in about a second instead of recompiling. ``fastmath`` stays off: the runtime guard
relies on NaN/inf checks that fast-math would be allowed to remove, and bitwise determinism is a
tested property.
"""

from __future__ import annotations

import numba

JIT_FLAGS: dict = {"cache": True, "fastmath": False, "error_model": "numpy"}


def njit(func=None, **extra):
    """Compile ``func`` with the project's flags (``@njit`` or ``@njit(parallel=True)``)."""
    flags = {**JIT_FLAGS, **extra}
    if func is None:
        return lambda f: numba.njit(**flags)(f)
    return numba.njit(**flags)(func)
