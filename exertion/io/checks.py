"""Field checks that collect precise problems: ``file: field: problem``.

Used by the session and annotation readers so that ``exertion check`` can
name every problem at once, each with the file, the dotted field path and
what was expected.
"""

from __future__ import annotations

import math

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
