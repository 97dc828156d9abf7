"""Atomic file writes: a reader (or a crash) sees the old file or the new
one, never a half-written one.

Write a temporary file in the same folder, fsync it, rename it over the
target, then fsync the folder so the rename itself is durable.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

TMP_SUFFIX = ".tmp"


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    path = Path(path)
    tmp = write_temporary(path, data)
    try:
        os.replace(tmp, path)
    except BaseException:
        discard(tmp)
        raise
    fsync_folder(path.parent)


def write_temporary(path: str | os.PathLike, data: bytes) -> Path:
    """The first half of an atomic write: ``data`` in a durable temporary
    beside ``path`` (with its permissions), for the caller to rename over
    it (``os.replace``) and then ``fsync_folder``; or to ``discard``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=path.parent)
    try:
        _set_mode(fd, path)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    except BaseException:
        discard(tmp)
        raise
    return Path(tmp)


def discard(tmp: str | os.PathLike) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass


def _set_mode(fd: int, path: Path) -> None:
    """Keep the replaced file's permissions (mkstemp makes 0600); a new file
    gets the usual 0666 less the umask."""
    if os.name == "nt":
        return
    try:
        mode = os.stat(path).st_mode & 0o7777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    os.fchmod(fd, mode)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike):
    """For writers that need a file name (a video encoder): yields a
    temporary path beside ``path``; when the block ends, the finished file
    is made durable and renamed over ``path``. Killed or failed part way,
    ``path`` is as it was (the temporary is removed, or left for
    ``remove_stale_temporaries``)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=path.parent)
    try:
        _set_mode(fd, path)
        os.close(fd)
        yield Path(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        discard(tmp)
        raise
    fsync_folder(path.parent)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def fsync_folder(folder: str | os.PathLike) -> None:
    """Make a rename or a new file in ``folder`` durable (no-op on Windows)."""
    if os.name == "nt":
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def remove_stale_temporaries(path: str | os.PathLike) -> int:
    """Delete temporaries a killed writer left beside ``path``; returns how many."""
    path = Path(path)
    n = 0
    for tmp in path.parent.glob(f".{path.name}.*{TMP_SUFFIX}"):
        try:
            tmp.unlink()
            n += 1
        except OSError:
            pass
    return n
