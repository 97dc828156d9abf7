"""Field checks that collect precise problems: ``file: field: problem``.

Used by the session and annotation readers so that ``exertion check`` can
name every problem at once, each with the file, the dotted field path and
what was expected.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

_MISSING = object()


def shown(value) -> str:
    """A value as the user wrote it: strings quoted, tables and lists named."""
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    return str(value)


class Checker:
    def __init__(self, file: str):
        self.file = file
        self.problems: list[str] = []

    def problem(self, field: str, message: str) -> None:
        self.problems.append(f"{self.file}: {field}: {message}" if field else
                             f"{self.file}: {message}")

    @property
    def ok(self) -> bool:
        return not self.problems

    def table(self, data: dict, key: str, field: str, required: bool = True) -> dict | None:
        value = data.get(key, _MISSING)
        if value is _MISSING:
            if required:
                self.problem(field, "missing table (required)")
            return None
        if not isinstance(value, dict):
            self.problem(field, f"expected a table, got {shown(value)}")
            return None
        return value

    def number(self, data: dict, key: str, field: str, lo: float | None = None,
               hi: float | None = None, required: bool = True, integer: bool = False,
               default=None):
        value = data.get(key, _MISSING)
        if value is _MISSING:
            if required:
                self.problem(field, "missing (required)")
            return default
        what = "a whole number" if integer else "a number"
        if lo is not None and hi is not None:
            what += f" from {lo:g} to {hi:g}"
        elif lo is not None:
            what += f" of at least {lo:g}"
        elif hi is not None:
            what += f" of at most {hi:g}"
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if ok and isinstance(value, float) and not math.isfinite(value):
            ok = False
        if ok and integer and float(value) != int(value):
            ok = False
        if ok and ((lo is not None and value < lo) or (hi is not None and value > hi)):
            ok = False
        if not ok:
            self.problem(field, f"expected {what}, got {shown(value)}")
            return default
        return int(value) if integer else float(value)

    def string(self, data: dict, key: str, field: str, required: bool = True,
               default=None, choices=None, aliases=None):
        value = data.get(key, _MISSING)
        if value is _MISSING:
            if required:
                self.problem(field, "missing (required)")
            return default
        if not isinstance(value, str) or (required and not value.strip()):
            self.problem(field, f"expected text, got {shown(value)}")
            return default
        if aliases and value in aliases:
            value = aliases[value]
        if choices is not None and value not in choices:
            self.problem(field, f"expected one of {', '.join(choices)}, got {shown(value)}")
            return default
        return value

    def flag(self, data: dict, key: str, field: str, default: bool = False) -> bool:
        value = data.get(key, _MISSING)
        if value is _MISSING:
            return default
        if not isinstance(value, bool):
            self.problem(field, f"expected true or false, got {shown(value)}")
            return default
        return value

    def unknown(self, data: dict, known, field: str = "") -> None:
        for key in data:
            if key not in known:
                where = f"{field}.{key}" if field else key
                self.problem(where, f"unknown field (known here: {', '.join(known)})")


def read_json(path: Path, label: str):
    """A JSON file's content, or one SessionError/InputError naming the file."""
    from exertion.errors import InputError, SessionError

    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise SessionError(f"{label}: not UTF-8 text (byte {e.start})") from None
    except OSError as e:
        raise InputError(f"{label}: cannot read ({e.strerror})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise SessionError(f"{label}: not valid JSON (line {e.lineno}, column {e.colno}): "
                           f"{e.msg}") from None


def check_schema_version(data: dict, label: str, newest: int) -> int:
    """The file's schema_version (1..newest), or a SessionError saying why not."""
    from exertion.errors import SessionError

    version = data.get("schema_version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise SessionError(f"{label}: schema_version: expected a whole number of at least 1, "
                           f"got {shown(version) if version is not None else 'nothing'}")
    if version > newest:
        raise SessionError(f"{label}: schema_version {version} is newer than this exertion "
                           f"understands ({newest}); update exertion")
    return version


def number_list(c: Checker, value, field: str):
    """A list of finite numbers as a float array, or None with the problem noted."""
    import numpy as np

    if not isinstance(value, list):
        c.problem(field, f"expected a list of numbers, got "
                  f"{shown(value) if value is not None else 'nothing'}")
        return None
    for j, x in enumerate(value):
        if not finite_number(x):
            c.problem(f"{field}[{j}]", f"expected a number, got {shown(x)}")
            return None
    return np.asarray(value, dtype=np.float64)


def finite_number(x) -> bool:
    """A JSON number that is finite (not a bool, not NaN or infinite)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def channel_entries(c: Checker, data: dict):
    """(index, field, entry, id) for each well-formed, not repeated entry of
    ``data["channels"]``; every other one becomes a problem."""
    items = data.get("channels")
    if not isinstance(items, list):
        c.problem("channels", f"expected a list, got {shown(items)}")
        return
    seen = set()
    for i, ch in enumerate(items):
        f = f"channels[{i}]"
        if not isinstance(ch, dict):
            c.problem(f, f"expected an object, got {shown(ch)}")
            continue
        cid = c.string(ch, "id", f + ".id")
        if cid is None:
            continue
        if cid in seen:
            c.problem(f + ".id", f"duplicate channel {cid!r}")
            continue
        seen.add(cid)
        yield i, f, ch, cid


def key_arrays(c: Checker, ch: dict, f: str):
    """A channel entry's times and values (same length, times increasing), or None."""
    import numpy as np

    t = number_list(c, ch.get("times"), f + ".times")
    v = number_list(c, ch.get("values"), f + ".values")
    if t is None or v is None:
        return None
    if len(t) != len(v):
        c.problem(f, f"times has {len(t)} entries but values has {len(v)}")
        return None
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        j = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        c.problem(f + f".times[{j}]", f"times must increase, got {t[j]:g} after {t[j-1]:g}")
        return None
    return t, v
