"""The CSV tables of the studies and the guards of the report commands: committed tables and
figures are never replaced by less.

:func:`read_rows`, :func:`append_rows` and :func:`replace_rows` read and rewrite a study's CSV
(atomically, a row keyed like an old one replacing it), for the evaluation, search and report
commands alike.

``undulate basal-study --plots-only`` or ``undulate reproduce --plots-only`` pointed at a missing
or empty run folder would otherwise redraw every committed figure with empty panels and rewrite
the summary tables with a header only. These checks run before anything is written.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from dem_core.support.files import write_text_atomic


class ReplaceError(ValueError):
    """A report would replace committed outputs with fewer rows or empty panels."""


def read_rows(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """The rows of the CSV at ``path`` as dicts of strings ([] if it does not exist)."""
    p = Path(path)
    if not p.exists():
        return []
    with open(p, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def data_rows(path: Path) -> int:
    """Data rows of a CSV file (its header excluded); 0 if it does not exist."""
    if not path.is_file():
        return 0
    with open(path, newline="", encoding="utf-8") as f:
        return max(sum(1 for _ in csv.reader(f)) - 1, 0)


def require_runs(runs: Path, names: Iterable[str]) -> None:
    """Refuse a run folder without run files for any of the sweeps ``names``."""
    names = list(names)
    empty = [n for n in names if not any((runs / n).glob("*.h5"))]
    if empty:
        raise ReplaceError(
            f"--runs {runs}: no run files (*.h5) for {', '.join(empty)}; nothing to draw "
            "(run the study first, or give the folder that holds its runs)"
        )


def refuse_fewer_rows(path: Path, n_new: int) -> None:
    """Refuse to replace the table ``path`` with one of fewer rows (or none)."""
    n_old = data_rows(path)
    if n_new == 0 or n_new < n_old:
        raise ReplaceError(
            f"{path}: would be replaced by {n_new} row(s) instead of {n_old}; refusing (its "
            "figures would lose panels too): give another --docs folder for a partial report"
        )


def refuse_a_partial_report(
    out: str | os.PathLike[str], committed: str | os.PathLike[str],
    sources: Sequence[tuple[str | os.PathLike[str], str | os.PathLike[str]]],
) -> None:  # fmt: skip
    """Refuse to rewrite the committed report ``committed`` (its tables and figures) from CSVs of
    fewer rows than the committed ones it is made from: ``sources`` pairs each CSV given with
    its committed one. ``report --csv one_row.csv`` would otherwise replace the committed report
    by a one-row one. A report written elsewhere (``out``) replaces no committed table."""
    if Path(out).resolve() != Path(committed).resolve():
        return
    for given, base in sources:
        n_new, n_old = data_rows(Path(given)), data_rows(Path(base))
        if n_new < n_old:
            raise ReplaceError(
                f"{out}: the committed report is made from {base} ({n_old} rows); {given} has "
                f"{n_new}; refusing (its tables and figures would lose rows): give another "
                "output for a partial report"
            )


def replace_rows(
    path: str | os.PathLike[str],
    existing: Iterable[Mapping[str, Any]],
    rows: Sequence[Mapping[str, Any]],
    fields: Sequence[str],
    key: Callable[[Mapping[str, Any]], Any],
) -> None:
    """Rewrite the CSV at ``path`` atomically: the ``existing`` rows whose ``key`` no new row
    has, then ``rows`` (a row with the key of an old one replaces it); None is written empty."""
    new = {key(r) for r in rows}
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(fields), extrasaction="ignore")
    w.writeheader()
    for r in [*(r for r in existing if key(r) not in new), *rows]:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in fields})
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, buf.getvalue())


def append_rows(
    path: str | os.PathLike[str],
    rows: Sequence[Mapping[str, Any]],
    fields: Sequence[str],
    key: Callable[[Mapping[str, Any]], Any],
) -> None:
    """Add ``rows`` to the CSV at ``path`` (rewritten atomically; a row with the ``key`` of an
    old one replaces it)."""
    replace_rows(path, read_rows(path), rows, fields, key)


__all__ = [
    "ReplaceError",
    "append_rows",
    "data_rows",
    "read_rows",
    "refuse_a_partial_report",
    "refuse_fewer_rows",
    "replace_rows",
    "require_runs",
]
