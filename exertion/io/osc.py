"""Reading OSC 1.0 packets from the network, where any datagram may be
malformed or hostile.

A strict, bounded reader written from the OSC 1.0 specification
(opensoundcontrol.stanford.edu/spec-1_0): a packet is a message (an
OSC-string address starting with '/', an OSC-string of type tags starting
with ',', then the arguments, each padded to 4 bytes) or a bundle
("#bundle", an 8-byte time tag, then elements each prefixed by its int32
size). Bundles nest at most MAX_DEPTH deep, every size must be positive, a
multiple of 4 and inside the packet, and the whole packet is read in one
pass over its bytes: no packet can make it recurse without end or loop.
python-osc's parser, used before, did both (a deeply nested bundle raised
RecursionError; a negative element size looped forever).
"""

from __future__ import annotations

import struct

MAX_DEPTH = 8            # bundles within bundles
MAX_PACKET = 65536       # a UDP datagram
MAX_ARGS = 4096


class OscError(ValueError):
    """A packet that is not well-formed OSC 1.0."""


def _string(data: bytes, at: int, end: int) -> tuple[str, int]:
    stop = data.find(b"\0", at, end)
    if stop < 0:
        raise OscError("an OSC-string without its terminating zero")
    text = data[at:stop].decode("utf-8", errors="replace")
    nxt = (stop + 4) & ~3
    if nxt > end:
        raise OscError("an OSC-string's padding runs past the end")
    return text, nxt


def _need(at: int, n: int, end: int) -> None:
    if at + n > end:
        raise OscError("an argument runs past the end of the message")


def _message(data: bytes, at: int, end: int, out: list) -> None:
    address, at = _string(data, at, end)
    if not address.startswith("/"):
        raise OscError(f"an address that does not start with '/': {address[:40]!r}")
    if at >= end:                       # no type tags: an old-style message, no arguments
        out.append((address, []))
        return
    tags, at = _string(data, at, end)
    if not tags.startswith(","):
        raise OscError("type tags that do not start with ','")
    if len(tags) - 1 > MAX_ARGS:
        raise OscError("too many arguments")
    args: list = []
    for tag in tags[1:]:
        if tag in "if":
            _need(at, 4, end)
            args.append(struct.unpack_from(">i" if tag == "i" else ">f", data, at)[0])
            at += 4
        elif tag in "hdt":
            _need(at, 8, end)
            args.append(struct.unpack_from({"h": ">q", "d": ">d", "t": ">Q"}[tag], data, at)[0])
            at += 8
        elif tag in "sS":
            s, at = _string(data, at, end)
            args.append(s)
        elif tag == "b":
            _need(at, 4, end)
            n = struct.unpack_from(">i", data, at)[0]
            if n < 0 or at + 4 + n > end:
                raise OscError("a blob whose size runs past the end")
            args.append(bytes(data[at + 4:at + 4 + n]))
            at = (at + 4 + n + 3) & ~3
        elif tag in "cr":
            _need(at, 4, end)
            args.append(struct.unpack_from(">I", data, at)[0])
            at += 4
        elif tag == "T":
            args.append(True)
        elif tag == "F":
            args.append(False)
        elif tag in "NI":
            args.append(None)
        else:
            raise OscError(f"an argument of a type this reader does not take: {tag!r}")
    if at > end:
        raise OscError("arguments run past the end of the message")
    out.append((address, args))


def _element(data: bytes, at: int, end: int, depth: int, out: list) -> None:
    if data.startswith(b"#bundle\0", at):
        if depth >= MAX_DEPTH:
            raise OscError(f"bundles nested more than {MAX_DEPTH} deep")
        at += 16                                   # "#bundle\0" and its time tag
        if at > end:
            raise OscError("a bundle shorter than its header")
        while at < end:
            _need(at, 4, end)
            size = struct.unpack_from(">i", data, at)[0]
            at += 4
            if size <= 0 or size % 4 or at + size > end:
                raise OscError(f"a bundle element of size {size} (of {end - at} bytes left)")
            _element(data, at, at + size, depth + 1, out)
            at += size
    else:
        _message(data, at, end, out)


def messages(data: bytes) -> list[tuple[str, list]]:
    """Every message of a packet, bundles opened, as (address, arguments);
    OscError when the packet is not well-formed."""
    if not isinstance(data, (bytes, bytearray)) or not data:
        raise OscError("an empty packet")
    if len(data) > MAX_PACKET:
        raise OscError("a packet larger than a datagram")
    if len(data) % 4:
        raise OscError("a packet whose size is not a multiple of 4")
    out: list = []
    _element(bytes(data), 0, len(data), 0, out)
    return out
