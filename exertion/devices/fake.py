"""Fake hardware with the real interfaces, for tests and demos: a MIDI
system whose ports feed messages and record what is sent, and a hidapi
module whose devices feed report bytes."""

from __future__ import annotations

import queue
import threading


class FakePort:
    def __init__(self, name, callback=None):
        self.name = name
        self.callback = callback
        self.sent = []
        self.closed = False

    def feed(self, msg):
        if self.callback is not None and not self.closed:
            self.callback(msg)

    def send(self, msg):
        self.sent.append(msg)

    def close(self):
        self.closed = True


class FakeMidi:
    """The part of mido's API the surface uses."""

    def __init__(self, inputs=(), outputs=None, fail: str | None = None):
        self.inputs = list(inputs)
        self.outputs = list(outputs if outputs is not None else inputs)
        self.fail = fail
        self.opened: dict[str, FakePort] = {}
        self.out_ports: dict[str, FakePort] = {}

    def get_input_names(self):
        if self.fail:
            raise SystemError(self.fail)
        return list(self.inputs)

    def get_output_names(self):
        return list(self.outputs)

    def open_input(self, name, callback=None):
        port = FakePort(name, callback)
        self.opened[name] = port
        return port

    def open_output(self, name):
        port = FakePort(name)
        self.out_ports[name] = port
        return port


class FakeHidDevice:
    def __init__(self, owner, info):
        self.owner = owner
        self.info = info
        self.written = []

    def open_path(self, path):
        if self.owner.refuse:
            raise OSError("open failed")
        self.owner.current = self

    def read(self, size, timeout_ms=0):
        if self.owner.unplugged.is_set():
            raise OSError("read error")
        try:
            return list(self.owner.reports.get(timeout=timeout_ms / 1000))
        except queue.Empty:
            return []

    def write(self, data):
        self.written.append(bytes(data))

    def close(self):
        pass


class FakeHid:
    """The part of hidapi's module API the 3D mouse uses."""

    def __init__(self, vid=0x256F, pid=0xC635, present=True):
        self.vid, self.pid = vid, pid
        self.present = present
        self.refuse = False
        self.reports: queue.Queue = queue.Queue()
        self.unplugged = threading.Event()
        self.current = None

    def enumerate(self):
        if not self.present:
            return []
        return [{"vendor_id": self.vid, "product_id": self.pid, "path": b"fake0",
                 "product_string": "fake"}]

    def device(self):
        return FakeHidDevice(self, None)

    def feed(self, report: bytes):
        self.reports.put(report)

    def unplug(self):
        self.present = False
        self.unplugged.set()

    def plug(self):
        self.unplugged.clear()
        self.present = True
