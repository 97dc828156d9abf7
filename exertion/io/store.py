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

import time
from dataclasses import dataclass, field
from pathlib import Path

from exertion.annotation import Annotation
from exertion.editor import Editor
from exertion.edits import Change
import threading

from exertion.io.annotation_file import (annotation_text, check_annotator_name,
                                         read_annotation, write_annotation)
from exertion.io.atomic import atomic_write_text
from exertion.io.atomic import remove_stale_temporaries
from exertion.io.journal import JournalWriter, read_journal
from exertion.io.lock import AnnotatorLock
from exertion.session import Session


@dataclass
class Recovery:
    """What opening found beyond the last save."""

    replayed: int = 0
    damaged: str | None = None
    stale_lock: str | None = None
    notes: list[str] = field(default_factory=list)

    def messages(self) -> list[str]:
        out = []
        if self.replayed:
            out.append(f"recovered {self.replayed} unsaved edit"
                       f"{'s' if self.replayed != 1 else ''} from the journal")
        if self.damaged:
            out.append(f"journal: {self.damaged}")
        if self.stale_lock:
            out.append(f"took over a stale lock left by {self.stale_lock}")
        out.extend(self.notes)
        return out


class AnnotationStore:
    def __init__(self, session: Session, annotator: str, frame_rate: float | None = None,
                 autosave_s: float = 10.0, fsync_interval_s: float = 0.25):
        self.session = session
        self.annotator = check_annotator_name(annotator)
        self.frame_rate = frame_rate
        self.autosave_s = autosave_s
        folder = session.annotations_dir
        self.path = session.annotation_path(annotator)
        self.journal_path = folder / f"{annotator}.journal"
        self.lock = AnnotatorLock(folder / f".{annotator}.lock",
                                  what=f"annotations/{annotator}.json")
        self.journal = JournalWriter(self.journal_path, fsync_interval_s)
        self.recovery = Recovery()
        self.editor: Editor | None = None
        self.generation = 0
        self.saved_revision = 0
        self._last_save = time.monotonic()
        self._saver: threading.Thread | None = None
        self.save_error: str | None = None

    # -- opening and closing ---------------------------------------------
    @classmethod
    def open(cls, session: Session, annotator: str, **kw) -> "AnnotationStore":
        store = cls(session, annotator, **kw)
        store._open()
        return store

    def _open(self) -> None:
        self.session.annotations_dir.mkdir(parents=True, exist_ok=True)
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
            saved_seq = getattr(annotation, "journal_seq", 0)
            self.editor = Editor(annotation, before_apply=self._journal_edit)
            self.editor.subscribe(lambda changes: self.maybe_autosave())
            contents = read_journal(self.journal_path)
            entries = []
            if contents.generation == self.generation:
                entries = contents.entries
            elif contents.generation is not None and contents.generation == self.generation - 1:
                # the file was saved from this journal: what came after it is new
                entries = [e for e in contents.entries if e.seq > saved_seq]
            if entries:
                for e in entries:
                    self.editor.replay(e.op, e.changes, e.gesture)
                self.recovery.replayed = len(entries)
                self.recovery.damaged = contents.damaged
            elif contents.generation is not None and contents.generation > self.generation:
                self.recovery.notes.append(
                    f"journal belongs to a newer save (generation {contents.generation}) than "
                    f"{self.path.name} ({self.generation}); it was kept as "
                    f"{self.journal_path.name}.orphan")
                self.journal_path.replace(self.journal_path.with_suffix(".journal.orphan"))
            if self.recovery.replayed or not self.path.exists():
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
        text = annotation_text(self.annotation, generation, seq)
        revision = self.editor.revision
        self._last_save = time.monotonic()

        def write():
            try:
                atomic_write_text(self.path, text)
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
        self.journal.append(op, changes, gesture)
