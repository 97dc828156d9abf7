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

from exertion.io.live import _osc_string


def parse_power(dgram: bytes, power: np.ndarray) -> tuple[bool, bool]:
    """Apply a datagram's power messages to ``power`` (in place); returns
    (any power given, hello asked). Anything else is ignored."""
    from pythonosc.osc_packet import OscPacket, ParseError

    try:
        messages = OscPacket(dgram).messages
    except (ParseError, ValueError, IndexError, struct.error):
        return False, False
    got = hello = False
    for m in messages:
        msg = m.message
        if msg.address == "/exertion/hello":
            hello = True
        if msg.address != "/exertion/power":
            continue
        args = list(msg.params)
        if len(args) == 2 and isinstance(args[0], int) and isinstance(args[1], (int, float)):
            k = args[0]
            if 0 <= k < len(power) and np.isfinite(args[1]):
                power[k] = max(float(args[1]), 0.0)
                got = True
        elif args and all(isinstance(a, (int, float)) for a in args):
            v = np.asarray(args[:len(power)], float)
            ok = np.isfinite(v)
            power[:len(v)][ok] = np.maximum(v[ok], 0.0)
            got = True
    return got, hello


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
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.power = np.zeros(characters)
        self.reply = reply
        self.heard = False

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
            got, asked = parse_power(data, self.power)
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
