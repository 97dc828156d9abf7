"""One undo order for everything a keying session changes.

An annotator's keys have their own history (the Editor's, journaled with
the keys); the session's settings the annotator changes in the window (the
heart-rate sync offset) have theirs here. Undo takes back whichever step is
newest, so Ctrl+Z after a sync nudge undoes the nudge, never a key out of
view. A new step of either kind drops what could be redone of both.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from exertion.history import next_order


@dataclass
class SettingStep:
    name: str
    before: object
    after: object
    label: str
    order: int = field(default_factory=next_order)
    at: float = 0.0


class SessionUndo:
    def __init__(self, editor, apply_setting: Callable[[str, object], None]):
        self.editor = editor
        self.apply_setting = apply_setting
        self.undo_settings: list[SettingStep] = []
        self.redo_settings: list[SettingStep] = []

    @property
    def _keys(self):
        return self.editor.history

    def record_setting(self, name: str, before, after, label: str, now: float = 0.0,
                       merge_s: float = 1.0) -> None:
        """A setting changed. Quick repeated changes of one setting (nudges
        clicked in a row) are one step while nothing else came between."""
        if before == after:
            return
        last = self.undo_settings[-1] if self.undo_settings else None
        if (last is not None and last.name == name and now - last.at <= merge_s
                and self._newest_undo() is last):
            last.after, last.at, last.order = after, now, next_order()
            self.redo_settings.clear()
            self._keys.redo_steps.clear()
            return
        self.undo_settings.append(SettingStep(name, before, after, label, at=now))
        self.redo_settings.clear()
        self._keys.redo_steps.clear()

    def _newest_undo(self):
        k = self._keys.undo_steps[-1] if self._keys.undo_steps else None
        s = self.undo_settings[-1] if self.undo_settings else None
        if k is None or (s is not None and s.order > k.order):
            return s
        return k

    def _next_redo(self):
        # a setting undone before a newer key step was made is not redoable
        newest_key = self._keys.undo_steps[-1].order if self._keys.undo_steps else 0
        while self.redo_settings and self.redo_settings[-1].order < newest_key:
            self.redo_settings.pop()
        k = self._keys.redo_steps[-1] if self._keys.redo_steps else None
        s = self.redo_settings[-1] if self.redo_settings else None
        if k is None or (s is not None and s.order < k.order):
            return s
        return k

    def undo_label(self) -> str | None:
        step = self._newest_undo()
        return None if step is None else (step.label or "edit")

    def redo_label(self) -> str | None:
        step = self._next_redo()
        return None if step is None else (step.label or "edit")

    def undo(self) -> str | None:
        """Take back the newest step; its label, or None if there is none."""
        step = self._newest_undo()
        if step is None:
            return None
        if isinstance(step, SettingStep):
            self.undo_settings.pop()
            self.redo_settings.append(step)
            self.apply_setting(step.name, step.before)
        else:
            self.editor.undo()
        return step.label or "edit"

    def redo(self) -> str | None:
        step = self._next_redo()
        if step is None:
            return None
        if isinstance(step, SettingStep):
            self.redo_settings.pop()
            self.undo_settings.append(step)
            self.apply_setting(step.name, step.after)
        else:
            self.editor.redo()
        return step.label or "edit"
