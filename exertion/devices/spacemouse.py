"""A 3D mouse (3Dconnexion, read with hidapi) as a jog/shuttle wheel.

- Twist (Rz) -> shuttle: a dead zone of 12 % of the travel, then speed
  rising with the square of the twist up to 8x real time (the top of the
  transport's ladder), signed; back in the dead zone -> shuttle stops.
- Push left/right (Tx) past half the travel -> jog one frame, repeating
  every 150 ms while held (every 50 ms when pushed fully).
- Button 1 -> play/pause, button 2 -> key here.
- Reports stop while the cap is still: the last state holds (no decay).
- Unplugged (read fails) -> status, and the device is looked for again
  every second. Opening refused on Linux -> the udev rule to add.
"""

from __future__ import annotations

import queue
import struct
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

from exertion.devices.events import Button, Jog, Shuttle
from exertion.devices.polled import PolledDevice

TABLE = Path(__file__).with_name("spacemouse.toml")
FULL = 350.0
DEAD = 0.12
MAX_SPEED = 8.0
UDEV = ('SUBSYSTEM=="hidraw", ATTRS{idVendor}=="256f", TAG+="uaccess" and the same for '
        '046d, in /etc/udev/rules.d/99-spacemouse.rules; then unplug and replug')


def device_table() -> dict[tuple[int, int], dict]:
    data = tomllib.loads(TABLE.read_text(encoding="utf-8"))
    return {(d["vid"], d["pid"]): d for d in data["device"]}


@dataclass
class State:
    axes: list  # tx, ty, tz, rx, ry, rz in -1..1
    buttons: int = 0


def parse(report: bytes, layout: str, state: State) -> bool:
    """Update ``state`` from one HID report; True if it was understood."""
    if not report:
        return False
    rid = report[0]
    if rid == 1 and layout == "combined" and len(report) >= 13:
        state.axes = [v / FULL for v in struct.unpack("<6h", bytes(report[1:13]))]
        return True
    if rid == 1 and len(report) >= 7:
        state.axes[0:3] = [v / FULL for v in struct.unpack("<3h", bytes(report[1:7]))]
        return True
    if rid == 2 and len(report) >= 7:
        state.axes[3:6] = [v / FULL for v in struct.unpack("<3h", bytes(report[1:7]))]
        return True
    if rid == 3 and len(report) >= 2:
        state.buttons = int.from_bytes(bytes(report[1:3]), "little")
        return True
    return False


def shuttle_speed(twist: float) -> float:
    a = abs(twist)
    if a <= DEAD:
        return 0.0
    x = min((a - DEAD) / (1 - DEAD), 1.0)
    return (1 if twist > 0 else -1) * MAX_SPEED * x * x


class SpaceMouse(PolledDevice):
    """A 3D mouse as jog/shuttle: looked for every ``poll_s``; once open,
    its reports are read (20 ms timeout) on this thread until it goes."""

    kind = "3d mouse"
    thread_name = "spacemouse"

    def __init__(self, events: queue.SimpleQueue, hid_module=None, poll_s: float = 1.0):
        super().__init__(events, poll_s, "no 3D mouse")
        self._hid = hid_module
        self.table = device_table()
        self.name = None
        self.state = State([0.0] * 6)
        self._speed = 0.0
        self._jog_next = 0.0
        self._buttons = 0

    def hid_module(self):
        if self._hid is None:
            try:
                import hid

                self._hid = hid
            except ImportError:
                self.set_status("no HID support installed (hidapi)")
        return self._hid

    def find(self):
        hid = self.hid_module()
        if hid is None:
            return None
        for info in hid.enumerate():
            key = (info.get("vendor_id"), info.get("product_id"))
            if key in self.table:
                return info, self.table[key]
        return None

    def run(self):
        while not self.stopping:
            found = self.find()
            if found is None:
                if self.name is not None:
                    self.set_status(f"3D mouse unplugged ({self.name}): waiting")
                elif self.status.text != "no HID support installed (hidapi)":
                    self.set_status("no 3D mouse")
                self.wait()
                continue
            info, spec = found
            dev = self._hid.device()
            try:
                dev.open_path(info["path"])
            except (OSError, IOError) as e:
                self.set_status(f"cannot open {spec['name']} ({e}): on Linux add the udev "
                                 f"rule {UDEV}")
                self.wait()
                continue
            self.name = spec["name"]
            self.set_status(f"3D mouse: {spec['name']}", ok=True)
            try:
                self._read(dev, spec["layout"])
            except (OSError, IOError, ValueError):
                self.set_status(f"3D mouse unplugged ({self.name}): waiting")
                self._stop_shuttle()
            finally:
                try:
                    dev.close()
                except Exception:
                    pass

    def _read(self, dev, layout):
        while not self.stopping:
            data = dev.read(64, 20)
            now = time.perf_counter()
            if data:
                parse(bytes(data), layout, self.state)
            self.update(now)

    def update(self, now: float) -> None:
        """Turn the held state into events (also when no report came)."""
        src = self.name or "3d mouse"
        speed = round(shuttle_speed(self.state.axes[5]), 2)
        if abs(speed - self._speed) >= 0.05 or (speed == 0) != (self._speed == 0):
            self._speed = speed
            self.events.put(Shuttle(speed, src, now))
        push = self.state.axes[0]
        if abs(push) > 0.5:
            if now >= self._jog_next:
                self.events.put(Jog(1 if push > 0 else -1, src, now))
                self._jog_next = now + (0.05 if abs(push) > 0.9 else 0.15)
        else:
            self._jog_next = 0.0
        pressed = self.state.buttons & ~self._buttons
        self._buttons = self.state.buttons
        if pressed & 1:
            self.events.put(Button("play_pause", -1, src, now))
        if pressed & 2:
            self.events.put(Button("key_here", -1, src, now))

    def _stop_shuttle(self):
        if self._speed != 0:
            self._speed = 0.0
            self.events.put(Shuttle(0.0, self.name or "3d mouse", time.perf_counter()))
