"""When a device message really arrived, though Python heard of it late.

A MIDI message is stamped by the MIDI library's own thread (rtmidi, in C++)
with the time since the previous message; the Python callback that turns
it into an event may run many milliseconds later, whenever it gets the
interpreter. ``ArrivalClock`` rebuilds each message's arrival on the
process clock: the running sum of the library's deltas plus the smallest
offset seen between that sum and the Python-side clock over the recent
messages (the least delayed callback is the best anchor; the window lets
the two clocks drift apart slowly).
"""

from __future__ import annotations

from collections import deque

WINDOW = 400          # messages the anchor is taken over (2 s of a fader at 200 Hz)
MAX_GAP_S = 5.0       # after a silence this long, the anchor starts again


class ArrivalClock:
    def __init__(self, window: int = WINDOW):
        self._sum = 0.0
        self._offsets: deque[float] = deque(maxlen=window)
        self._last_seen: float | None = None

    def arrival(self, delta_s: float, seen: float) -> float:
        """The arrival of a message ``delta_s`` after the previous one, whose
        callback runs at ``seen`` (process clock); never later than ``seen``."""
        if self._last_seen is None or seen - self._last_seen > MAX_GAP_S or not (
                0.0 <= delta_s < MAX_GAP_S):
            self._sum = 0.0
            self._offsets.clear()
        else:
            self._sum += delta_s
        self._last_seen = seen
        self._offsets.append(seen - self._sum)
        return min(seen, self._sum + min(self._offsets))


class StampClock:
    """Arrival of events stamped by a device clock in milliseconds (the
    window system's key events): an ArrivalClock over the stamps'
    differences. An event without a stamp (0, as synthetic ones have)
    arrived when it is seen."""

    def __init__(self, window: int = WINDOW):
        self._clock = ArrivalClock(window)
        self._last: int | None = None

    def arrival(self, stamp_ms: int, seen: float) -> float:
        if not stamp_ms or stamp_ms <= 0:
            return seen
        last, self._last = self._last, stamp_ms
        delta = (stamp_ms - last) / 1000.0 if last is not None and stamp_ms >= last else -1.0
        return self._clock.arrival(delta, seen)
