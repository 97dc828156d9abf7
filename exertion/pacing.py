"""Frames sent on a clock, not a sleep per frame.

Frame ``i`` is due at ``start + i / rate``: the wait is until that deadline,
so the time a frame takes to make and send never adds up into drift. A
frame that starts more than one period after its deadline counts as late.
"""

from __future__ import annotations

import time


class Pacer:
    def __init__(self, rate: float, clock=time.perf_counter, sleep=time.sleep):
        if not rate > 0:
            raise ValueError("a pacing rate must be positive")
        self.period = 1.0 / rate
        self.clock, self.sleep = clock, sleep
        self.start = None
        self.late = 0
        self.sent = 0

    def due(self, i: int) -> float:
        if self.start is None:
            self.start = self.clock()
        return self.start + i * self.period

    def wait(self, i: int) -> float:
        """Wait for frame ``i``'s deadline; returns how late it is (s, >= 0)."""
        deadline = self.due(i)
        now = self.clock()
        if deadline > now:
            self.sleep(deadline - now)
            now = self.clock()
        lateness = max(0.0, now - deadline)
        if lateness > self.period:
            self.late += 1
        self.sent += 1
        return lateness

    def rate(self) -> float:
        """Frames per second so far."""
        if self.start is None or self.sent < 2:
            return 0.0
        return (self.sent - 1) / max(self.clock() - self.start, 1e-9)
