"""The packages meet only through public names: an AST check of every module.

In ``dem_core/``, ``undulate_env/``, ``agents/`` and ``benchmarks/`` no module may

* import a private name of a project module (``from dem_core.x import _y``, ``import dem_core._x``,
  ``from . import _y``), or
* read a private attribute of an imported project module (``integrator._strip_forces``), or
* read a private attribute of another object (``sim._work``): only ``self`` and ``cls`` may; the
  few private names of *other* libraries that the code relies on are listed in ``THIRD_PARTY``.

The tests may test a module's private helpers, but they observe envs and simulations through
their public interface: no private attribute read on any object (``env.unwrapped._episode``)
outside the listed exceptions.

Besides (the architecture, below the checks of names):

* imports go down the floors only: ``dem_core`` imports no ``undulate_env``, ``agents``,
  ``benchmarks``, Gymnasium, SB3, torch or matplotlib; ``undulate_env`` no ``agents`` or
  ``benchmarks``; ``agents`` no ``benchmarks``; and the modules of ``dem_core`` import one another
  without a cycle;
* the upper floors (``undulate_env``, ``agents``) import ``dem_core`` and its documented public
  modules (``dem_core.PUBLIC_MODULES``), not its inside, except the listed per-module needs;
* no ``getattr``/``setattr``/``hasattr``/``delattr`` with a private name in a string, and no
  ``vars(x)[...]`` or ``x.__dict__[...]`` with one;
* the upper floors write no field of another object (``system.dt = ...``): only their own
  (``self.x = ...``) and the listed public setters;
* a class derived from another library's class uses none of that class's private names through
  ``self`` (``self._seeds`` of SB3's ``VecEnv``).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("dem_core", "undulate_env", "agents", "benchmarks")

#: (module path, attribute): private names of other libraries, read on purpose.
THIRD_PARTY = {
    ("agents/sweeps/sweep.py", "_exit"): "os._exit: a worker's hard stop",
    ("agents/common/cli_args.py", "_actions"): "argparse has no public list of a parser's actions",
    ("agents/common/cli_args.py", "_SubParsersAction"): "argparse",
    ("agents/common/cli_args.py", "_HelpAction"): "argparse",
    ("dem_core/support/jit_cache.py", "_cache"): "a Numba dispatcher's on-disk cache",
    ("undulate_env/vector.py", "_add_info"): "Gymnasium's info batching for VectorEnv subclasses",
    ("dem_core/support/notices.py", "_cache"): "a Numba dispatcher's on-disk cache (is it cold?)",
    ("dem_core/support/notices.py", "_cache_file"): "its index file",
    ("dem_core/support/notices.py", "_load_index"): "Numba's own reading of that index",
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
        "from dem_core.engine.integrator import _strip_forces\n",
        "from . import _jit\n",
        "import dem_core._jit\n",
        "from dem_core.engine import integrator as k\nk._first_error\n",
        "def f(sim):\n    return sim._work\n",
        "env.unwrapped._episode.finish(sim)\n",
    ],
)
def test_the_check_catches(code: str) -> None:
    assert violations(Path("undulate_env/example.py"), code)


def test_the_check_allows_public_and_own_names() -> None:
    code = (
        "from dem_core.engine.kernel import advance_batch, Workspace\n"
        "class A:\n    def f(self):\n        return self._x, Workspace._fields, w._replace()\n"
    )
    assert violations(Path("undulate_env/example.py"), code) == []


# ---------------------------------------------------------------------------------- floors
#: What each package may not import (module-level or inside a function).
FORBIDDEN_IMPORTS = {
    "dem_core": ("undulate_env", "agents", "benchmarks", "gymnasium", "stable_baselines3",
                 "torch", "matplotlib"),
    "undulate_env": ("agents", "benchmarks"),
    "agents": ("benchmarks",),
}  # fmt: skip
#: Upper-floor modules and the inner dem_core modules they may import beyond the public ones.
FACADE_EXCEPTIONS: dict[str, set[str]] = {}
#: Attributes of project objects that are public setters (properties that validate).
PUBLIC_SETTERS = {"strips"}
#: (module, attribute) writes on other objects, each on purpose.
FIELD_WRITES = {
    ("agents/cli.py", "scale"): "the module's own progress-bar object",
    ("agents/rl/evaluate.py", "training"): "SB3 VecNormalize's documented eval switch",
    ("agents/rl/evaluate.py", "norm_reward"): "SB3 VecNormalize's documented eval switch",
    ("agents/rl/ppo_study.py", "training"): "SB3 VecNormalize's documented eval switch",
    ("agents/rl/ppo_study.py", "norm_reward"): "SB3 VecNormalize's documented eval switch",
    ("agents/rl/train.py", "training"): "SB3 VecNormalize's switch: a resumed training updates it",
    ("agents/rl/callbacks.py", "training"): "SB3 VecNormalize's switch, on once a resumed "
    "off-policy training has reset its envs",
    ("agents/rl/algorithms.py", "state"): "NumPy's way to restore a bit generator (the action "
    "space's) to a saved state",
    ("benchmarks/throughput.py", "*"): "the benchmark's own result records (Window)",
    ("benchmarks/phase_profile.py", "run"): "a timing wrapper on the profiled env's own sim",
    ("benchmarks/phase_profile.py", "advance_batch"): "a timing wrapper on the vector env's "
    "kernel call, put back after the timed window",
    ("undulate_env/packings.py", "sim.state.vx"): "the reset noise, in place: a batch row's view",
    ("undulate_env/packings.py", "sim.state.vy"): "the reset noise, in place: a batch row's view",
    ("agents/sweeps/run.py", "sim.state.vx"): "a run's initial speed, set before its first step",
}
#: dem_core's writes on other objects (its own data: a simulation's System and State, a
#: preparation's system under construction), each on purpose: every other write is flagged.
DEM_CORE_FIELD_WRITES = {
    ("dem_core/engine/simulation.py", "initial_mechanical"): "its State's energy reference",
    ("dem_core/preparation/packing.py", "contacts"): "the preparation's own system, as it grows",
    ("dem_core/preparation/packing.py", "initial_mechanical"): "the prepared state's reference",
    ("dem_core/preparation/packing.py", "system.bodies.radius"): "the grains as they grow",
    ("dem_core/preparation/packing.py", "system.bodies.fixed"): "the intruder held while packing",
    ("dem_core/preparation/packing.py", "sim.state.nbr_xi"): "springs reset after the growth",
    ("dem_core/preparation/packing.py", "sim.state.wall_xi"): "springs reset after the growth",
    ("dem_core/preparation/cache.py", "sim.system.metadata"): "the loaded packing's label",
    ("dem_core/storage/snapshot.py", "x"): "a loaded state's positions, bit for bit",
    ("dem_core/storage/snapshot.py", "y"): "a loaded state's positions, bit for bit",
    ("dem_core/support/jit.py", "THREADING_LAYER_PRIORITY"): "Numba's documented setting",
    ("dem_core/support/jit_cache.py", "save_overload"): "Numba's cache: a failed write no error",
    ("dem_core/support/jit_cache.py", "tolerates_write_errors"): "the mark of that patch",
}
#: Fields of the project's data objects: a write into their arrays (``sim.state.vx[i] = ...``)
#: is a write into another object.
DATA_PARTS = {"state", "system", "bodies", "contacts"}


def _imports(tree: ast.AST) -> list[tuple[int, str]]:
    """``(line, module)`` of every import in ``tree``, relative ones resolved later."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
            out.extend((node.lineno, f"{node.module}.{a.name}") for a in node.names)
    return out


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def import_direction_violations(rel: str, source: str) -> list[str]:
    """Imports of a floor above (or of a library the package must not use) in one file."""
    package = rel.split("/")[0]
    bad = []
    for line, module in _imports(ast.parse(source)):
        top = module.split(".")[0]
        if top in FORBIDDEN_IMPORTS.get(package, ()):
            bad.append(f"{rel}:{line}: {package} imports {module}")
    return bad


