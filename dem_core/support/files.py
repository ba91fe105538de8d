"""Atomic file writes: the one rule every writer in the package follows.

A file is built under a temporary name in the *same folder* as its target (so the final rename
stays on one filesystem and is atomic), fsynced, renamed onto the target with :func:`os.replace`,
and the folder is fsynced so the rename itself survives a power cut. On any exception (including
KeyboardInterrupt) the temporary file is deleted and a previous file at the target is left as it
was. A reader therefore sees either the old file or the complete new one, never half of one.

Temporary names are ``.{name}.tmp-{host}-{pid}-{token}``: the host and the process id say whose
file it is, so a cleanup running on a shared folder (a sweep resumed on another cluster node)
removes only the leftovers of dead processes *on its own host* (:func:`clean_temp_files`) and never
a file another machine is still writing.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import re
import secrets
import socket
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

PathLike = str | os.PathLike[str]

_HOST_CHARS = re.compile(r"[^A-Za-z0-9._-]+")
# The pid and the 8-hex token are the last two dash-separated fields, so a host name that itself
# contains dashes still splits unambiguously.
_TEMP_RE = re.compile(
    r"^\.(?P<name>.+)\.tmp-(?P<host>[A-Za-z0-9._-]+)-(?P<pid>\d+)-(?P<token>[0-9a-f]{8})$"
)


def hostname() -> str:
    """This machine's name as it appears in temporary file names (only ``[A-Za-z0-9._-]``)."""
    return _HOST_CHARS.sub("_", socket.gethostname()) or "unknown"


def temp_path(path: PathLike) -> Path:
    """A fresh hidden temporary name next to ``path``, naming this host and process."""
    path = Path(path)
    token = secrets.token_hex(4)
    return path.with_name(f".{path.name}.tmp-{hostname()}-{os.getpid()}-{token}")


@dataclass(frozen=True)
class TempName:
    """The parts of a temporary name made by :func:`temp_path`."""

    target: str
    host: str
    pid: int


def parse_temp_name(name: str) -> TempName | None:
    """The target, host and pid encoded in a temporary file name; None if it is not one."""
    m = _TEMP_RE.match(name)
    if m is None:
        return None
    return TempName(m.group("name"), m.group("host"), int(m.group("pid")))


def fsync_file(path: PathLike) -> None:
    """Flush a closed file's data to disk (errors propagate: the data may not be durable)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(path: PathLike) -> None:
    """Flush a folder's entries (the rename) to disk; best effort where folders cannot be opened.

    Windows cannot open a folder and some filesystems refuse to fsync one; the rename is still
    atomic there, only its durability across a power cut is not guaranteed.
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def commit(tmp: PathLike, path: PathLike) -> None:
    """Make the closed temporary file durable, rename it onto ``path``, make the rename durable."""
    fsync_file(tmp)
    os.replace(tmp, path)
    fsync_dir(Path(path).parent)


def discard(tmp: PathLike | None) -> None:
    """Delete a temporary file if it exists."""
    if tmp is not None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


class AtomicWriteError(OSError):
    """A failed atomic write: its ``filename`` is the target, and nothing partial is under it
    (the previous file, if any, is as it was)."""


@contextlib.contextmanager
def atomic_path(path: PathLike) -> Iterator[Path]:
    """Yield a temporary path to write ``path`` through; commit it on a clean exit.

    For writers that need a file name (h5py, savefig): the caller creates, writes and *closes* the
    file inside the block. On an exception the temporary file is deleted and it propagates.
    """
    tmp = temp_path(path)
    try:
        yield tmp
        commit(tmp, path)
    except OSError as exc:
        discard(tmp)
        if exc.filename is None or exc.filename == str(tmp):  # name the file the user asked for
            reason = exc.strerror or (str(exc).splitlines() or [type(exc).__name__])[0]
            raise AtomicWriteError(exc.errno, reason, str(path)) from exc
        raise
    except BaseException:
        discard(tmp)
        raise


