"""The packages meet only through public names (issue 16): an AST check of every module.

In ``dem_core/``, ``undulate_env/``, ``agents/`` and ``benchmarks/`` no module may

* import a private name of a project module (``from dem_core.x import _y``, ``import dem_core._x``,
  ``from . import _y``), or
* read a private attribute of an imported project module (``integrator._strip_forces``), or
* read a private attribute of another object (``sim._work``): only ``self`` and ``cls`` may; the
  few private names of *other* libraries that the code relies on are listed in ``THIRD_PARTY``.

The tests may test a module's private helpers, but they observe envs and simulations through
their public interface: no private attribute read on any object (``env.unwrapped._episode``)
outside the listed exceptions.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("dem_core", "undulate_env", "agents", "benchmarks")

#: (module path, attribute): private names of other libraries, read on purpose.
THIRD_PARTY = {
    ("undulate_env/granular_intruder.py", "_getframe"): "sys._getframe: the TimeLimit lookup",
    ("undulate_env/granular_intruder.py", "_max_episode_steps"): "gymnasium's TimeLimit limit",
    ("agents/sweep.py", "_exit"): "os._exit: a worker's hard stop",
    ("agents/cli_args.py", "_actions"): "argparse has no public list of a parser's actions",
    ("agents/cli_args.py", "_SubParsersAction"): "argparse",
    ("agents/cli_args.py", "_HelpAction"): "argparse",
    ("dem_core/jit_cache.py", "_cache"): "a Numba dispatcher's on-disk cache",
    ("dem_core/notices.py", "_cache"): "a Numba dispatcher's on-disk cache (is it cold?)",
    ("dem_core/notices.py", "_cache_file"): "its index file",
    ("dem_core/notices.py", "_load_index"): "Numba's own reading of that index",
    ("tests/test_jit_cache.py", "_cache"): "a Numba dispatcher's on-disk cache",
}
#: The public API of named tuples (the kernel bundles) starts with an underscore.
NAMEDTUPLE_API = {"_fields", "_asdict", "_replace", "_make", "_field_defaults"}


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _is_project(module: str | None, level: int) -> bool:
    return level > 0 or (module or "").split(".")[0] in PACKAGES


def violations(path: Path, source: str | None = None, *, tests: bool = False) -> list[str]:
    """Private cross-module accesses in one file, as ``path:line: what``."""
    rel = path.relative_to(ROOT).as_posix() if path.is_absolute() else path.as_posix()
    tree = ast.parse(source if source is not None else path.read_text(), filename=rel)
    found: list[str] = []
    project_modules: set[str] = set()  # local names bound to project modules
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and _is_project(node.module, node.level):
            parts = (node.module or "").split(".")
            if any(_private(p) for p in parts):
                found.append(f"{rel}:{node.lineno}: imports private module {node.module}")
            for alias in node.names:
                if _private(alias.name) and not tests:
                    found.append(f"{rel}:{node.lineno}: imports private name {alias.name}")
                project_modules.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if _is_project(alias.name, 0):
                    if any(_private(p) for p in alias.name.split(".")):
                        found.append(f"{rel}:{node.lineno}: imports private module {alias.name}")
                    project_modules.add(alias.asname or alias.name.split(".")[0])
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and _private(node.attr)):
            continue
        if node.attr in NAMEDTUPLE_API or (rel, node.attr) in THIRD_PARTY:
            continue
        base = node.value
        if isinstance(base, ast.Name) and base.id in ("self", "cls"):
            continue
        if isinstance(base, ast.Name) and base.id in project_modules:
            if not tests:
                found.append(f"{rel}:{node.lineno}: reads private {base.id}.{node.attr}")
            continue
        # an object, or a module of another library (argparse._x, sys._x: see THIRD_PARTY)
        found.append(f"{rel}:{node.lineno}: reads private attribute .{node.attr}")
    return found


def _files(folder: str) -> list[Path]:
    return sorted((ROOT / folder).rglob("*.py"))


@pytest.mark.parametrize("package", PACKAGES)
def test_no_private_cross_module_access(package: str) -> None:
    bad = [v for path in _files(package) for v in violations(path)]
    assert not bad, "private names used across modules:\n" + "\n".join(bad)


def test_tests_use_public_accessors() -> None:
    bad = [v for path in _files("tests") for v in violations(path, tests=True)]
    assert not bad, "tests reading private attributes:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    "code",
    [
        "from dem_core.integrator import _strip_forces\n",
        "from . import _jit\n",
        "import dem_core._jit\n",
        "from dem_core import integrator as k\nk._first_error\n",
        "def f(sim):\n    return sim._work\n",
        "env.unwrapped._episode.finish(sim)\n",
    ],
)
def test_the_check_catches(code: str) -> None:
    assert violations(Path("undulate_env/example.py"), code)


def test_the_check_allows_public_and_own_names() -> None:
    code = (
        "from dem_core.kernel import advance_batch, Workspace\n"
        "class A:\n    def f(self):\n        return self._x, Workspace._fields, w._replace()\n"
    )
    assert violations(Path("undulate_env/example.py"), code) == []
