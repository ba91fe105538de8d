"""No function in ``dem_core/`` or ``undulate_env/`` takes more than 16 parameters: the kernels
pass the bundles of :mod:`dem_core.engine.kernel` (and small tuples) instead of long argument
lists."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("dem_core", "undulate_env")
MAX_PARAMETERS = 16


def parameter_counts(source: str, name: str = "<source>") -> list[tuple[int, str]]:
    """``(count, "name:line function")`` of every function in ``source``; ``self``/``cls`` are
    not counted, ``*args`` and ``**kwargs`` count one each."""
    rows = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            a = node.args
            positional = [*a.posonlyargs, *a.args]
            count = len(positional) + len(a.kwonlyargs) + (a.vararg is not None)
            count += a.kwarg is not None
            if positional and positional[0].arg in ("self", "cls"):
                count -= 1
            label = getattr(node, "name", "<lambda>")
            rows.append((count, f"{name}:{node.lineno} {label}"))
    return rows


def test_no_function_takes_more_than_16_parameters() -> None:
    too_many = [
        f"{where} takes {count}"
        for package in PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
        for count, where in parameter_counts(path.read_text(), path.relative_to(ROOT).as_posix())
        if count > MAX_PARAMETERS
    ]
    assert not too_many, "functions with more than 16 parameters:\n" + "\n".join(too_many)


def test_the_count_sees_every_kind_of_parameter() -> None:
    code = (
        "def f(a, /, b, *c, d, **e): pass\n"
        "class K:\n    def m(self, a, b): pass\n"
        + "def g(" + ", ".join(f"p{k}" for k in range(17)) + "): pass\n"
    )  # fmt: skip
    counts = sorted(c for c, _ in parameter_counts(code))
    assert counts == [2, 5, 17]
