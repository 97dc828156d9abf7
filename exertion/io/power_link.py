"""A game's power in, faces out, over OSC (UDP): the live mode without a
motion file.

The game sends, whenever it likes, either ``/exertion/power ,if <character>
<watts>`` or ``/exertion/power ,ff...`` (every character's watts in order).
exertion steps every character on its own clock with the latest power each
has sent, and answers the address the power came from (or a fixed one) with
one bundle per tick: ``/exertion/frame ,i <tick>``, then per character
``/exertion/weights ,if... <character> <weight per channel>``. At the start,
and whenever asked with ``/exertion/hello``, it sends ``/exertion/channels
,s...`` (the channel names, in the weights' order).
"""

from __future__ import annotations

import socket
import struct

import numpy as np

from exertion.io import osc
from exertion.io.live import _osc_string


MAX_POWER_W = 1e5       # a character's power above this is no body's (refused, counted)


def parse_power(dgram: bytes, power: np.ndarray) -> tuple[bool, bool]:
    """Apply a datagram's power messages to ``power`` (in place); returns
    (any power given, hello asked). Anything else is ignored; a packet that
    is not well-formed OSC raises ``osc.OscError``, and a value that is not a
    power (NaN, infinite, beyond MAX_POWER_W) is left out; a negative one is 0."""
    got = hello = False
    for address, args in osc.messages(dgram):
        if address == "/exertion/hello":
            hello = True
        if address != "/exertion/power":
            continue
        nums = [a for a in args if isinstance(a, (int, float)) and not isinstance(a, bool)]
        if len(nums) != len(args) or not args:
            continue
        if len(args) == 2 and isinstance(args[0], int):
            k, v = args[0], float(args[1])
            if 0 <= k < len(power) and _is_power(v):
                power[k] = max(v, 0.0)
                got = True
        else:
            v = np.asarray(args[:len(power)], float)
            ok = np.isfinite(v) & (np.abs(v) <= MAX_POWER_W)
            power[:len(v)][ok] = np.maximum(v[ok], 0.0)
            got = got or bool(ok.any())
    return got, hello


def _is_power(v: float) -> bool:
    """A number a power can be (negative ones count as 0: the body gives no work back)."""
    return bool(np.isfinite(v)) and abs(v) <= MAX_POWER_W


def channels_message(channels) -> bytes:
    tags = "," + "s" * len(channels)
    return _osc_string("/exertion/channels") + _osc_string(tags) + b"".join(
        _osc_string(c) for c in channels)


def weights_bundle(tick: int, weights: np.ndarray) -> bytes:
    """One tick's answer: the frame number, then each character's weights."""
    parts = [b"#bundle\0", struct.pack(">Q", 1)]
    frame = _osc_string("/exertion/frame") + _osc_string(",i") + struct.pack(">i", tick)
    parts += [struct.pack(">i", len(frame)), frame]
    n_ch = weights.shape[1]
    head = _osc_string("/exertion/weights") + _osc_string(",i" + "f" * n_ch)
    for k, row in enumerate(np.asarray(weights, ">f4")):
        msg = head + struct.pack(">i", k) + row.tobytes()
        parts += [struct.pack(">i", len(msg)), msg]
    return b"".join(parts)


class PowerLink:
    """The listening socket and who to answer."""

    def __init__(self, host: str, port: int, characters: int, reply=None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # room for a burst of datagrams (the system may grant less): a flood
        # of junk should not push out the game's power
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.power = np.zeros(characters)
        self.reply = reply
        self.heard = False
        self.dropped = 0            # malformed packets

    def poll(self) -> bool:
        """Read every waiting datagram; True when a hello was asked."""
        hello = False
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return hello
            except OSError:
                return hello
            try:
                got, asked = parse_power(data, self.power)
            except osc.OscError:
                self.dropped += 1            # malformed: dropped, counted, never fatal
                continue
            if got or asked:
                if self.reply is None or not self.heard:
                    self.answer_to = self.reply or addr
                self.heard = self.heard or got
                hello = hello or asked

    def send(self, data: bytes) -> bool:
        target = self.reply or getattr(self, "answer_to", None)
        if target is None:
            return False
        try:
            self.sock.sendto(data, target)
            return True
        except OSError:
            return False

    def close(self):
        self.sock.close()