def facade_violations(rel: str, source: str, public: set[str]) -> list[str]:
    """Imports of dem_core's inner modules by an upper-floor file."""
    allowed = public | {"dem_core"} | FACADE_EXCEPTIONS.get(rel, set())
    bad = []
    for line, module in _imports(ast.parse(source)):
        parts = module.split(".")
        if parts[0] != "dem_core" or len(parts) < 2:
            continue
        # ``from dem_core.engine import X`` names a module only if X is one (``kernel``); a part
        # (``dem_core.engine``) is a folder of modules, not an API
        if not _is_module_file(module) or module in allowed:
            continue
        bad.append(f"{rel}:{line}: imports the inner module {module}")
    return bad


def _is_module_file(dotted: str) -> bool:
    """``dem_core.engine.kernel`` names a file ``dem_core/engine/kernel.py``."""
    return (ROOT / Path(*dotted.split("."))).with_suffix(".py").is_file()


def string_access_violations(rel: str, source: str) -> list[str]:
    """getattr/setattr/hasattr/delattr with a private name, vars(x)[...] / x.__dict__[...]."""
    bad = []
    for node in ast.walk(ast.parse(source)):
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in ("getattr", "setattr", "hasattr", "delattr")
            and len(node.args) >= 2
            and isinstance(node.args[1], ast.Constant)
            and isinstance(node.args[1].value, str)
            and _private(node.args[1].value)
            and (rel, node.args[1].value) not in THIRD_PARTY
        ):
            bad.append(f"{rel}:{node.lineno}: {node.func.id}(..., {node.args[1].value!r})")
        if isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant):
            key = node.slice.value
            base = node.value
            via_vars = (
                isinstance(base, ast.Call) and isinstance(base.func, ast.Name)
                and base.func.id == "vars"
            )  # fmt: skip
            via_dict = isinstance(base, ast.Attribute) and base.attr == "__dict__"
            if (via_vars or via_dict) and isinstance(key, str) and _private(key):
                bad.append(f"{rel}:{node.lineno}: {ast.unparse(node)}")
    return bad


