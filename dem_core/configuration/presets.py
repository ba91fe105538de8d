"""The configuration files that ship with the package, found by name from any folder.

The repository's ``configs/`` folder is installed as the package ``undulate_configs`` (see
``pyproject.toml``) and read here with :mod:`importlib.resources`, so that
``load_config("paper")``, ``undulate sweep quick`` and ``undulate train study_frequency`` work
from any folder after a plain ``pip install .``. Three kinds of file, each in its own folder:

* ``preset``: simulation configurations (``paper``, ``small``), ``configs/*.yaml``;
* ``sweep``: sweep definitions, ``configs/sweeps/**.yaml`` (``quick``, ``paper``, ``basal/long``);
* ``train``: training configurations (PPO, SAC, TQC), ``configs/ppo/*.yaml`` (``smoke``,
  ``study_angle``, ``tqc_unknown_medium``).

A name is the file's path below its folder without ``.yaml``; ``-`` and ``_`` are interchangeable.
:func:`resolve` is the one place where a command-line or API argument becomes a file.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

#: The installed name of the repository's ``configs/`` folder (a generic ``configs`` would clash).
PACKAGE = "undulate_configs"

#: kind -> folder below the package
KINDS: dict[str, str] = {"preset": "", "sweep": "sweeps", "train": "ppo"}

_SUFFIXES = (".yaml", ".yml")


class PresetError(ValueError):
    """A name that is neither an existing file nor a bundled configuration."""


def bundled_root() -> Path:
    """The folder of the bundled configuration files (installed, editable or a bare checkout)."""
    try:
        root = resources.files(PACKAGE)
    except ModuleNotFoundError:  # a checkout used without installing: configs/ beside dem_core
        return Path(__file__).resolve().parents[2] / "configs"
    # The package is a plain folder on disk in every supported install (wheel, editable).
    return Path(os.fspath(root))


def _folder(kind: str) -> Path:
    if kind not in KINDS:
        raise PresetError(f"kind: got {kind!r}; must be one of {', '.join(KINDS)}")
    sub = KINDS[kind]
    return bundled_root() / sub if sub else bundled_root()


def names(kind: str) -> list[str]:
    """The bundled names of ``kind``, sorted (``basal/long`` for a file in a sub-folder)."""
    folder = _folder(kind)
    if not folder.is_dir():
        return []
    pattern = "*.yaml" if kind == "preset" else "**/*.yaml"
    return sorted(p.relative_to(folder).with_suffix("").as_posix() for p in folder.glob(pattern))


def bundled(name: str, kind: str) -> Path | None:
    """The bundled file called ``name`` (``-`` or ``_`` alike), or None."""
    folder = _folder(kind)
    wanted = name.removesuffix(".yaml").removesuffix(".yml").replace("-", "_")
    for known in names(kind):
        if known.replace("-", "_") == wanted:
            return folder / f"{known}.yaml"
    return None


def resolve(source: str | os.PathLike[str], kind: str) -> Path:
    """The file that ``source`` names: a bundled name or a local path.

    A preset name (no ``.yaml``, no folder) is always the bundled preset, so
    ``load_config("paper")`` never depends on the current folder; a sweep or training argument
    is a local file when one exists at that path, else a bundled name. Raises
    :class:`PresetError` naming the argument and the bundled names.
    """
    text = os.fspath(source)
    path = Path(text)
    is_name = text != "" and path.suffix not in _SUFFIXES
    if kind == "preset":
        if not is_name or "/" in text or os.sep in text:
            return path  # a path: the caller reads it and reports a missing file as such
    elif path.is_file():
        return path
    found = bundled(text, kind) if is_name else None
    if found is not None:
        return found
    what = {"preset": "preset", "sweep": "sweep", "train": "training config"}[kind]
    available = ", ".join(names(kind)) or "(none found)"
    problem = "not a bundled name nor a file" if is_name else "no such file"
    raise PresetError(f"{what}: got {text!r}; {problem}; available {what}s: {available}")


__all__ = ["KINDS", "PACKAGE", "PresetError", "bundled", "bundled_root", "names", "resolve"]
