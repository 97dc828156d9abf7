"""Soft takeover for faders that are not motorised.

After a seek (or any change not made by this fader) the fader's position
rarely equals the channel's value. Pick-up semantics: the fader moves the
value only once it reaches it - its position comes within a tolerance of
the value (3/127, as Mixxx) or crosses it between two messages. Until then
the UI shows the fader's position beside the value.
"""

from __future__ import annotations

from dataclasses import dataclass

TOLERANCE = 3 / 127


@dataclass
class Takeover:
    enabled: bool = True
    picked: bool = False
    position: float | None = None   # last known fader position

    def release(self) -> None:
        """The value changed under the fader (seek, undo, other input)."""
        self.picked = False

    def feed(self, position: float, current: float) -> bool:
        """A new fader position; True if it should set the value now."""
        previous, self.position = self.position, position
        if not self.enabled or self.picked:
            self.picked = True
            return True
        crossed = previous is not None and (previous - current) * (position - current) <= 0
        if abs(position - current) <= TOLERANCE or crossed:
            self.picked = True
            return True
        return False
