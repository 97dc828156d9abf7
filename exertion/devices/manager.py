"""All input devices together: one event queue, their statuses."""

from __future__ import annotations

import queue

from exertion.devices.midi import MidiSurface
from exertion.devices.spacemouse import SpaceMouse


class _NotifyingQueue(queue.SimpleQueue):
    def __init__(self, owner):
        super().__init__()
        self.owner = owner

    def put(self, item, block=True, timeout=None):
        super().put(item, block, timeout)
        notify = self.owner.notify
        if notify is not None:
            notify()


class Devices:
    def __init__(self, midi_system=None, hid_module=None, port: str | None = None,
                 poll_s: float = 1.0):
        self.events = _NotifyingQueue(self)
        self.notify = None  # called (from device threads) after each event
        self.midi = MidiSurface(self.events, midi_system, port=port, poll_s=poll_s)
        self.mouse = SpaceMouse(self.events, hid_module, poll_s=poll_s)

    def start(self):
        self.midi.start()
        self.mouse.start()

    def stop(self):
        self.midi.stop()
        self.mouse.stop()

    def drain(self, limit: int = 1000) -> list:
        out = []
        while len(out) < limit:
            try:
                out.append(self.events.get_nowait())
            except queue.Empty:
                break
        return out

    def status_text(self) -> str:
        return f"{self.midi.status.text} · {self.mouse.status.text}"
