"""The one numeric check behind every user-facing number: config files
(``dem_core.configuration.config``), the env's keywords (``undulate_env.task``) and the command line
(``agents.common.cli_args``).

:func:`requirement` words an accepted range the same way everywhere ("must be > 0", "must be in
[0, 1)"), and :func:`parse_number` turns a value into a finite float within it or says what is
wrong. Each layer wraps the answer in its own error (``ConfigError`` with the dotted field,
``ValueError`` with the keyword, argparse's error with the option), so the messages name the field
in that layer's words and the range in the same words.
"""

from __future__ import annotations

import math
from typing import Any


def requirement(
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> str:
    """The accepted range in words: ``"must be in [lo, hi)"``, ``"must be > lo"``, ...."""
    if lo is not None and hi is not None:
        return f"must be in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"must be {'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f"must be {'<' if hi_open else '<='} {hi:g}"
    return "must be a finite number"


def parse_number(
    value: Any,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> tuple[float | None, str | None]:
    """``(number, None)`` for a finite float in the range, else ``(None, what is wrong)``.

    Ints, floats and numeric strings are accepted (not bools). The problem is one of
    ``"expected a number (float); <requirement>"``, ``"must be finite; <requirement>"`` or the
    requirement itself.
    """
    need = requirement(lo, hi, lo_open=lo_open, hi_open=hi_open)
    if isinstance(value, bool):
        return None, f"expected a number (float); {need}"
    try:
        number = float(value.strip() if isinstance(value, str) else value)
    except (TypeError, ValueError):
        return None, f"expected a number (float); {need}"
    if not math.isfinite(number):
        return None, "must be finite" if lo is None and hi is None else f"must be finite; {need}"
    if lo is not None and (number <= lo if lo_open else number < lo):
        return None, need
    if hi is not None and (number >= hi if hi_open else number > hi):
        return None, need
    return number, None
