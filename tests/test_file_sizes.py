"""No Python file of the project is over 700 lines: a file a newcomer can read top-down."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PARTS = ("dem_core", "undulate_env", "agents", "benchmarks", "tests")
LIMIT = 700


def test_no_python_file_is_over_the_limit() -> None:
    long = {}
    for part in PARTS:
        for path in (ROOT / part).rglob("*.py"):
            n = len(path.read_text(encoding="utf-8").splitlines())
            if n > LIMIT:
                long[str(path.relative_to(ROOT))] = n
    assert not long, f"over {LIMIT} lines: {long}"
