"""The Editor: the one path by which an annotation changes.

On-screen controls, keyboard, MIDI faders and replayed journals all call
the same methods. Each edit is turned into changes, handed to the
``before_apply`` hook (the write-ahead journal lives there, outside the
core), applied, recorded for undo, and announced to subscribers (views).
"""

from __future__ import annotations

from typing import Callable

from exertion import edits
from exertion.annotation import Annotation
from exertion.edits import Change
from exertion.history import History
from exertion.thinning import DEFAULT_TOLERANCE
from exertion.transport import clock_time

Hook = Callable[[str, list[Change], object], None]


class Editor:
    """Applies edits to an Annotation: journal hook first, then the change,
    the undo record and the subscribers.

    Parameters
    ----------
    annotation : Annotation
        What is edited.
    before_apply : callable, optional
        ``hook(op, changes, gesture)`` called before anything is applied (the
        store journals there: an edit is on disk before it is in memory).
    history_limit : int
        Undo steps kept.

    Attributes
    ----------
    revision : int
        Counts applied operations (the store compares it to the saved one).
    history : History
        Undo and redo steps; quick repeated changes of one control share a
        ``gesture`` and undo as one step.

    Examples
    --------
    >>> ed = Editor(Annotation("alice"))
    >>> ed.set_key("brows", 1.0, 0.5)
    True
    >>> ed.undo(); len(ed.annotation.tracks["brows"])
    True
    0
    """

    def __init__(self, annotation: Annotation, before_apply: Hook | None = None,
                 history_limit: int = 1000):
        self.annotation = annotation
        self.history = History(limit=history_limit)
        self.before_apply = before_apply
        self.revision = 0
        self._subscribers: list[Callable[[list[Change]], None]] = []

    # -- observers -------------------------------------------------------
    def subscribe(self, callback: Callable[[list[Change]], None]) -> None:
        self._subscribers.append(callback)

    def unsubscribe(self, callback) -> None:
        self._subscribers.remove(callback)

    # -- the core operations ---------------------------------------------
    def do(self, changes: list[Change], gesture=None, label: str = "") -> bool:
        changes = [c for c in changes if not c.empty]
        if not changes:
            return False
        if self.before_apply:
            self.before_apply("do", changes, gesture)
        self._apply(changes)
        self.history.record(changes, gesture, label)
        return True

    def undo(self) -> bool:
        if not self.history.can_undo:
            return False
        step = self.history.undo_steps[-1]
        changes = [c.inverse() for c in reversed(step.changes)]
        if self.before_apply:
            self.before_apply("undo", changes, None)
        self.history.pop_undo()
        self._apply(changes)
        return True

    def redo(self) -> bool:
        if not self.history.can_redo:
            return False
        changes = list(self.history.redo_steps[-1].changes)
        if self.before_apply:
            self.before_apply("redo", changes, None)
        self.history.pop_redo()
        self._apply(changes)
        return True

    def end_gesture(self, gesture=None) -> None:
        self.history.end_gesture(gesture)

    def replay(self, op: str, changes: list[Change], gesture=None) -> str | None:
        """Re-apply a journaled operation: its recorded changes are the truth;
        the undo stack is rebuilt as far as it reaches. An operation that does
        not fit the annotation is skipped whole: the reason is returned."""
        reason = edits.check_changes(self.annotation, changes)
        if reason is not None:
            return reason
        self._apply(changes)
        if op == "do":
            self.history.record(changes, gesture)
        elif op == "undo" and self.history.can_undo:
            self.history.pop_undo()
        elif op == "redo" and self.history.can_redo:
            self.history.pop_redo()
        return None

    def _apply(self, changes: list[Change]) -> None:
        for c in changes:
            c.apply(self.annotation)
        self.annotation.touch()
        self.revision += 1
        for cb in list(self._subscribers):
            cb(changes)

    # -- edits by name ---------------------------------------------------
    # each step is named by what the annotator sees: channel and time, as
    # the Edit menu and the status line say it ("Undo Mouth stretch key at
    # 00:11.000")
    def _label(self, channel: str) -> str:
        try:
            return self.annotation.channel(channel).label
        except KeyError:
            return channel

    def _at(self, t: float) -> str:
        return clock_time(t)

    def set_key(self, channel: str, t: float, value: float, gesture=None) -> bool:
        return self.do(edits.set_key(self.annotation, channel, t, value), gesture,
                       f"{self._label(channel)} key at {self._at(t)}")

    def write_run(self, channel: str, times, values, gesture=None) -> bool:
        t0 = float(times[0]) if len(times) else 0.0
        return self.do(edits.write_keys(self.annotation, channel, times, values, replace_span=True),
                       gesture, f"{self._label(channel)} keys from {self._at(t0)}")

    def replace_spans(self, keys: dict, t0: float, t1: float, label: str = "accept proposals",
                      gesture=None) -> bool:
        """``keys``: channel -> (times, values); each channel's keys in
        [t0, t1] become those, all channels in one undo step."""
        changes = []
        for ch, (t, v) in keys.items():
            changes += edits.replace_span(self.annotation, ch, t0, t1, t, v)
        return self.do(changes, gesture, label)

    def delete_keys(self, t0: float, t1: float, channels=None, gesture=None) -> bool:
        return self.do(edits.delete_keys(self.annotation, t0, t1, channels), gesture,
                       "delete keys")

    def delete_key_at(self, channel: str, t: float, gesture=None) -> bool:
        return self.do(edits.delete_key_at(self.annotation, channel, t), gesture,
                       f"delete {self._label(channel)} key at {self._at(t)}")

    def move_keys(self, channel: str, times, dt=0.0, dv=0.0, gesture=None) -> bool:
        return self.do(edits.move_keys(self.annotation, channel, times, dt, dv), gesture,
                       f"move {self._label(channel)} keys")

    def set_interpolation(self, channel: str, mode, gesture=None) -> bool:
        return self.do(edits.set_interpolation(self.annotation, channel, mode), gesture,
                       f"{self._label(channel)} interpolation")

    def thin(self, channel: str, t0: float, t1: float, tolerance: float = DEFAULT_TOLERANCE,
             gesture=None) -> bool:
        return self.do(edits.thin_span(self.annotation, channel, t0, t1, tolerance), gesture,
                       "thin keys")
