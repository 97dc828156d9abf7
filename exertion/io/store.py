"""AnnotationStore: one annotator's keys in a session, never lost.

Opening takes the annotator's lock, reads the saved file, replays a
journal newer than the save (and says what it recovered), then journals
every edit before the Editor applies it. ``save`` writes the file
atomically and starts a new journal generation; autosave does that when
``autosave_s`` has passed since the last save.

Crash windows: the save is written with generation G+1 (and the sequence
number of the last journal entry it contains) before the journal moves on
to generation G+1; a journal one generation older than the file is replayed
past that entry, an older one is dropped.

Autosave writes in the background (fsyncs take long on some disks, and the
UI must not wait for them): the file is serialised on the caller's thread,
written on a worker, and the entries journaled meanwhile begin the next
generation's journal.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from exertion.annotation import Annotation
from exertion.editor import Editor
from exertion.edits import Change
from exertion.errors import InputError, LockedError
from exertion.io.annotation_file import (annotation_to_json, check_annotator_name,
                                         read_annotation, record_text, write_annotation)
from exertion.io.atomic import atomic_write_text
from exertion.io.atomic import remove_stale_temporaries
from exertion.io.journal import JournalWriter, read_journal
from exertion.io.lock import AnnotatorLock
from exertion.io.poses import ratings_dir
from exertion.priority import background_thread
from exertion.proposal import is_proposal_file
from exertion.session import Session


@dataclass
class Recovery:
    """What opening found beyond the last save."""

    replayed: int = 0
    skipped: list[str] = field(default_factory=list)   # why each skipped entry did not fit
    damaged: str | None = None
    stale_lock: str | None = None
    notes: list[str] = field(default_factory=list)

    def messages(self) -> list[str]:
        out = []
        if self.replayed:
            out.append(f"recovered {self.replayed} unsaved edit"
                       f"{'s' if self.replayed != 1 else ''} from the journal")
        if self.skipped:
            out.append(f"skipped {len(self.skipped)} journal entr"
                       f"{'ies' if len(self.skipped) != 1 else 'y'} that did not fit the keys "
                       f"(first: {self.skipped[0]})")
        if self.damaged:
            out.append(f"journal: {self.damaged}")
        if self.stale_lock:
            out.append(f"took over a stale lock left by {self.stale_lock}")
        out.extend(self.notes)
        return out


def keys_path(session: Session, annotator: str, pose_set: str | None = None) -> Path:
    """Where an annotator's keys live: ``annotations/<annotator>.json`` for a
    full keying, ``annotations/poses/<pose set>/<annotator>.json`` for blind
    ratings of a pose set (kept apart, so that rating never changes the
    annotator's full keying)."""
    check_annotator_name(annotator)
    if pose_set is None:
        return session.annotation_path(annotator)
    return ratings_dir(session, pose_set) / f"{annotator}.json"


class AnnotationStore:
    """One annotator's keys: a full keying, or with ``pose_set`` the blind
    ratings of that pose set (their own file, journal and lock)."""

    def __init__(self, session: Session, annotator: str, frame_rate: float | None = None,
                 autosave_s: float = 10.0, fsync_interval_s: float = 0.25,
                 pose_set: str | None = None):
        self.session = session
        self.annotator = check_annotator_name(annotator)
        self.pose_set = pose_set
        if pose_set is None and is_proposal_file(session.annotation_path(annotator)):
            raise InputError(f"annotations/{annotator}.json is a proposal layer (exertion "
                             "assist), not an annotator's keys: choose another annotator name")
        self.frame_rate = frame_rate
        self.autosave_s = autosave_s
        self.path = keys_path(session, annotator, pose_set)
        folder = self.path.parent
        self.journal_path = folder / f"{annotator}.journal"
        self.what = self.path.relative_to(session.folder).as_posix()
        self.lock = AnnotatorLock(folder / f".{annotator}.lock", what=self.what)
        self.journal = JournalWriter(self.journal_path, fsync_interval_s)
        self.recovery = Recovery()
        self.editor: Editor | None = None
        self.generation = 0
        self.saved_revision = 0
        self._last_save = time.monotonic()
        self._saver: threading.Thread | None = None
        self.save_error: str | None = None
        self.lock_note: str | None = None   # the lock file vanished and was re-created

    # -- opening and closing ---------------------------------------------
    @classmethod
    def open(cls, session: Session, annotator: str, **kw) -> "AnnotationStore":
        store = cls(session, annotator, **kw)
        store._open()
        return store

    def _open(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.lock.acquire()
        try:
            if self.lock.took_over:
                self.recovery.stale_lock = self.lock.took_over.describe()
            remove_stale_temporaries(self.path)
            remove_stale_temporaries(self.journal_path)
            if self.path.exists():
                annotation, self.generation, notes = read_annotation(
                    self.path, self.session.channels, self.frame_rate)
                self.recovery.notes += notes
            else:
                annotation = Annotation(self.annotator, self.session.channels,
                                        frame_rate=self.frame_rate)
            self.editor = Editor(annotation, before_apply=self._journal_edit)
            self.editor.subscribe(lambda changes: self.maybe_autosave())
            contents = read_journal(self.journal_path)
            if self.lock.created:
                refuse_live_journal(contents, self.journal_path, self.what)
            if contents.damaged_lines:
                kept = keep_damaged(self.journal_path)
                self.recovery.damaged = f"{contents.damaged} (kept as {kept.name})"
            elif contents.damaged:
                self.recovery.damaged = contents.damaged
            entries, orphan = pending_entries(contents, self.generation, annotation)
            if entries:
                self.recovery.replayed, self.recovery.skipped = replay(self.editor, entries)
            elif orphan:
                self.recovery.notes.append(
                    f"journal belongs to a newer save (generation {contents.generation}) than "
                    f"{self.path.name} ({self.generation}); it was kept as "
                    f"{self.journal_path.name}.orphan")
                self.journal_path.replace(self.journal_path.with_suffix(".journal.orphan"))
            if self.recovery.replayed or self.recovery.damaged or not self.path.exists():
                self.save()
            else:
                self.journal.start(self.generation, self.annotator)
            self.saved_revision = self.editor.revision
        except BaseException:
            self.journal.close()
            self.lock.release()
            raise

    def close(self) -> None:
        if self.editor is None:
            return
        self.wait_for_save()
        try:
            if self.dirty:
                self.save()
        finally:
            self.journal.close()
            self.lock.release()
            self.editor = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- state -----------------------------------------------------------
    @property
    def annotation(self) -> Annotation:
        return self.editor.annotation

    @property
    def dirty(self) -> bool:
        """Edits since the last save (they are safe in the journal)."""
        return self.editor is not None and self.editor.revision != self.saved_revision

    # -- saving ----------------------------------------------------------
    def save(self) -> None:
        """Save now, on this thread (close, Ctrl+S)."""
        self.wait_for_save()
        self.generation += 1
        write_annotation(self.path, self.annotation, self.generation, self.journal.seq)
        self.journal.start(self.generation, self.annotator)
        self.saved_revision = self.editor.revision
        self._last_save = time.monotonic()

    def maybe_autosave(self) -> bool:
        """Start a background save when one is due (and none is running)."""
        if (self.dirty and time.monotonic() - self._last_save >= self.autosave_s
                and (self._saver is None or not self._saver.is_alive())):
            self.save_in_background()
            return True
        return False

    def save_in_background(self) -> None:
        generation = self.generation + 1
        seq = self.journal.begin_rotation()
        # copied here (arrays: fast), written out as JSON on the saver's thread:
        # for a long keying that took tens of milliseconds on the UI thread
        record = annotation_to_json(self.annotation, generation, seq)
        revision = self.editor.revision
        self._last_save = time.monotonic()

        def write():
            background_thread()         # nobody waits for it (exertion/priority.py)
            try:
                atomic_write_text(self.path, record_text(record))
                self.journal.rotate(generation, self.annotator)
                self.generation = generation
                self.saved_revision = revision  # later edits stay dirty
                self.save_error = None
            except OSError as e:  # the journal still holds every edit
                self.save_error = f"autosave failed ({e.strerror or e}); edits are journaled"
        self._saver = threading.Thread(target=write, name="autosave", daemon=True)
        self._saver.start()

    def wait_for_save(self) -> None:
        if self._saver is not None:
            self._saver.join()
            self._saver = None

    def _journal_edit(self, op: str, changes: list[Change], gesture) -> None:
        note = self.lock.verify()
        if note:
            self.recovery.notes.append(note)
            self.lock_note = note
        self.journal.append(op, changes, gesture)


# -- the journal beyond the last save ---------------------------------------

def pending_entries(contents, generation: int, annotation) -> tuple[list, bool]:
    """The journal entries not yet in the saved file, and whether the journal
    belongs to a newer save than the file (an orphan to keep aside).

    A journal of the file's generation holds only newer edits; one a
    generation older holds what the file already has up to its
    ``journal_seq``; one whose header is damaged is taken as the file's own
    (each entry is validated when it is replayed)."""
    saved_seq = getattr(annotation, "journal_seq", 0)
    g = contents.generation
    if g is None or g == generation:
        return list(contents.entries), False
    if g == generation - 1:
        return [e for e in contents.entries if e.seq > saved_seq], False
    return [], g > generation


def replay(editor: Editor, entries) -> tuple[int, list[str]]:
    """Replay entries through the editor, skipping (and naming) those that do
    not fit: (replayed, reasons skipped)."""
    done, skipped = 0, []
    for e in entries:
        reason = editor.replay(e.op, e.changes, e.gesture)
        if reason is None:
            done += 1
        else:
            skipped.append(f"entry {e.seq}: {reason}")
    return done, skipped


def keep_damaged(journal_path: Path) -> Path:
    """Keep a damaged journal beside, as it was, before a new one replaces it."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    target = journal_path.with_name(f"{journal_path.name}.damaged-{stamp}")
    n = 1
    while target.exists():
        n += 1
        target = journal_path.with_name(f"{journal_path.name}.damaged-{stamp}-{n}")
    target.write_bytes(journal_path.read_bytes())
    return target


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def refuse_live_journal(contents, journal_path: Path, what: str) -> None:
    """The lock file was missing: if the journal's writer is still running
    on this host (its lock file was deleted while it held it), refuse."""
    h = contents.header or {}
    pid, host = h.get("pid"), h.get("host")
    if not isinstance(pid, int) or pid == os.getpid() or host != socket.gethostname():
        return
    if _alive(pid):
        raise LockedError(f"{what} is open in another exertion (pid {pid} on host {host}, "
                          "whose lock file was deleted); close it there first")


@dataclass
class CurrentKeys:
    """An annotator's keys as they stand: the saved file plus the journal."""

    annotation: Annotation
    journal_edits: int = 0
    notes: list[str] = field(default_factory=list)


def current_keys(session: Session, annotator: str, frame_rate: float | None = None,
                 pose_set: str | None = None) -> CurrentKeys:
    """Read an annotator's keys (with ``pose_set``: their ratings of it) with
    the unsaved journal edits replayed, without taking the lock or writing
    anything (for info, check, agreement and export)."""
    path = keys_path(session, annotator, pose_set)
    annotation, generation, notes = read_annotation(path, session.channels, frame_rate)
    contents = read_journal(path.with_suffix(".journal"))
    entries, _ = pending_entries(contents, generation, annotation)
    out = CurrentKeys(annotation, 0, list(notes))
    if entries:
        editor = Editor(annotation)
        out.journal_edits, skipped = replay(editor, entries)
        if skipped:
            out.notes.append(f"{len(skipped)} journal entries do not fit the keys and are "
                             f"left out (first: {skipped[0]})")
    if contents.damaged:
        out.notes.append(f"{path.with_suffix('.journal').name}: {contents.damaged}")
    return out
