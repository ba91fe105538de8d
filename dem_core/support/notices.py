"""What a first use is doing, said on stderr: the cold compile of the kernels and the preparation
of a packing that is not cached yet. Both happen once (the kernels and the packings are cached on
disk), and both take long enough (tens of seconds) that silence reads as a hang.

``UNDULATE_QUIET=1`` silences these lines.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from collections.abc import Iterable
from pathlib import Path

QUIET_ENV = "UNDULATE_QUIET"

_checked: set[int] = set()  # dispatchers already looked at
_said = False


def quiet() -> bool:
    return os.environ.get(QUIET_ENV, "").strip() not in ("", "0")


def notice(message: str) -> None:
    """One line on stderr (unless ``UNDULATE_QUIET``)."""
    if not quiet():
        print(f"undulate: {message}", file=sys.stderr, flush=True)


def is_cold(dispatcher) -> bool:
    """Whether a ``cache=True`` Numba dispatcher has nothing usable in its on-disk cache (it will
    compile at its first call): Numba's own index of the cache is empty, or stale (another
    source or Numba version), or missing. An index emptied by
    :func:`dem_core.support.jit_cache.guard` after a code change counts as cold."""
    try:
        if dispatcher.signatures:  # already compiled in this process
            return False
        return not dispatcher._cache._cache_file._load_index()
    except Exception:  # a Numba without this private layout: say nothing rather than fail
        return False


def announce_compile(dispatchers: Iterable) -> None:
    """Before a kernel's first call in the process: one line (once per process) if it is going
    to be compiled."""
    global _said
    new = [d for d in dispatchers if id(d) not in _checked]
    if not new:
        return
    _checked.update(id(d) for d in new)
    if not _said and any(is_cold(d) for d in new):
        _said = True
        notice("compiling the DEM kernels for this machine (first use: about 30 s of CPU, "
               "a minute on a busy machine; cached on disk for later runs)")  # fmt: skip


class PreparationProgress:
    """Default progress of a packing preparation: a line when it starts, the percentage on the
    same line while it runs (an interactive terminal in the main process only), a line at the end.
    """

    def __init__(self, what: str, where: Path) -> None:
        self.what = what
        self.where = where
        self.t0 = time.perf_counter()
        self.live = (
            not quiet() and sys.stderr.isatty() and multiprocessing.parent_process() is None
        )
        self.last = -1
        notice(f"preparing packing {what} (first use; cached afterwards in {where.parent})")

    def __call__(self, done: float, total: float) -> None:
        pct = int(100 * done / total) if total > 0 else 100
        if self.live and pct != self.last:
            self.last = pct
            print(f"\rundulate: preparing packing {self.what}: {pct:3d}%", end="",
                  file=sys.stderr, flush=True)  # fmt: skip

    def close(self) -> None:
        if self.live:
            print(file=sys.stderr)
        notice(f"packing {self.what} ready in {time.perf_counter() - self.t0:.1f} s")


__all__ = ["QUIET_ENV", "PreparationProgress", "announce_compile", "is_cold", "notice", "quiet"]
