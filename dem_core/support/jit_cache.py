"""Invalidate Numba's on-disk cache of kernels whose *callees* changed.

Numba's cache (``cache=True``) is keyed by the source file of the cached function alone, but a
compiled function carries the code of the jitted functions it calls. After an edit of, say,
``dem_core/engine/integrator.py``, a cached caller in another file (``undulate_env/vector.py``'s
``advance_batch``) would keep running the old integrator, silently, even with a changed
signature. :func:`guard` stores a digest of the dependency sources beside each guarded
function's cache and flushes that cache when the digest differs, so the next call recompiles.

A cache that cannot be written (a full disk, a file-size limit) is a compile for the next
process, not an error of this one (:func:`tolerate_failed_cache_writes`, applied on import).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path

import numba
from numba.core.caching import Cache

from .files import WRITE_ERRNOS
from .notices import notice

_DEM_CORE = Path(__file__).resolve().parents[1]


def source_digest(paths: Iterable[Path]) -> str:
    """SHA-256 over the contents of ``paths`` (sorted) and the Numba version."""
    h = hashlib.sha256(numba.__version__.encode())
    for p in sorted(Path(p).resolve() for p in paths):
        name = p.relative_to(_DEM_CORE).as_posix() if p.is_relative_to(_DEM_CORE) else p.name
        h.update(name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def dem_core_sources() -> list[Path]:
    """Every module of ``dem_core``, in every part (a conservative dependency set)."""
    return sorted(_DEM_CORE.rglob("*.py"))


def guard(dispatchers: Iterable, extra_sources: Iterable[Path] = ()) -> None:
    """Flush the on-disk cache of each dispatcher if ``dem_core`` (or ``extra_sources``) changed.

    Call at import time, before the dispatchers are first called. Best effort: a cache directory
    that cannot be written is left alone (Numba then falls back to compiling in memory).
    """
    digest = source_digest([*dem_core_sources(), *extra_sources])
    for d in dispatchers:
        cache = getattr(d, "_cache", None)
        path = getattr(cache, "cache_path", None)
        if path is None:
            continue
        stamp = Path(path) / f"{d.py_func.__module__}.{d.py_func.__qualname__}.deps"
        try:
            if stamp.exists() and stamp.read_text() == digest:
                continue
            cache.flush()
            stamp.parent.mkdir(parents=True, exist_ok=True)
            stamp.write_text(digest)
        except OSError:
            continue


def tolerate_failed_cache_writes() -> None:
    """Make a write error of Numba's on-disk cache (:data:`~dem_core.support.files.WRITE_ERRNOS`:
    a full disk, a file-size limit) a line on stderr, once per process.

    Numba raises it from the kernel's first call (the kernel itself compiled), as an OSError
    that names no file: a command under ``ulimit -f`` or on a full disk stopped at its first
    kernel, before any output of its own, with a message that said nothing of the cache. Any
    other error of the cache propagates as before. Numba's class is patched (every dispatcher
    of the process), here rather than in :mod:`dem_core.support.jit`, whose source is part of
    every packing's cache key.
    """
    save = Cache.save_overload
    if getattr(save, "tolerates_write_errors", False):
        return
    said = False

    def save_overload(self, sig, data) -> None:
        nonlocal said
        try:
            save(self, sig, data)
        except OSError as exc:
            if exc.errno not in WRITE_ERRNOS:
                raise
            if not said:
                said = True
                notice(f"the compiled kernels could not be cached on disk ({exc.strerror or exc})"
                       ": they are compiled again in the next process")  # fmt: skip

    save_overload.tolerates_write_errors = True  # type: ignore[attr-defined]
    Cache.save_overload = save_overload


tolerate_failed_cache_writes()

__all__ = ["dem_core_sources", "guard", "source_digest", "tolerate_failed_cache_writes"]
