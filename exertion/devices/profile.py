"""MIDI surface profiles (TOML data files): which CC does what."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from exertion.devices.events import TRANSPORT
from exertion.errors import InputError
from exertion.tomlfile import read_toml

HERE = Path(__file__).with_name("profiles")


@dataclass
class Profile:
    name: str
    match: list[str]
    exclude: list[str] = field(default_factory=list)
    channel: int = 0
    leds: bool = False
    faders: list[int] = field(default_factory=list)
    knobs: list[int] = field(default_factory=list)   # the surface's knobs: no function yet
    select: list[int] = field(default_factory=list)
    key_here: list[int] = field(default_factory=list)
    delete_here: list[int] = field(default_factory=list)
    transport: dict[str, int] = field(default_factory=dict)

    def matches(self, port_name: str) -> bool:
        low = port_name.lower()
        return (any(m.lower() in low for m in self.match)
                and not any(x.lower() in low for x in self.exclude))

    def decode(self, cc: int):
        """(kind, index or action) for a control number, or None."""
        for kind in ("faders", "select", "key_here", "delete_here"):
            lst = getattr(self, kind)
            if cc in lst:
                return kind, lst.index(cc)
        for action, num in self.transport.items():
            if num == cc:
                return "transport", action
        return None

    def led_cc(self, action: str) -> int | None:
        return self.transport.get(action) if self.leds else None


def load_profile(path: str | Path) -> Profile:
    path = Path(path)
    data = read_toml(path)
    transport = data.pop("transport", {}) or {}
    bad = [k for k in transport if k not in TRANSPORT]
    if bad:
        raise InputError(f"{path}: transport.{bad[0]}: unknown action (known: "
                         f"{', '.join(TRANSPORT)})")
    known = set(Profile.__dataclass_fields__) - {"transport"}
    unknown = [k for k in data if k not in known]
    if unknown:
        raise InputError(f"{path}: {unknown[0]}: unknown field (known: {', '.join(sorted(known))})")
    for k in ("faders", "knobs", "select", "key_here", "delete_here"):
        v = data.get(k, [])
        if not isinstance(v, list) or not all(isinstance(x, int) and 0 <= x < 128 for x in v):
            raise InputError(f"{path}: {k}: expected a list of control numbers 0-127")
    if "name" not in data:
        raise InputError(f"{path}: name: missing (required)")
    return Profile(transport={k: int(v) for k, v in transport.items()}, **data)


def builtin_profiles() -> list[Profile]:
    return [load_profile(HERE / f"{n}.toml") for n in ("nanokontrol2", "nanokontrol")]


def generic_profile() -> Profile:
    return load_profile(HERE / "generic.toml")