def _chain(node: ast.AST) -> tuple[ast.AST, list[str]]:
    """The root of an attribute chain (``sim`` of ``sim.state.vx``) and its attributes."""
    attrs = []
    while isinstance(node, ast.Attribute):
        attrs.append(node.attr)
        node = node.value
    return node, attrs[::-1]


def field_write_violations(
    rel: str, source: str, listed_writes: dict | None = None
) -> list[str]:
    """Writes to another object's fields: ``obj.attr = ...`` with obj not self/cls (or through
    self, ``self.part.attr = ...``), into the arrays of another object's data
    (``sim.state.vx[i] = ...``), or by ``object.__setattr__(obj, ...)``, unless a public setter
    or listed (``listed_writes``, by default :data:`FIELD_WRITES`)."""
    listed_writes = FIELD_WRITES if listed_writes is None else listed_writes
    bad = []
    for node in ast.walk(ast.parse(source)):
        if (
            isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and node.func.attr == "__setattr__" and isinstance(node.func.value, ast.Name)
            and node.func.value.id == "object" and node.args
            and not (isinstance(node.args[0], ast.Name) and node.args[0].id in ("self", "cls"))
        ):  # fmt: skip
            bad.append(f"{rel}:{node.lineno}: writes through {ast.unparse(node.func)}")
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
            targets = [node.target]
        else:
            continue
        for target in targets:
            for t in ast.walk(target):
                if isinstance(t, ast.Subscript) and isinstance(t.ctx, ast.Store):
                    root, attrs = _chain(t.value)
                    theirs = not (isinstance(root, ast.Name) and root.id in ("self", "cls"))
                    name = ast.unparse(t.value)
                    if theirs and DATA_PARTS & set(attrs) and (rel, name) not in listed_writes:
                        bad.append(f"{rel}:{node.lineno}: writes into {name}")
                    continue
                if not (isinstance(t, ast.Attribute) and isinstance(t.ctx, ast.Store)):
                    continue
                own = isinstance(t.value, ast.Name) and t.value.id in ("self", "cls")
                dunder = t.attr.startswith("__") and t.attr.endswith("__")
                listed = (rel, t.attr) in listed_writes or (rel, "*") in listed_writes
                if own or dunder or t.attr in PUBLIC_SETTERS or listed:
                    continue
                bad.append(f"{rel}:{node.lineno}: writes {ast.unparse(t)}")
    return bad


