"""Blend-shape frames on the wire, as engines and avatar apps receive them.

- VMC protocol (OSC over UDP): one bundle per frame, ``/VMC/Ext/Blend/Val
  ,sf name value`` per shape, then ``/VMC/Ext/Blend/Apply``. Names are
  ARKit's "PerfectSync" ones by default, VRM 0 presets, or a file's.
- Live Link Face (Unreal's Apple ARKit plugin): version 6 packets of 61
  big-endian floats in ARKit's order.
Facts: ``../shared/spec/live.md``. python-osc builds the same bytes (the
tests compare); the encoder here keeps each name's message prefix, so a
frame costs a float per shape: 1000 characters fit in a 60 Hz frame.
"""

from __future__ import annotations

import functools
import socket
import struct
import uuid
from fractions import Fraction
from pathlib import Path

import numpy as np

from exertion.arkit import ALL
from exertion.arkit import CHANNELS as ARKIT
from exertion.errors import InputError
from exertion.tomlfile import read_toml

VMC_PORT, LIVELINK_PORT = 39539, 11111
# VRM 0 presets (VSeeFace and the like): the nearest each channel has
VRM = {"mouth_open": [("A", 1.0)], "mouth_stretch": [("I", 1.0)],
       "eye_squint": [("Blink", 0.45)], "brows": [("Angry", 0.6)],
       "blink": [("Blink", 1.0)], "mouth_expiration": [("O", 0.6)]}


def stream_names(kind: str) -> dict[str, list[tuple[str, float]]]:
    """channel -> [(shape name, weight)]: ``arkit``, ``vrm``, or a TOML file
    with a [names] table (``mouth_open = { JawOpen = 1.0 }``)."""
    if kind == "arkit":
        return {c: list(v) for c, v in ARKIT.items()}
    if kind == "vrm":
        return {c: list(v) for c, v in VRM.items()}
    path = Path(kind)
    data = read_toml(path, InputError)
    table = data.get("names")
    if not isinstance(table, dict):
        raise InputError(f"{path}: expected a [names] table of channel = {{ name = weight }}")
    out = {}
    for channel, names in table.items():
        if not isinstance(names, dict) or not all(
                isinstance(w, (int, float)) and not isinstance(w, bool)
                for w in names.values()):
            raise InputError(f"{path}: names.{channel}: expected {{ name = weight, ... }}")
        bad = [n for n, w in names.items() if not (np.isfinite(w) and abs(w) <= 100)]
        if bad:
            raise InputError(f"{path}: names.{channel}.{bad[0]}: {names[bad[0]]} is not a "
                             "weight (a finite number, at most 100 either way)")
        out[channel] = [(str(n), float(w)) for n, w in names.items()]
    return out


def shape_values(names: dict[str, list[tuple[str, float]]], values: dict) -> dict[str, float]:
    """Shape name -> value in [0, 1] for one frame's channel values, in the
    order the names were given."""
    out: dict[str, float] = {}
    for channel, entries in names.items():
        v = values.get(channel)
        if v is None:
            continue
        for name, w in entries:
            out[name] = out.get(name, 0.0) + w * float(v)
    return {k: min(max(v, 0.0), 1.0) for k, v in out.items()}


def _osc_string(s: str) -> bytes:
    b = s.encode("utf-8") + b"\0"
    return b + b"\0" * (-len(b) % 4)


class VmcEncoder:
    """VMC bundles for a fixed list of shape names."""

    VAL, APPLY = "/VMC/Ext/Blend/Val", "/VMC/Ext/Blend/Apply"

    def __init__(self, names: list[str]):
        self.names = list(names)
        head = _osc_string(self.VAL) + _osc_string(",sf")
        # per name: element size, address, type tags, the name; the float follows
        self._prefix = []
        for n in self.names:
            msg = head + _osc_string(n)
            self._prefix.append(struct.pack(">i", len(msg) + 4) + msg)
        apply_msg = _osc_string(self.APPLY) + _osc_string(",")
        self._apply = struct.pack(">i", len(apply_msg)) + apply_msg
        self._start = b"#bundle\0" + struct.pack(">Q", 1)       # time tag: immediately

    def bundle(self, values) -> bytes:
        """One frame: ``values`` in the order of ``names``."""
        parts = [self._start]
        for prefix, v in zip(self._prefix, values):
            parts.append(prefix)
            parts.append(struct.pack(">f", v))
        parts.append(self._apply)
        return b"".join(parts)

    def bundles(self, values: np.ndarray) -> np.ndarray:
        """Many characters' frames at once: ``values`` (characters, names) ->
        (characters, bundle bytes) uint8, each row one bundle."""
        if not hasattr(self, "_template"):
            blank = self.bundle([0.0] * len(self.names))
            self._template = np.frombuffer(blank, np.uint8)
            at, self._offsets = len(self._start), []
            for prefix in self._prefix:
                at += len(prefix)
                self._offsets.append(at)
                at += 4
        values = np.asarray(values, dtype=">f4")
        out = np.tile(self._template, (len(values), 1))
        raw = values.view(np.uint8).reshape(len(values), -1, 4)
        for j, at in enumerate(self._offsets):
            out[:, at:at + 4] = raw[:, j]
        return out


