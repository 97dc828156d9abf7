"""The write-ahead edit journal: ``annotations/<annotator>.journal``.

Every edit is appended (and handed to the kernel with one ``write``) before
it is applied, so a killed process loses at most the edit it was writing.
Lines are ``<crc32 hex> <json>``; the first line is a header naming the
generation of the saved annotation the journal continues and the process
writing it (pid, host). A torn or damaged line is skipped and reported; the
lines after it are still read (the store validates each entry on replay).

Durability: each entry reaches the kernel at once (survives a crash or
kill of the program); it is fsynced when ``fsync_interval_s`` has passed
since the last fsync (bounds what a power cut can take). The fsync runs on
the journal's own thread: one took up to 18 ms on an idle disk here (more
on a busy one), and the edit that asked for it came from the window's
thread.
"""

from __future__ import annotations

import json
import os
import socket
import threading
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from exertion.edits import Change, change_from_json
from exertion.io.atomic import atomic_write_bytes, discard, fsync_folder, write_temporary

JOURNAL_VERSION = 1


def _line(obj: dict) -> bytes:
    body = json.dumps(obj, separators=(",", ":")).encode("utf-8")
    return b"%08x " % zlib.crc32(body) + body + b"\n"


def _header(annotator: str, generation: int) -> bytes:
    return _line({"journal": "exertion", "version": JOURNAL_VERSION, "annotator": annotator,
                  "generation": generation, "pid": os.getpid(), "host": socket.gethostname()})


@dataclass
class Entry:
    seq: int
    op: str
    changes: list[Change]
    gesture: object = None


@dataclass
class JournalContents:
    generation: int | None
    entries: list[Entry] = field(default_factory=list)
    damaged: str | None = None      # what was wrong, if anything
    damaged_lines: int = 0          # lines damaged beyond a torn last one (a killed write)
    header: dict = field(default_factory=dict)


