"""Undo/redo for annotation edits, with gesture coalescing.

A step is a list of changes undone together. A continuous gesture (one
fader move, one drag) passes the same gesture id with each of its edits;
they merge into one step until ``end_gesture`` or a different id.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

from exertion.edits import Change

_order = itertools.count(1)


def next_order() -> int:
    """A number that grows with every step made anywhere in the process, so
    that steps kept in different histories (keys, session settings) can be
    undone in the order they were made."""
    return next(_order)


@dataclass
class Step:
    changes: list[Change]
    gesture: object = None
    label: str = ""
    open: bool = False
    order: int = field(default_factory=next_order)


@dataclass
class History:
    limit: int = 1000
    undo_steps: list[Step] = field(default_factory=list)
    redo_steps: list[Step] = field(default_factory=list)

    def record(self, changes: list[Change], gesture=None, label: str = "") -> None:
        """Add changes as a new step, or to the open step of the same gesture.

        Gestures on different channels may interleave (two faders moved at
        once): a change joins its gesture's open step as long as no later step
        touched the same channels, so each gesture still undoes as one step."""
        if not changes:
            return
        self.redo_steps.clear()
        if gesture is not None:
            touched = {c.channel for c in changes}
            for i, step in enumerate(reversed(self.undo_steps)):
                # its open step; or its closed one, when it is still the newest
                # (quick repeats of a key, wheel notches: ``Keying`` reuses the id)
                if step.gesture == gesture and (step.open or i == 0):
                    step.changes.extend(changes)
                    step.order = next_order()       # its latest change is now the newest
                    return
                if touched & {c.channel for c in step.changes}:
                    break
        self.undo_steps.append(Step(list(changes), gesture, label, open=gesture is not None))
        if len(self.undo_steps) > self.limit:
            del self.undo_steps[0]

    def end_gesture(self, gesture=None) -> None:
        """Close a gesture's step (or every open step)."""
        for step in self.undo_steps:
            if gesture is None or step.gesture == gesture:
                step.open = False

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