def string_import_violations(rel: str, source: str, public: set[str] | None = None) -> list[str]:
    """Modules imported by a string (``importlib.import_module("...")``, ``__import__``): a
    private one anywhere; with ``public`` (the upper floors) an inner dem_core module too."""
    bad = []
    for node in ast.walk(ast.parse(source)):
        if not (isinstance(node, ast.Call) and node.args):
            continue
        func = node.func
        named = (isinstance(func, ast.Attribute) and func.attr == "import_module") or (
            isinstance(func, ast.Name) and func.id in ("import_module", "__import__"))
        arg = node.args[0]
        if not (named and isinstance(arg, ast.Constant) and isinstance(arg.value, str)):
            continue
        module = arg.value
        if any(_private(p) for p in module.split(".")) and _is_project(module, 0):
            bad.append(f"{rel}:{node.lineno}: imports the private module {module} by string")
        elif public is not None and module.split(".")[0] == "dem_core" and _is_module_file(
                module) and module not in public | FACADE_EXCEPTIONS.get(rel, set()):
            bad.append(f"{rel}:{node.lineno}: imports the inner module {module} by string")
    return bad


def package_attribute_violations(rel: str, source: str, public: set[str]) -> list[str]:
    """Inner dem_core modules reached as attributes of a package (``dem_core.engine.integrator``
    after ``import dem_core``, ``engine.integrator`` after ``from dem_core import engine``)."""
    tree = ast.parse(source)
    roots: dict[str, str] = {}  # local name -> the dem_core package it is
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "dem_core":
                    roots[a.asname or "dem_core"] = a.name if a.asname else "dem_core"
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] != "dem_core":
                continue
            for a in node.names:
                dotted = f"{node.module}.{a.name}"
                if (ROOT / Path(*dotted.split("."))).is_dir():  # a part, not a module
                    roots[a.asname or a.name] = dotted
    allowed = public | FACADE_EXCEPTIONS.get(rel, set())
    bad: dict[tuple[int, str], str] = {}
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute):
            continue
        root, attrs = _chain(node)
        if not (isinstance(root, ast.Name) and root.id in roots):
            continue
        parts = [*roots[root.id].split("."), *attrs]
        for k in range(2, len(parts) + 1):
            module = ".".join(parts[:k])
            if _is_module_file(module):
                if module not in allowed:
                    bad[(node.lineno, module)] = f"{rel}:{node.lineno}: reaches {module}"
                break
    return sorted(bad.values())


def third_party_private_violations(path: Path, source: str) -> list[str]:
    """``self._name`` in a class derived from another library's class, where that class (or a
    base of it) uses ``self._name`` itself: a private name of the other library."""
    import importlib
    import inspect

    rel = path.relative_to(ROOT).as_posix()
    tree = ast.parse(source)
    module = importlib.import_module(_module_name(path))
    bad = []
    for cls_node in [n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)]:
        cls = getattr(module, cls_node.name, None)
        if not isinstance(cls, type):
            continue
        foreign = [b for b in cls.__mro__[1:] if b.__module__.split(".")[0] not in PACKAGES
                   and b.__module__ != "builtins"]  # fmt: skip
        texts = []
        for base in foreign:
            try:
                texts.append(inspect.getsource(base))
            except (OSError, TypeError):
                continue
        names = {
            n.attr for n in ast.walk(cls_node)
            if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name)
            and n.value.id == "self" and _private(n.attr)
        }  # fmt: skip
        for name in sorted(names - {attr for (where, attr) in THIRD_PARTY if where == rel}):
            if any(f"self.{name}" in text or f"def {name}(" in text for text in texts):
                bad.append(f"{rel}: {cls_node.name} uses {name}, a private name of a base class")
    return bad


@pytest.mark.parametrize("package", PACKAGES)
def test_imports_go_down_the_floors(package: str) -> None:
    bad = [
        v for path in _files(package)
        for v in import_direction_violations(path.relative_to(ROOT).as_posix(), path.read_text())
    ]  # fmt: skip
    assert not bad, "imports of an upper floor:\n" + "\n".join(bad)


