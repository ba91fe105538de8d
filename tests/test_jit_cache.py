"""dem_core.support.jit_cache: a cached kernel is flushed when the dem_core sources it depends on
change, and a cache that cannot be written is no error."""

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


def test_a_cache_that_cannot_be_written_costs_a_compile_not_the_run(tmp_path: Path) -> None:
    """Under a file-size limit (or on a full disk) Numba cannot write a kernel's cache, and it
    raised from the kernel's first call an OSError that named no file: the command stopped
    before any work of its own. The call returns its value instead, and the process says once
    that nothing was cached."""
    import os
    import subprocess
    import sys

    (tmp_path / "kern.py").write_text("from dem_core.support.jit import njit\n\n\n"
                                      "@njit\ndef twice(x):\n    return 2.0 * x\n")  # fmt: skip
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_FSIZE, (64, 64)); "
            "from dem_core.support.files import write_errors_as_exceptions; "
            f"write_errors_as_exceptions(); sys.path.insert(0, {str(tmp_path)!r}); "
            "import kern; print(kern.twice(1.5), kern.twice(2.0))")  # fmt: skip
    env = {k: v for k, v in os.environ.items() if k != "UNDULATE_QUIET"}
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == ["3.0", "4.0"]
    assert proc.stderr.count("could not be cached on disk (File too large)") == 1, proc.stderr
    assert not [p for p in tmp_path.rglob("*") if ".tmp." in p.name]  # Numba's temporary files