def read_journal(path: str | Path) -> JournalContents:
    """Every intact entry of a journal. Each line carries its own checksum,
    so a damaged line (or header) costs only itself: later lines are still
    read, and every damage is described."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return JournalContents(None)
    lines = raw.split(b"\n")
    complete = lines[:-1]  # the piece after the last newline is torn (or empty)
    out = JournalContents(None)
    problems = []
    for n, line in enumerate(complete, start=1):
        obj = _parse(line)
        if n == 1:
            if isinstance(obj, dict) and obj.get("journal") == "exertion" \
                    and isinstance(obj.get("generation"), int) \
                    and not isinstance(obj.get("generation"), bool):
                out.generation = obj["generation"]
                out.header = obj
                continue
            problems.append("line 1 is not an exertion journal header")
            if not (isinstance(obj, dict) and "seq" in obj):
                continue
        if obj is None:
            problems.append(f"line {n} is damaged")
            continue
        try:
            changes = [change_from_json(c) for c in obj["changes"]]
            out.entries.append(Entry(int(obj["seq"]), str(obj["op"]), changes,
                                     obj.get("gesture")))
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            problems.append(f"line {n} is not a valid entry ({type(e).__name__})")
    out.damaged_lines = len(problems)      # damage beyond a torn last line
    if lines[-1]:
        problems.append(f"line {len(lines)} is incomplete (cut off while writing)")
    out.damaged = "; ".join(problems) or None
    return out


def _parse(line: bytes):
    if len(line) < 10 or line[8:9] != b" ":
        return None
    body = line[9:]
    try:
        if int(line[:8], 16) != zlib.crc32(body):
            return None
        return json.loads(body)
    except (ValueError, RecursionError):
        return None


def _write_all(fd: int, data: bytes) -> None:
    written = os.write(fd, data)
    while written < len(data):
        written += os.write(fd, data[written:])


_APPEND = os.O_WRONLY | os.O_APPEND | getattr(os, "O_BINARY", 0)


class JournalWriter:
    def __init__(self, path: str | Path, fsync_interval_s: float = 0.25):
        self.path = Path(path)
        self.fsync_interval_s = fsync_interval_s
        self._fd: int | None = None
        self.generation = 0
        self.seq = 0
        self._last_sync = 0.0
        self._lock = threading.Lock()
        self._pending: list[bytes] | None = None  # lines since a background save began
        self._sync_due = threading.Event()
        self._syncer: threading.Thread | None = None
        self._closing = False
        self.sync_error: str | None = None        # the last fsync's failure, if any

    def start(self, generation: int, annotator: str) -> None:
        """Begin an empty journal continuing saved generation ``generation``."""
        self.close()
        atomic_write_bytes(self.path, _header(annotator, generation))
        self._open(generation, 0)

    def _open(self, generation, seq):
        self._fd = os.open(self.path, _APPEND)
        self.generation = generation
        self.seq = seq
        self._last_sync = time.monotonic()
        self._closing = False
        if self._syncer is None or not self._syncer.is_alive():
            self._syncer = threading.Thread(target=self._sync_loop, name="journal-fsync",
                                            daemon=True)
            self._syncer.start()

    def append(self, op: str, changes: list[Change], gesture=None) -> None:
        entry = {"op": op, "changes": [c.to_json() for c in changes]}
        if gesture is not None:
            entry["gesture"] = gesture if isinstance(gesture, (int, str)) else str(gesture)
        with self._lock:
            if self._fd is None:
                raise RuntimeError("journal is not open")
            self.seq += 1
            data = _line({"seq": self.seq, **entry})
            _write_all(self._fd, data)
            if self._pending is not None:
                self._pending.append(data)
            now = time.monotonic()
            if now - self._last_sync >= self.fsync_interval_s:
                self._last_sync = now
                self._sync_due.set()

    def _sync_loop(self) -> None:
        """fsync on request, on a duplicate of the descriptor: a rotation may
        close the original meanwhile."""
        while True:
            self._sync_due.wait()
            self._sync_due.clear()
            with self._lock:
                if self._closing:
                    return
                fd = os.dup(self._fd) if self._fd is not None else None
            if fd is None:
                continue
            try:
                os.fsync(fd)
                self.sync_error = None
            except OSError as e:
                self.sync_error = f"the journal could not be flushed to disk ({e.strerror or e})"
            finally:
                os.close(fd)

    def begin_rotation(self) -> int:
        """A background save starts: keep the lines appended from now on, so
        the next generation's journal can begin with them. Returns the seq the
        save contains."""
        with self._lock:
            self._pending = []
            return self.seq

    def rotate(self, generation: int, annotator: str) -> None:
        """The save of ``generation`` is durable: continue in a new journal of
        that generation, holding the entries made while it was written. The
        new file is written and fsynced before the lock is taken, so edits
        are not held up by the disk; what came meanwhile is appended to it
        under the lock, as it is renamed into place."""
        with self._lock:
            kept = list(self._pending or [])
        tmp = write_temporary(self.path, _header(annotator, generation) + b"".join(kept))
        try:
            fd = os.open(tmp, _APPEND)
        except BaseException:
            discard(tmp)
            raise
        moved = False
        try:
            with self._lock:
                if not self._closing:                # closed meanwhile: it stays closed
                    _write_all(fd, b"".join((self._pending or [])[len(kept):]))
                    os.replace(tmp, self.path)
                    old, self._fd = self._fd, fd
                    self._pending = None
                    self.generation = generation
                    self._sync_due.set()             # the lines appended just now
                    moved = True
        finally:
            if not moved:
                os.close(fd)
                discard(tmp)
        if not moved:
            return
        if old is not None:
            os.close(old)
        fsync_folder(self.path.parent)

    def close(self) -> None:
        with self._lock:
            fd, self._fd = self._fd, None
            self._closing = True
            self._sync_due.set()
        if self._syncer is not None:
            self._syncer.join(timeout=5)
            self._syncer = None
        if fd is not None:
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
