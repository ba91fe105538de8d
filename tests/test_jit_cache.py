"""dem_core.support.jit_cache: a cached kernel is flushed when the dem_core sources it depends on
change."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dem_core.measurement.observables import sectors_kernel
from dem_core.support import jit_cache


def _stamp() -> Path:
    f = sectors_kernel.py_func
    return Path(sectors_kernel._cache.cache_path) / f"{f.__module__}.{f.__qualname__}.deps"


def test_guard_flushes_on_a_changed_digest_and_then_recompiles() -> None:
    digest = jit_cache.source_digest(jit_cache.dem_core_sources())
    stamp = _stamp()
    jit_cache.guard([sectors_kernel])
    assert stamp.read_text() == digest
    stamp.write_text("stale")
    jit_cache.guard([sectors_kernel])
    assert stamp.read_text() == digest  # flushed and re-stamped
    empty = np.zeros(0, dtype=np.int64)
    out = sectors_kernel(empty, empty, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0),
                         np.zeros(1, dtype=np.int64), 0.0, 0.0, 1.0, 4)  # fmt: skip
    assert out.tolist() == [0.0, 0.0, 0.0, 0.0]


def test_digest_follows_the_sources(tmp_path: Path) -> None:
    a = tmp_path / "a.py"
    a.write_text("x = 1\n")
    first = jit_cache.source_digest([a])
    a.write_text("x = 2\n")
    assert jit_cache.source_digest([a]) != first
