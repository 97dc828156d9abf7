"""Reading a user's TOML file (profiles, mappings, key bindings) with one
clear error naming the file, in the caller's error type."""

from __future__ import annotations

import tomllib
from pathlib import Path

from exertion.errors import InputError


def read_toml(path, error: type[InputError] = InputError) -> dict:
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise error(f"{path}: cannot read ({e})") from None
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: not valid TOML: {e}") from None