@functools.cache
def machine_device_id() -> str:
    """This machine's Live Link device id: a UUID as the iPhone app sends (36
    characters; common receivers such as PyLiveLinkFace read it as one, the
    subject's length at byte 41; Unreal's own path takes any length), the
    same every run (made from the host name), so Unreal lists one source per
    machine and two machines streaming to one editor stay apart."""
    return str(uuid.uuid5(uuid.NAMESPACE_DNS, f"{socket.gethostname()}.live.exertion")).upper()


def parse_device_id(text: str) -> str:
    """``--device-id``: a UUID in any of its spellings, sent as the app does
    (36 characters, upper case)."""
    try:
        return str(uuid.UUID(text.strip())).upper()
    except ValueError:
        raise InputError(f"--device-id {text[:60]}: not a UUID (such as "
                         f"{machine_device_id()}, this machine's)") from None


def livelink_packet(values61, frame: int, fps: float, subject: str = "exertion",
                    device: str | None = None) -> bytes:
    """A Live Link Face packet (version 6): ARKit's 61 values in order, from
    ``device`` (this machine's id by default)."""
    device = device or machine_device_id()
    values61 = np.asarray(values61, dtype=">f4")
    if values61.shape != (len(ALL),):
        raise ValueError(f"a Live Link Face packet holds {len(ALL)} values")
    d, s = device.encode("utf-8"), subject.encode("utf-8")
    rate = Fraction(float(fps)).limit_denominator(1001)   # 30, 120, 30000/1001 ...
    num, den = rate.numerator, rate.denominator
    return (struct.pack(">B", 6) + struct.pack(">i", len(d)) + d + struct.pack(">i", len(s)) +
            s + struct.pack(">ifiiB", int(frame), 0.0, num, den, len(ALL)) +
            values61.tobytes())


def livelink_packets(values: np.ndarray, frame: int, fps: float,
                     subjects: list[str], device: str | None = None) -> np.ndarray:
    """Many characters' packets at once (subjects of one length, such as
    ``c0001``): (characters, packet bytes) uint8."""
    device = device or machine_device_id()
    lengths = {len(s.encode("utf-8")) for s in subjects}
    if len(lengths) != 1:
        raise ValueError("subjects of one length (pad them: c0001, c0002 ...)")
    first = np.frombuffer(livelink_packet(np.zeros(len(ALL)), frame, fps, subjects[0],
                                          device), np.uint8)
    out = np.tile(first, (len(subjects), 1))
    d = len(device.encode("utf-8"))
    at = 1 + 4 + d + 4
    names = np.frombuffer(b"".join(s.encode("utf-8") for s in subjects), np.uint8)
    out[:, at:at + lengths.pop()] = names.reshape(len(subjects), -1)
    body = len(first) - 4 * len(ALL)
    out[:, body:] = np.asarray(values, dtype=">f4").view(np.uint8).reshape(len(subjects), -1)
    return out


def parse_address(text: str, default_port: int, what: str) -> tuple[str, int]:
    """``HOST:PORT``, ``HOST``, ``:PORT``, ``[IPv6]:PORT``, ``[IPv6]`` -> (host, port)."""
    if text.startswith("["):
        inside, close, rest = text[1:].partition("]")
        if not close or (rest and not rest.startswith(":")):
            raise InputError(f"{what} {text}: expected [IPv6 address]:PORT")
        host, port = inside, rest[1:] if rest else str(default_port)
        if not host:
            raise InputError(f"{what} {text}: expected [IPv6 address]:PORT")
        return _port(host, port, text, what)
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = text, str(default_port)
    elif ":" in host:                     # a bare IPv6 address: no port given
        host, port = text, str(default_port)
    return _port(host or "127.0.0.1", port, text, what)


def _port(host: str, port: str, text: str, what: str) -> tuple[str, int]:
    try:
        p = int(port)
        if not 0 < p < 65536:
            raise ValueError
    except ValueError:
        raise InputError(f"{what} {text}: expected HOST:PORT with a port from 1 to 65535") \
            from None
    return host, p


class UdpOut:
    """UDP datagrams to a stream's targets: one socket per address family
    (IPv4 ones may broadcast). A target that cannot be sent to (nobody
    listening, no route, a message too long) costs a count and, the first
    time, one line through ``say``; never the stream."""

    def __init__(self, say=None):
        self.say = say
        self.socks: dict[int, socket.socket] = {}
        self.failed: dict[tuple, int] = {}

    def _sock(self, host: str) -> socket.socket:
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        sock = self.socks.get(family)
        if sock is None:
            sock = socket.socket(family, socket.SOCK_DGRAM)
            if family == socket.AF_INET:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
            self.socks[family] = sock
        return sock

    def send(self, data: bytes, addr: tuple[str, int]) -> bool:
        try:
            self._sock(addr[0]).sendto(data, addr)
            return True
        except OSError as e:
            n = self.failed.get(addr, 0)
            self.failed[addr] = n + 1
            if n == 0 and self.say is not None:
                self.say(f"cannot send to {addr[0]}:{addr[1]} ({e.strerror or e}); "
                         "counted, still trying")
            return False

    @property
    def errors(self) -> int:
        return sum(self.failed.values())

    def close(self) -> None:
        for s in self.socks.values():
            s.close()
