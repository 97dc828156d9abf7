"""A lock per annotator file, so two running instances cannot both write it.

The operating system's lock (portalocker: flock on POSIX, LockFileEx on
Windows) is released when its holder dies, so a stale lock from a killed
process is simply free again. The lock file also records who holds it
(pid, host, start time) so a refusal can name the holder, and a takeover
of a stale record can be reported. A lock file deleted while held is
noticed by its holder (``verify``, on every edit) and taken again.
"""

from __future__ import annotations

import json
import os
import socket
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import portalocker

from exertion.errors import LockedError


@dataclass
class Holder:
    pid: int
    host: str
    since: str

    def describe(self) -> str:
        return f"pid {self.pid} on host {self.host}, since {self.since}"


class AnnotatorLock:
    def __init__(self, path: str | os.PathLike, what: str = ""):
        self.path = Path(path)
        self.what = what or str(self.path)
        self._file = None
        self.took_over: Holder | None = None
        self.created = False          # no lock file was there (first open, or deleted)
        self._checked = 0.0

    def acquire(self) -> "AnnotatorLock":
        self.created = not self.path.exists()
        f = self._lock_file()
        # A record left in a lock we could take belongs to a holder that died
        # without releasing it (a clean release empties the file).
        self.took_over = self._read(f)
        self._write_record(f)
        self._file = f
        return self

    def _lock_file(self):
        """Open and lock the file at the path, making sure the file locked is
        still the one there (another process may delete it meanwhile)."""
        for _ in range(5):
            f = open(self.path, "a+", encoding="utf-8")
            try:
                portalocker.lock(f, portalocker.LOCK_EX | portalocker.LOCK_NB)
            except portalocker.exceptions.LockException:
                holder = self._read(f)
                f.close()
                who = holder.describe() if holder else "an unknown process"
                raise LockedError(f"{self.what} is open in another exertion ({who}); "
                                  "close it there first") from None
            if self._same(f):
                return f
            portalocker.unlock(f)
            f.close()
        raise LockedError(f"{self.path}: the lock file keeps changing; is another exertion "
                          "opening it?")

    def _same(self, f) -> bool:
        try:
            a, b = os.fstat(f.fileno()), os.stat(self.path)
        except OSError:
            return False
        return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)

    def verify(self, every_s: float = 0.5) -> str | None:
        """A held lock whose file was deleted (or replaced) is taken again at
        once, so no second instance can get in; what happened, or None.
        Checked at most every ``every_s`` seconds (a stat)."""
        now = time.monotonic()
        if self._file is None or now - self._checked < every_s:
            return None
        self._checked = now
        if self._same(self._file):
            return None
        old = self._file
        try:
            f = self._lock_file()
        except LockedError as e:
            return f"the lock file {self.path.name} was deleted and another exertion took it " \
                   f"({e}); close one of them"
        self._write_record(f)
        self._file = f
        try:
            portalocker.unlock(old)
        finally:
            old.close()
        return f"the lock file {self.path.name} was deleted while held; it was re-created"

    def _write_record(self, f) -> None:
        me = Holder(os.getpid(), socket.gethostname(),
                    datetime.now(timezone.utc).isoformat(timespec="seconds"))
        f.seek(0)
        f.truncate()
        f.write(json.dumps(me.__dict__))
        f.flush()
        os.fsync(f.fileno())

    @staticmethod
    def _read(f) -> Holder | None:
        try:
            f.seek(0)
            data = json.loads(f.read() or "null")
            return Holder(int(data["pid"]), str(data["host"]), str(data["since"]))
        except (ValueError, KeyError, TypeError, OSError):
            return None

    def release(self) -> None:
        f, self._file = self._file, None
        if f is None:
            return
        try:
            f.seek(0)
            f.truncate()
            f.flush()
        finally:
            portalocker.unlock(f)
            f.close()

    @property
    def held(self) -> bool:
        return self._file is not None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
