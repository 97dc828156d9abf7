"""All input devices together: one event queue, their statuses."""

from __future__ import annotations

import os
import queue

from exertion.devices.midi import MidiSurface, quiet_alsa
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

    def report(self) -> list[tuple[str, str]]:
        """What ``exertion devices`` prints: (what, state) rows."""
        rows = [("MIDI backend", os.environ.get("MIDO_BACKEND",
                                                "mido.backends.rtmidi (default)"))]
        system = self.midi.system()
        if system is not None:
            try:
                ins = quiet_alsa(system.input_names)
                outs = quiet_alsa(system.output_names)
                rows += [("MIDI inputs", ", ".join(ins) or "none"),
                         ("MIDI outputs", ", ".join(outs) or "none")]
            except (SystemError, OSError, RuntimeError) as e:
                rows.append(("MIDI", f"no MIDI system ({str(e).splitlines()[0]})"))
        self.midi.poll()
        rows.append(("MIDI surface", self.midi.status.text))
        hid = self.mouse.hid_module()
        if hid is not None:
            found = self.mouse.find()
            rows.append(("HID devices", f"{len(hid.enumerate())} found"
                         + (f"; 3D mouse: {found[1]['name']} ({found[1]['layout']} reports)"
                            if found else "; no 3D mouse among them")))
        return rows
