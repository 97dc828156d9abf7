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


def user_profile_dir() -> Path:
    """Where MIDI learn keeps the user's profiles (``~/.config/exertion/midi``)."""
    import platformdirs

    return Path(platformdirs.user_config_dir("exertion")) / "midi"


def builtin_profiles(user_dir: Path | None = None) -> list[Profile]:
    """The user's learned profiles (``user_dir/*.toml``) first, then the built-in
    ones: a learned nanoKONTROL2 wins over the factory one. A user file with
    a problem is skipped."""
    own = []
    for f in sorted(user_dir.glob("*.toml")) if user_dir and user_dir.is_dir() else ():
        try:
            own.append(load_profile(f))
        except InputError:
            continue
    return own + [load_profile(HERE / f"{n}.toml") for n in ("nanokontrol2", "nanokontrol")]


def profile_toml(p: Profile, note: str = "") -> str:
    """A profile as the TOML file it is read from."""
    import tomlkit

    doc = tomlkit.document()
    if note:
        doc.add(tomlkit.comment(note))
    for k in ("name", "match", "exclude", "channel", "leds", "faders", "knobs", "select",
              "key_here", "delete_here"):
        doc[k] = getattr(p, k)
    doc["transport"] = dict(p.transport)
    return tomlkit.dumps(doc)


def generic_profile() -> Profile:
    return load_profile(HERE / "generic.toml")
