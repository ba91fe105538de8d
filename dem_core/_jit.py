"""Deprecated alias of :mod:`dem_core.jit`, kept only while ``dem_core.integrator`` imports it.

Import :func:`dem_core.jit.njit` instead; this module goes once the integrator's import moves.
"""

from .jit import JIT_FLAGS, njit

__all__ = ["JIT_FLAGS", "njit"]