def write_text_atomic(path: PathLike, text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically (newlines written as given)."""
    with atomic_path(path) as tmp, open(tmp, "w", encoding=encoding, newline="") as f:
        f.write(text)


def write_bytes_atomic(path: PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)


def write_hdf5_atomic(path: PathLike, writer_fn: Callable[[Any], Any]) -> None:
    """Write an HDF5 file through ``writer_fn(h5file)`` so that ``path`` is never half-written.

    The file is built in memory and written out by Python: a full disk or a file-size limit is
    then one ``OSError`` naming ``path`` (the temporary file deleted), not an HDF5 library that
    fails inside its own writes and crashes the interpreter on exit.
    """
    import h5py  # imported here: the text writers above are used where h5py is not needed

    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as f:
        writer_fn(f)
    write_bytes_atomic(path, buffer.getbuffer())


def write_errors_as_exceptions() -> None:
    """Make a file-size limit (``ulimit -f``) an ``OSError`` (EFBIG) at the write that hits it
    instead of SIGXFSZ, which kills the process before it can delete its temporary file."""
    import signal

    if hasattr(signal, "SIGXFSZ"):
        with contextlib.suppress(ValueError, OSError):  # ValueError: not the main thread
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)


#: errnos of a write that cannot go on (full disk, size limit, quota, read-only filesystem).
WRITE_ERRNOS = frozenset(
    {errno.ENOSPC, errno.EFBIG, getattr(errno, "EDQUOT", errno.ENOSPC), errno.EROFS}
)


def is_write_error(exc: OSError) -> bool:
    """Whether ``exc`` is a write that cannot go on (a full disk, a size limit, a read-only
    filesystem) rather than, say, a missing input file."""
    return exc.errno in WRITE_ERRNOS or isinstance(exc, AtomicWriteError)


def write_error_line(exc: OSError) -> str:
    """One line for a failed write: the path and the reason (a full disk, a size limit, ...);
    for an atomic write (:class:`AtomicWriteError`), that nothing partial was left."""
    path = exc.filename or ""
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    reason = exc.strerror or text
    if exc.errno in (errno.ENOSPC, errno.EFBIG, getattr(errno, "EDQUOT", -1)):
        reason += " (disk full or file-size limit"
        reason += "; nothing partial was left under the name)" if isinstance(
            exc, AtomicWriteError) else ")"  # fmt: skip
    return f"{path}: {reason}" if path else reason


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # it exists, owned by someone else
    except OSError:
        return True  # cannot tell: assume alive, never delete a file someone may be writing
    return True


#: A temporary file of another host, or an old-style name without a host, counts as stale only
#: once this old (s): a writer holds its temporary file for the seconds of a final write, never
#: for a day, while its pid cannot be checked from here.
STALE_TEMP_AGE_S = 24 * 3600.0

# Temporary names from before the host was part of them: ``.<name>.tmp-<pid>-<8 hex>``.
_LEGACY_TEMP_RE = re.compile(r"^\..+\.tmp-\d+-[0-9a-f]{8}$")


def is_stale_temp(path: PathLike, max_age_s: float = STALE_TEMP_AGE_S) -> bool:
    """Whether ``path`` is a temporary file whose writer is gone.

    On this host: its pid is dead. Another host's file (Dask workers elsewhere may write to the
    same shared folder; their pids mean nothing here), or a legacy name without a host: only once
    older than ``max_age_s``.
    """
    path = Path(path)
    parsed = parse_temp_name(path.name)
    if parsed is not None and parsed.host == hostname():
        return not _pid_alive(parsed.pid)
    if parsed is None and not _LEGACY_TEMP_RE.match(path.name):
        return False
    try:
        return time.time() - path.stat().st_mtime > max_age_s
    except FileNotFoundError:
        return False


def clean_temp_files(directory: PathLike, max_age_s: float = STALE_TEMP_AGE_S) -> list[Path]:
    """Delete the stale temporary files (:func:`is_stale_temp`) in ``directory``; return them."""
    removed = []
    for p in sorted(Path(directory).iterdir()):
        if is_stale_temp(p, max_age_s):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
                removed.append(p)
    return removed


__all__ = [
    "STALE_TEMP_AGE_S",
    "WRITE_ERRNOS",
    "AtomicWriteError",
    "TempName",
    "atomic_path",
    "clean_temp_files",
    "commit",
    "discard",
    "write_error_line",
    "write_errors_as_exceptions",
    "fsync_dir",
    "fsync_file",
    "hostname",
    "is_stale_temp",
    "is_write_error",
    "parse_temp_name",
    "temp_path",
    "write_bytes_atomic",
    "write_hdf5_atomic",
    "write_text_atomic",
]
