"""A lock per annotator file, so two running instances cannot both write it.

The operating system's lock (portalocker: flock on POSIX, LockFileEx on
Windows) is released when its holder dies, so a stale lock from a killed
process is simply free again. The lock file also records who holds it
(pid, host, start time) so a refusal can name the holder, and a takeover
of a stale record can be reported.
"""

from __future__ import annotations

import json
import os
import socket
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

    def acquire(self) -> "AnnotatorLock":
        f = open(self.path, "a+", encoding="utf-8")
        try:
            portalocker.lock(f, portalocker.LOCK_EX | portalocker.LOCK_NB)
        except portalocker.exceptions.LockException:
            holder = self._read(f)
            f.close()
            who = holder.describe() if holder else "an unknown process"
            raise LockedError(f"{self.what} is open in another exertion ({who}); "
                              "close it there first") from None
        # A record left in a lock we could take belongs to a holder that died
        # without releasing it (a clean release empties the file).
        self.took_over = self._read(f)
        me = Holder(os.getpid(), socket.gethostname(),
                    datetime.now(timezone.utc).isoformat(timespec="seconds"))
        f.seek(0)
        f.truncate()
        f.write(json.dumps(me.__dict__))
        f.flush()
        os.fsync(f.fileno())
        self._file = f
        return self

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
