"""Argument checking shared by the ``undulate`` sub-commands.

Every option is validated by argparse before any work starts, and a bad value ends the command
with one line on stderr naming the option and the accepted range (exit code 2), not a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from typing import NoReturn

from dem_core.support.files import is_write_error, write_error_line, write_errors_as_exceptions
from dem_core.support.validation import parse_number

from .outputs import refuse_a_partial_report


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (``prog: message (see --help)``), exit 2.

    argparse prints the whole usage block before the message; with many options that buries the
    one line that matters.
    """

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def number(
    lo: float | None = None,
    *,
    lo_open: bool = False,
    hi: float | None = None,
    unit: str = "",
) -> Callable[[str], float]:
    """An argparse ``type``: a finite float in [lo, hi] (``lo_open``: lo excluded)."""
    unit_text = f" ({unit})" if unit else ""

    def parse(text: str) -> float:
        value, problem = parse_number(text, lo, hi, lo_open=lo_open)
        if problem is not None:
            raise argparse.ArgumentTypeError(f"got {text!r}; {problem}{unit_text}")
        return value

    parse.__name__ = "number"  # argparse names the type in some messages
    return parse


def integer(lo: int | None = 0, hi: int | None = None) -> Callable[[str], int]:
    """An argparse ``type``: an integer >= lo (and <= hi)."""
    if hi is not None:
        need = f"an integer in [{lo}, {hi}]" if lo is not None else f"an integer <= {hi}"
    else:
        need = "an integer" + ("" if lo is None else f" >= {lo}")

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"got {text!r}; must be {need}") from None
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"got {text!r}; must be {need}")
        return value

    parse.__name__ = "integer"
    return parse


def undocumented_options(parser: argparse.ArgumentParser) -> list[str]:
    """Options (of ``parser`` and its sub-parsers) that have no help text."""
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                missing += [f"{name} {m}" for m in undocumented_options(sub)]
            continue
        if action.help is None and not isinstance(action, argparse._HelpAction):
            missing.append(action.option_strings[0] if action.option_strings else action.dest)
    return missing


#: The OSErrors of a path given on the command line that is missing or of the wrong kind: one line
#: and exit 2, as a bad option; any other OSError is a bug or the system's and propagates.
PATH_ERRORS = (FileNotFoundError, NotADirectoryError, IsADirectoryError)


def run_with_one_line_errors(
    prog: str, run: Callable[[], int], expected: tuple[type[Exception], ...] = (ValueError,)
) -> int:
    """``run()``, its failures as one line on stderr, ``prog: message``, instead of a traceback.

    A failed write (a full disk, a size limit, a read-only place: :func:`is_write_error`) exits 1
    naming the file; a missing or wrong-kind path (:data:`PATH_ERRORS`) and the ``expected``
    errors (a bad value found while working) exit 2. A file-size limit is made an error at the
    write that hits it, so that it is reported too instead of killing the process.
    """
    write_errors_as_exceptions()
    try:
        return run()
    except OSError as exc:
        if is_write_error(exc):
            print(f"{prog}: a write failed: {write_error_line(exc)}", file=sys.stderr)
            return 1
        if not isinstance(exc, PATH_ERRORS):
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"{prog}: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except expected as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2


def run_report(
    prog: str, out: str | os.PathLike[str], committed: str | os.PathLike[str],
    sources: Sequence[tuple[str | os.PathLike[str], str | os.PathLike[str]]],
    write: Callable[[], object],
) -> int:  # fmt: skip
    """A study's ``report`` command: ``write()`` the report to ``out`` and say so, unless it
    would rewrite the ``committed`` one from CSVs of fewer rows (:func:`refuse_a_partial_report`,
    ``sources`` as there); errors as one line (:func:`run_with_one_line_errors`)."""

    def run() -> int:
        refuse_a_partial_report(out, committed, sources)
        write()
        print(f"wrote {out}")
        return 0

    return run_with_one_line_errors(prog, run)


__all__ = [
    "PATH_ERRORS",
    "OneLineParser",
    "integer",
    "number",
    "run_report",
    "run_with_one_line_errors",
    "undocumented_options",
]
