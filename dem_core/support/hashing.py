"""Canonical JSON and content hashes: how outputs prove they are intact and what they hold.

* :func:`to_json`: sorted keys, no spaces, floats by ``repr`` (so they round-trip exactly); the
  form in which dicts are stored in HDF5 attributes and hashed into keys.
* :func:`json_hash`: SHA-256 of that JSON (cache keys of packings, keys of sweep runs).
* :func:`content_hash`: SHA-256 over named arrays (name, dtype, shape, bytes, by sorted name) and
  optional JSON scalars; snapshots and run files store it and check it on load, so a file damaged
  after it was written (truncated, bytes overwritten) is detected instead of silently used.

The byte layout of both hashes is fixed: files written by earlier versions must still verify.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (set, frozenset)):
        return sorted(value)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def to_json(value: Any) -> str:
    """Canonical JSON (sorted keys, no spaces; floats by repr, so they round-trip exactly)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=_json_default)


def json_hash(value: Any) -> str:
    """SHA-256 (hex) of :func:`to_json` of ``value``."""
    return hashlib.sha256(to_json(value).encode()).hexdigest()


def content_hash(*groups: Mapping[str, np.ndarray], scalars: Any = None) -> str:
    """SHA-256 (hex) over groups of named arrays and, optionally, JSON-able scalars.

    Each array contributes ``"{name}|{dtype}|{shape}|"`` and its C-order bytes, in sorted name
    order within its group. With several groups each name is prefixed by the group's index
    (``"0|name"``), so the same name in two groups cannot be confused; with one group it is not.
    ``scalars`` (if given) are appended as canonical JSON.
    """
    h = hashlib.sha256()
    for g, arrays in enumerate(groups):
        prefix = f"{g}|" if len(groups) > 1 else ""
        for name in sorted(arrays):
            a = np.ascontiguousarray(arrays[name])
            h.update(f"{prefix}{name}|{a.dtype.str}|{a.shape}|".encode())
            h.update(a.tobytes())
    if scalars is not None:
        h.update(to_json(scalars).encode())
    return h.hexdigest()


__all__ = ["content_hash", "json_hash", "to_json"]
