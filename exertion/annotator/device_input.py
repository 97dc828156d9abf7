"""The MIDI surface and the 3D mouse, wired into the window: one trigger
(the device threads' queued signal) drains their events into the Qt-free
``DeviceRouter``. Soft takeover is rechecked as each fader event arrives
and on the window's tick, which also drives the LEDs.
"""

from __future__ import annotations

from PySide6.QtCore import QObject, Qt

from exertion.devices.profile import profile_toml
from exertion.devices.router import DeviceRouter, learned_profile_path
from exertion.io.atomic import atomic_write_text


class DeviceInput(QObject):
    def __init__(self, window, devices):
        super().__init__(window)
        self.w = window
        self.devices = devices
        self.router = DeviceRouter(window.controller, devices, keep=self._keep_profile)
        if devices is None:
            return
        window.status_devices.setText(devices.status_text())
        # a device thread says "events are waiting": queued to the UI thread,
        # so a fader move is applied at once, not at the next tick
        window.device_event.connect(self.drain, Qt.ConnectionType.QueuedConnection)
        devices.notify = window.device_event.emit

    # what the window and tests read
    @property
    def positions(self) -> dict[str, float]:
        return self.router.positions

    @property
    def learn(self):
        return self.router.learn

    def start_learn(self) -> str:
        return self.router.start_learn()

    def cancel_learn(self) -> str | None:
        return self.router.cancel_learn()

    def stop(self):
        """Stop the devices' threads (the window closes)."""
        if self.devices is not None:
            self.devices.notify = None
            self.devices.stop()

    def drain(self):
        """Apply every waiting event, then redraw once: a burst of fader
        messages is applied without a redraw after each, and an idle window
        (whose tick has slowed) still shows a fader at once."""
        if self.devices is None:
            return
        events = self.devices.drain()
        for e in events:
            self.router.handle(e)
        if events:
            self.w._refresh()
            self.w._retime()

    def upkeep(self, now: float):
        if self.devices is not None:
            self.router.upkeep(now)

    @staticmethod
    def _keep_profile(profile) -> str:
        path = learned_profile_path(profile)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, profile_toml(profile, "learned by exertion (MIDI learn)"))
        return str(path)
