"""The code version every output records: one function, one answer.

:func:`code_version` is ``__version__`` (the package version) plus, when the package runs from a
git checkout, the commit and a ``.dirty`` flag for uncommitted changes to tracked files:
``0.1.0+g1a2b3c4d5e6f.dirty``. Snapshots, trajectories, run files, sweep summaries and the demo all
write this string, so two outputs with the same string were made by the same code.
"""

from __future__ import annotations

import functools
import re
import subprocess
from importlib import metadata
from pathlib import Path

# The checkout that holds this package: dem_core/ sits at the top level of the repository
# (this file is dem_core/support/version.py).
_ROOT = Path(__file__).resolve().parents[2]
_DISTRIBUTION = "undulate"


def _package_version() -> str:
    """The version in ``pyproject.toml``, the one source: read from the checkout's file when
    the package runs from its source tree (an editable install stays current), else from the
    installed distribution's metadata."""
    pyproject = _ROOT / "pyproject.toml"
    if pyproject.is_file():
        text = pyproject.read_text(encoding="utf-8")
        project = re.search(r"^\[project\]\s*$(.*?)(?=^\[|\Z)", text, re.M | re.S)
        if project is not None:
            found = re.search(r'^version\s*=\s*"([^"]+)"', project.group(1), re.M)
            if found is not None and re.search(rf'^name\s*=\s*"{_DISTRIBUTION}"',
                                               project.group(1), re.M):  # fmt: skip
                return found.group(1)
    try:
        return metadata.version(_DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return "0+unknown"


__version__ = _package_version()


def _git(*args: str) -> str:
    return subprocess.run(
        ["git", *args], cwd=_ROOT, capture_output=True, text=True, timeout=5, check=True
    ).stdout.strip()


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """``__version__``, plus ``+g<commit>`` (and ``.dirty``) when run from a git checkout.

    The git part is added only when the repository's top level is the folder that holds
    ``dem_core``: an installed copy inside some other repository (a virtualenv in a project
    folder) must not report that repository's commit. Computed once per process.
    """
    try:
        if Path(_git("rev-parse", "--show-toplevel")).resolve() != _ROOT:
            return __version__
        sha = _git("rev-parse", "--short=12", "HEAD")
        dirty = _git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return __version__
    return f"{__version__}+g{sha}{'.dirty' if dirty else ''}"


__all__ = ["__version__", "code_version"]
