"""Parameter types and parsers of the command line.

Every number a user types is checked for being finite and inside its range
(click's FloatRange lets NaN and infinity through), so a typo is one line
naming the allowed range, never a silent NaN curve.
"""

from __future__ import annotations

import math

import click

from exertion.errors import InputError
from exertion.io.guard import check_output
from exertion.io.jsonsafe import dumps

LOAD_PLACES = ("left", "right", "back")
MAX_LOAD_KG = 200.0
MAX_EXPRESSIVITY = 5.0


class Number(click.ParamType):
    """A finite number, optionally inside [lo, hi] (with a unit to name)."""

    name = "number"

    def __init__(self, lo: float | None = None, hi: float | None = None, unit: str = "",
                 integer: bool = False):
        self.lo, self.hi, self.unit, self.integer = lo, hi, unit, integer

    def allowed(self) -> str:
        u = f" {self.unit}" if self.unit else ""
        if self.lo is not None and self.hi is not None:
            return f"{self.lo:g} to {self.hi:g}{u}"
        if self.lo is not None:
            return f"at least {self.lo:g}{u}"
        if self.hi is not None:
            return f"at most {self.hi:g}{u}"
        return "a finite number"

    def convert(self, value, param, ctx):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            x = float(value)
        else:
            try:
                x = float(str(value).strip())
            except ValueError:
                self.fail(f"{value!r} is not a number (allowed: {self.allowed()})", param, ctx)
        if not math.isfinite(x):
            self.fail(f"{value} is not a finite number (allowed: {self.allowed()})", param, ctx)
        if self.integer and x != int(x):
            self.fail(f"{value} is not a whole number (allowed: {self.allowed()})", param, ctx)
        if (self.lo is not None and x < self.lo) or (self.hi is not None and x > self.hi):
            self.fail(f"{value} is out of range (allowed: {self.allowed()})", param, ctx)
        return int(x) if self.integer else x

    def __repr__(self):
        return f"Number({self.lo}, {self.hi})"


class Height(Number):
    """A body height in m (0.5-2.6) or cm (50-260)."""

    name = "height"

    def __init__(self):
        super().__init__(0.5, 260)

    def allowed(self) -> str:
        return "a height in m, 0.5 to 2.6, or in cm, 50 to 260"

    def convert(self, value, param, ctx):
        x = super().convert(value, param, ctx)
        if 2.6 < x < 50:
            self.fail(f"{value} is out of range (allowed: {self.allowed()})", param, ctx)
        return x


HEIGHT = Height()


class OutputPath(click.ParamType):
    """A file (or folder) a command may write: not a folder where a file is
    wanted, its folder exists, the right ending, and never a session's own
    file or anything under its annotations/ or poses/ (any session folder
    around the path is found by its session.toml). A command also checks it
    against its own inputs (``io.guard.check_output(inputs=...)``)."""

    name = "path"

    def __init__(self, suffixes: tuple[str, ...] | None = None, folder: bool = False,
                 marker: str | None = None):
        self.suffixes, self.folder, self.marker = suffixes, folder, marker

    def convert(self, value, param, ctx):
        try:
            return str(check_output(value, folder=self.folder, suffixes=self.suffixes,
                                    what=param.opts[0] if param is not None else "-o",
                                    marker=self.marker))
        except InputError as e:
            self.fail(str(e), param, ctx)


def height_cm(value: float, hint: str = "--height") -> float:
    """A body height given in m (0.5-2.6) or cm (50-260), in cm."""
    if 0.5 <= value <= 2.6:
        return value * 100
    if 50 <= value <= 260:
        return value
    raise click.BadParameter(f"{value:g} is out of range (allowed: a height in m, 0.5 to 2.6, "
                             "or in cm, 50 to 260)", param_hint=hint)


def parse_loads(loads) -> dict[str, float]:
    """``WHERE=KG`` items (left, right, back) as {place: kg}."""
    out: dict[str, float] = {}
    for item in loads:
        where, sep, kg = (x.strip() for x in item.partition("="))
        if not sep or where not in LOAD_PLACES:
            raise click.BadParameter(f"{item}: expected WHERE=KG, WHERE one of "
                                     f"{', '.join(LOAD_PLACES)}", param_hint="--load")
        try:
            value = float(kg)
        except ValueError:
            raise click.BadParameter(f"{item}: {kg!r} is not a number", param_hint="--load") \
                from None
        if not (math.isfinite(value) and 0 <= value <= MAX_LOAD_KG):
            raise click.BadParameter(f"{item}: out of range (allowed: 0 to {MAX_LOAD_KG:g} kg)",
                                     param_hint="--load")
        out[where] = value
    return out


def parse_expressivity(text: str | None, channels) -> dict[str, float] | None:
    """``V,V,..`` in the model's channel order or ``CH=V,..`` pairs."""
    if not text:
        return None
    items = [x.strip() for x in text.split(",") if x.strip()]
    hint = "--expressivity"
    if all("=" in x for x in items):
        pairs = [tuple(y.strip() for y in x.partition("=")[::2]) for x in items]
        for ch, _ in pairs:
            if ch not in channels:
                raise click.BadParameter(f"{ch}: not a channel of the model "
                                         f"({', '.join(channels)})", param_hint=hint)
    elif any("=" in x for x in items):
        raise click.BadParameter(f"{text}: give all values in channel order or all as "
                                 "channel=value", param_hint=hint)
    else:
        if len(items) != len(channels):
            raise click.BadParameter(f"{len(items)} values for {len(channels)} channels "
                                     f"({', '.join(channels)})", param_hint=hint)
        pairs = list(zip(channels, items))
    out = {}
    for ch, v in pairs:
        try:
            x = float(v)
        except ValueError:
            raise click.BadParameter(f"{ch}={v}: not a number", param_hint=hint) from None
        if not (math.isfinite(x) and 0 <= x <= MAX_EXPRESSIVITY):
            raise click.BadParameter(f"{ch}={v}: out of range (allowed: 0 to "
                                     f"{MAX_EXPRESSIVITY:g})", param_hint=hint)
        out[ch] = x
    return out


def fmt_s(s: float | None) -> str:
    """Seconds as m:ss.ss for people."""
    if s is None:
        return "-"
    m, sec = divmod(float(s), 60)
    return f"{int(m)}:{sec:05.2f}"


def to_json(obj) -> str:
    """Strict JSON for ``--json``: a value that is not a finite number is null
    (never NaN or Infinity, which JSON readers refuse)."""
    return dumps(obj, indent=2)
