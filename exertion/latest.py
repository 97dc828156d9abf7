"""A mailbox that keeps only the newest request: a worker thread serving it
never falls behind a burst (fader moves, seeks, playhead hints), it always
works on what is wanted now."""

from __future__ import annotations

import threading


IDLE = object()   # take() timed out with nothing asked


class Latest:
    def __init__(self):
        self._cond = threading.Condition()
        self._item = None
        self._stopped = False

    def put(self, item) -> None:
        """Replace whatever is waiting."""
        with self._cond:
            self._item = item
            self._cond.notify()

    def take(self, timeout: float | None = None):
        """Wait for a request; None once stopped, IDLE after ``timeout`` s
        with nothing asked."""
        with self._cond:
            while self._item is None and not self._stopped:
                if not self._cond.wait(timeout) and self._item is None and not self._stopped:
                    return IDLE
            if self._stopped:
                return None
            item, self._item = self._item, None
            return item

    def peek(self):
        """The waiting request, left waiting (None if there is none)."""
        with self._cond:
            return self._item

    @property
    def stopped(self) -> bool:
        return self._stopped

    @property
    def newer_waiting(self) -> bool:
        """A newer request (or stop) arrived: the current work is stale."""
        return self._item is not None or self._stopped

    def stop(self) -> None:
        with self._cond:
            self._stopped = True
            self._cond.notify()