def _run_time_imports(path: Path, source: str | None = None) -> set[str]:
    """The project modules one file of dem_core or agents imports at run time, as dotted names
    (relative imports resolved; ``if TYPE_CHECKING:`` blocks skipped: annotations only)."""
    tree = ast.parse(path.read_text() if source is None else source)
    typing_only = {
        id(sub) for node in ast.walk(tree)
        if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING"
        for sub in ast.walk(node)
    }  # fmt: skip
    package = _module_name(path) if path.name == "__init__.py" else _module_name(path.parent)
    out = set()
    for node in ast.walk(tree):
        if id(node) in typing_only or not isinstance(node, ast.ImportFrom):
            continue
        if node.level:
            base = package.split(".")[: len(package.split(".")) - node.level + 1]
            module = ".".join([*base, *([node.module] if node.module else [])])
        elif (node.module or "").split(".")[0] in PACKAGES:
            module = node.module
        else:
            continue
        for alias in node.names:  # ``from . import h5md``: the module h5md
            if _is_module_file(f"{module}.{alias.name}"):
                out.add(f"{module}.{alias.name}")
            elif _is_module_file(module):
                out.add(module)
    return out - {_module_name(path)}


def test_dem_core_modules_import_one_another_without_a_cycle() -> None:
    graph = {
        _module_name(p): {d for d in _run_time_imports(p) if d.startswith("dem_core.")}
        for p in _files("dem_core") if p.name != "__init__.py"
    }  # fmt: skip  (the facade and the parts' __init__ import nothing that imports them back)
    cycles = []
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == 1:
                cycles.append(" -> ".join([*trail[trail.index(dep):], dep]))
            elif dep not in state:
                visit(dep, [*trail, dep])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycles, "import cycles inside dem_core:\n" + "\n".join(cycles)


def _part_order_violations(
    package: str, parts: tuple[str, ...], files: list[tuple[Path, str | None]] | None = None
) -> list[str]:
    """Imports of a later part by a module of ``package`` (parts in order of dependence); a
    module outside every part (``agents/cli.py``) may import any part. ``files``: (path, source)
    pairs instead of the package's files on disk."""
    rank = {f"{package}.{part}": k for k, part in enumerate(parts)}

    def part_of(module: str) -> str | None:
        return next((p for p in rank if module == p or module.startswith(p + ".")), None)

    bad = []
    for path, source in files if files is not None else [(p, None) for p in _files(package)]:
        own = part_of(_module_name(path))
        if own is None:
            continue
        for dep in sorted(_run_time_imports(path, source)):
            theirs = part_of(dep)
            if theirs is not None and rank[theirs] > rank[own]:
                bad.append(f"{path.relative_to(ROOT)}: {own} imports {dep} (a later part)")
    return bad


def test_dem_core_parts_are_its_folders_in_order_of_dependence() -> None:
    import dem_core

    listed = {f"dem_core.{part}.{m}" for part, mods in dem_core.LAYERS for m in mods}
    found = {_module_name(p) for p in _files("dem_core") if p.name != "__init__.py"}
    assert listed == found, f"LAYERS and the folders differ: {sorted(listed ^ found)}"
    assert not list((ROOT / "dem_core").glob("[!_]*.py")), "every module lies in a part"
    bad = _part_order_violations("dem_core", tuple(part for part, _ in dem_core.LAYERS))
    assert not bad, "imports of a later part:\n" + "\n".join(bad)


def test_agents_parts_depend_only_on_the_parts_above() -> None:
    import agents

    folders = {p.parent.name for p in _files("agents") if p.parent != ROOT / "agents"}
    assert set(agents.PARTS) == folders
    bad = _part_order_violations("agents", agents.PARTS)
    assert not bad, "imports of a later part:\n" + "\n".join(bad)


def test_the_part_order_check_catches_a_later_part() -> None:
    import dem_core

    parts = tuple(p for p, _ in dem_core.LAYERS)
    probe = ROOT / "dem_core" / "physics" / "probe.py"  # not written: its source is given
    later = "from ..engine.simulation import Simulation\nfrom . import contact\n"
    assert _part_order_violations("dem_core", parts, [(probe, later)]) == [
        "dem_core/physics/probe.py: dem_core.physics imports dem_core.engine.simulation "
        "(a later part)"
    ]
    earlier = "from ..support.jit import njit\nfrom .contact import normal_force\n"
    assert _part_order_violations("dem_core", parts, [(probe, earlier)]) == []


