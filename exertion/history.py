"""Undo/redo for annotation edits, with gesture coalescing.

A step is a list of changes undone together. A continuous gesture (one
fader move, one drag) passes the same gesture id with each of its edits;
they merge into one step until ``end_gesture`` or a different id.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from exertion.edits import Change


@dataclass
class Step:
    changes: list[Change]
    gesture: object = None
    label: str = ""
    open: bool = False


@dataclass
class History:
    limit: int = 1000
    undo_steps: list[Step] = field(default_factory=list)
    redo_steps: list[Step] = field(default_factory=list)

    def record(self, changes: list[Change], gesture=None, label: str = "") -> None:
        if not changes:
            return
        self.redo_steps.clear()
        top = self.undo_steps[-1] if self.undo_steps else None
        if gesture is not None and top is not None and top.open and top.gesture == gesture:
            top.changes.extend(changes)
            return
        if top is not None:
            top.open = False
        self.undo_steps.append(Step(list(changes), gesture, label, open=gesture is not None))
        if len(self.undo_steps) > self.limit:
            del self.undo_steps[0]

    def end_gesture(self) -> None:
        if self.undo_steps:
            self.undo_steps[-1].open = False

    @property
    def can_undo(self) -> bool:
        return bool(self.undo_steps)

    @property
    def can_redo(self) -> bool:
        return bool(self.redo_steps)

    def pop_undo(self) -> list[Change]:
        """The changes that undo the last step (in the order to apply them)."""
        step = self.undo_steps.pop()
        step.open = False
        self.redo_steps.append(step)
        return [c.inverse() for c in reversed(step.changes)]

    def pop_redo(self) -> list[Change]:
        step = self.redo_steps.pop()
        self.undo_steps.append(step)
        return list(step.changes)
