"""Every dotted name of the project that the docs cite (``dem_core.engine.integrator.advance``,
``agents.rl.leaderboard``) exists: a module moved or a function renamed shows up here, not in a
reader's failed import."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
CITED = re.compile(r"`((?:dem_core|undulate_env|agents)(?:\.\w+)+)")


def resolves(dotted: str) -> bool:
    """The longest importable prefix of ``dotted``, then attributes for the rest."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for name in parts[i:]:
                obj = getattr(obj, name)
        except AttributeError:
            return False
        return True
    return False


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_cited_names_exist(doc: Path) -> None:
    missing = sorted({m for m in CITED.findall(doc.read_text()) if not resolves(m)})
    assert not missing, f"{doc.name} cites names that do not exist: {missing}"


#: Sphinx-style cross-references in the code's docstrings (``:func:`dem_core.x.f```).
ROLE = re.compile(
    r":(?:mod|func|class|meth|data|attr|exc):`~?((?:dem_core|undulate_env|agents)(?:\.\w+)+)`"
)


@pytest.mark.parametrize("package", ["dem_core", "undulate_env", "agents", "benchmarks"])
def test_docstring_references_exist(package: str) -> None:
    missing = sorted({f"{p.relative_to(ROOT)}: {m}" for p in (ROOT / package).rglob("*.py")
                      for m in ROLE.findall(p.read_text()) if not resolves(m)})  # fmt: skip
    assert not missing, "docstrings cite names that do not exist:\n" + "\n".join(missing)


def test_the_check_catches_a_moved_module() -> None:
    assert resolves("dem_core.engine.integrator.advance")
    assert not resolves("dem_core.engine.integrator.no_such_function")
    assert not resolves("dem_core.no_such_part.integrator")