@pytest.mark.parametrize("package", ["undulate_env", "agents"])
def test_upper_floors_import_the_public_facade(package: str) -> None:
    import dem_core

    public = set(dem_core.PUBLIC_MODULES)
    bad = [
        v for path in _files(package)
        for v in facade_violations(path.relative_to(ROOT).as_posix(), path.read_text(), public)
    ]  # fmt: skip
    assert not bad, "inner dem_core modules imported by an upper floor:\n" + "\n".join(bad)


def test_public_modules_exist_and_are_documented() -> None:
    import dem_core

    for name in dem_core.PUBLIC_MODULES:
        module = __import__(name, fromlist=["__doc__"])
        assert module.__doc__, f"{name}: a public module needs a docstring"


@pytest.mark.parametrize("package", PACKAGES)
def test_no_private_names_in_strings(package: str) -> None:
    bad = [
        v for path in _files(package)
        for v in string_access_violations(path.relative_to(ROOT).as_posix(), path.read_text())
    ]  # fmt: skip
    assert not bad, "private names reached through strings:\n" + "\n".join(bad)


@pytest.mark.parametrize("package", ["undulate_env", "agents", "benchmarks"])
def test_upper_floors_write_only_their_own_fields(package: str) -> None:
    bad = [
        v for path in _files(package)
        for v in field_write_violations(path.relative_to(ROOT).as_posix(), path.read_text())
    ]  # fmt: skip
    assert not bad, "writes to another object's fields:\n" + "\n".join(bad)


def test_dem_core_writes_only_its_listed_fields() -> None:
    bad = [
        v for path in _files("dem_core")
        for v in field_write_violations(path.relative_to(ROOT).as_posix(), path.read_text(),
                                        DEM_CORE_FIELD_WRITES)
    ]  # fmt: skip
    assert not bad, "dem_core writes to another object's fields:\n" + "\n".join(bad)


@pytest.mark.parametrize("package", PACKAGES)
def test_modules_imported_by_string_are_public(package: str) -> None:
    import dem_core

    public = set(dem_core.PUBLIC_MODULES) if package in ("undulate_env", "agents") else None
    bad = [
        v for path in _files(package)
        for v in string_import_violations(path.relative_to(ROOT).as_posix(), path.read_text(),
                                          public)
    ]  # fmt: skip
    assert not bad, "modules imported by a string:\n" + "\n".join(bad)


@pytest.mark.parametrize("package", ["undulate_env", "agents"])
def test_upper_floors_reach_no_inner_module_through_a_package(package: str) -> None:
    import dem_core

    public = set(dem_core.PUBLIC_MODULES)
    bad = [
        v for path in _files(package)
        for v in package_attribute_violations(path.relative_to(ROOT).as_posix(),
                                              path.read_text(), public)
    ]  # fmt: skip
    assert not bad, "inner modules reached as package attributes:\n" + "\n".join(bad)


