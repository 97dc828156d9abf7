"""Plain device events."""

from __future__ import annotations

from dataclasses import dataclass

TRANSPORT = ("play", "stop", "rewind", "fast_forward", "record", "cycle", "marker_set",
             "previous", "next")


@dataclass(frozen=True)
class ChannelValue:
    index: int        # fader number (0 = the first channel)
    value: float      # 0..1
    source: str = ""
    time: float = 0.0


@dataclass(frozen=True)
class Transport:
    action: str       # one of TRANSPORT
    source: str = ""
    time: float = 0.0


@dataclass(frozen=True)
class Shuttle:
    speed: float      # signed, x real time; 0 = stop shuttling
    source: str = ""
    time: float = 0.0


@dataclass(frozen=True)
class Jog:
    frames: int       # signed
    source: str = ""
    time: float = 0.0


@dataclass(frozen=True)
class Button:
    name: str         # select, key_here, delete_here, play_pause ... with an index
    index: int = -1
    source: str = ""
    time: float = 0.0


@dataclass(frozen=True)
class Control:
    """A raw control change, sent only while the surface is learning (MIDI learn)."""

    cc: int
    value: int        # 0..127
    source: str = ""
    time: float = 0.0


@dataclass(frozen=True)
class Status:
    device: str       # "midi" or "3d mouse"
    text: str         # what the status bar says
    ok: bool = False
