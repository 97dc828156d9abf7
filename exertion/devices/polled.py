"""The lifecycle both devices share: a daemon thread that looks for the
device every ``poll_s`` until stopped, and a status that is announced as
an event whenever its text changes."""

from __future__ import annotations

import queue
import threading

from exertion.devices.events import Status

JOIN_TIMEOUT_S = 3.0


class PolledDevice:
    kind = "device"             # the status's device name ("midi", "3d mouse")
    thread_name = "device-poll"

    def __init__(self, events: queue.SimpleQueue, poll_s: float, status: str):
        self.events = events
        self.poll_s = poll_s
        self.status = Status(self.kind, status)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._thread = threading.Thread(target=self.run, name=self.thread_name, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Ask the thread to end and wait for it (bounded), then let go of
        the device."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=JOIN_TIMEOUT_S)
        self.close()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def wait(self, seconds: float | None = None) -> bool:
        """Sleep until the next poll (or until stopped); True when stopping."""
        return self._stop.wait(self.poll_s if seconds is None else seconds)

    def run(self) -> None:
        """The thread: poll until stopped (devices that block while reading
        override it)."""
        while not self.stopping:
            self.poll()
            self.wait()

    def poll(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Let go of the device (ports, handles); nothing by default."""

    def set_status(self, text: str, ok: bool = False) -> None:
        if text != self.status.text:
            self.status = Status(self.kind, text, ok)
            self.events.put(self.status)