@pytest.mark.parametrize("package", ["undulate_env", "agents"])
def test_no_private_names_of_third_party_base_classes(package: str) -> None:
    bad = [v for path in _files(package) for v in third_party_private_violations(path,
                                                                               path.read_text())]
    assert not bad, "private names of other libraries' classes:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    ("check", "rel", "code"),
    [
        ("direction", "dem_core/x.py", "import gymnasium\n"),
        ("direction", "dem_core/x.py", "def f():\n    from agents import metrics\n"),
        ("direction", "undulate_env/x.py", "from agents.sweeps.run import RunSpec\n"),
        ("facade", "undulate_env/x.py", "from dem_core.engine.integrator import OK\n"),
        ("facade", "agents/x.py", "import dem_core.physics.neighbors\n"),
        ("facade", "agents/x.py", "from dem_core.engine import integrator\n"),
        ("strings", "agents/x.py", "getattr(sim, '_work')\n"),
        ("strings", "agents/x.py", "setattr(venv, '_seeds', [1])\n"),
        ("strings", "agents/x.py", "vars(sim)['_work']\n"),
        ("strings", "agents/x.py", "sim.__dict__['_work']\n"),
        ("writes", "agents/x.py", "system.dt = 1e-6\n"),
        ("writes", "agents/x.py", "sim.system.basal_rule = 'stop'\n"),
        ("writes", "undulate_env/x.py", "class A:\n    def f(self):\n        self.ep.n = 3\n"),
        ("writes", "agents/x.py", "sim.state.vx[3] = 0.1\n"),
        ("writes", "agents/x.py", "env.sim.system.bodies.radius[:] *= 2\n"),
        ("writes", "agents/x.py", "object.__setattr__(spec, 'F0', 2.0)\n"),
        ("writes", "dem_core/engine/x.py", "sim.system.dt = -1e-6\n"),
        ("by_string", "agents/x.py", "import importlib\nimportlib.import_module('dem_core.engine"
         ".integrator')\n"),
        ("by_string", "benchmarks/x.py", "__import__('dem_core.support._x')\n"),
        ("package", "agents/x.py", "import dem_core\ndem_core.engine.integrator.OK\n"),
        ("package", "agents/x.py", "import dem_core as dc\nk = dc.physics.contact\n"),
        ("package", "agents/x.py", "from dem_core import engine\nengine.integrator.advance\n"),
    ],
)
def test_the_architecture_checks_catch(check: str, rel: str, code: str) -> None:
    import dem_core

    public = set(dem_core.PUBLIC_MODULES)
    upper = rel.split("/")[0] in ("undulate_env", "agents")
    found = {
        "direction": lambda: import_direction_violations(rel, code),
        "facade": lambda: facade_violations(rel, code, public),
        "strings": lambda: string_access_violations(rel, code),
        "writes": lambda: field_write_violations(
            rel, code, DEM_CORE_FIELD_WRITES if rel.startswith("dem_core") else None),
        "by_string": lambda: string_import_violations(rel, code, public if upper else None),
        "package": lambda: package_attribute_violations(rel, code, public),
    }[check]()
    assert found


def test_the_architecture_checks_allow_public_use() -> None:
    import dem_core

    code = (
        "import dem_core\nfrom dem_core import Simulation\nfrom dem_core.engine.kernel import OK\n"
        "from dem_core.measurement import observables as obs\ngetattr(sim, 'state')\n"
        "class A:\n    def f(self):\n        self.x = 1\n        sim.strips = 2\n"
    )
    public = set(dem_core.PUBLIC_MODULES)
    assert facade_violations("agents/x.py", code, public) == []
    assert import_direction_violations("agents/x.py", code) == []
    assert string_access_violations("agents/x.py", code) == []
    assert field_write_violations("agents/x.py", code) == []
    more = (
        "import dem_core\nimport importlib\nfrom dem_core import measurement\n"
        "dem_core.measurement.observables.N_SECTORS\nmeasurement.observables.NEAR_RADIUS\n"
        "dem_core.Simulation\nimportlib.import_module('dem_core.engine.kernel')\n"
        "out[3] = 1.0\nf.attrs['x'] = 1\nobject.__setattr__(self, 'x', 1)\n"
    )
    assert package_attribute_violations("agents/x.py", more, public) == []
    assert string_import_violations("agents/x.py", more, public) == []
    assert field_write_violations("agents/x.py", more) == []


def test_the_third_party_check_catches_a_base_class_private(tmp_path, monkeypatch) -> None:
    pkg = ROOT / "undulate_env"
    source = (
        "import argparse\n"
        "class P(argparse.ArgumentParser):\n    def f(self):\n        return self._actions\n"
        "class Q(argparse.ArgumentParser):\n    def f(self):\n        return self._mine\n"
    )
    module = type(sys)("undulate_env._layering_probe")
    exec(compile(source, "probe", "exec"), module.__dict__)
    monkeypatch.setitem(sys.modules, "undulate_env._layering_probe", module)
    found = third_party_private_violations(pkg / "_layering_probe.py", source)
    assert found == [
        "undulate_env/_layering_probe.py: P uses _actions, a private name of a base class"
    ]
