"""What the annotator remembers between runs (``settings.toml`` in exertion's
config folder): the annotator's name and the sessions opened lately."""

from __future__ import annotations

import tomllib
from pathlib import Path

import platformdirs

from exertion.io.atomic import atomic_write_text

APP = "exertion"
RECENT = 8


def config_dir() -> Path:
    return Path(platformdirs.user_config_dir(APP))


def keys_file() -> Path:
    return config_dir() / "keys.toml"


def _file() -> Path:
    return config_dir() / "settings.toml"


def read() -> dict:
    try:
        return tomllib.loads(_file().read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _update(key: str, value) -> None:
    import tomlkit

    d = config_dir()
    d.mkdir(parents=True, exist_ok=True)
    try:
        doc = tomlkit.parse(_file().read_text(encoding="utf-8"))
    except (OSError, ValueError):
        doc = tomlkit.document()
    doc[key] = value
    atomic_write_text(_file(), tomlkit.dumps(doc))


def remembered_annotator() -> str | None:
    name = read().get("annotator")
    return name if isinstance(name, str) and name else None


def remember_annotator(name: str) -> None:
    _update("annotator", name)


def recent_sessions() -> list[str]:
    """Sessions opened lately, newest first, that still exist."""
    items = read().get("recent", [])
    if not isinstance(items, list):
        return []
    return [p for p in items if isinstance(p, str) and (Path(p) / "session.toml").is_file()]


def remember_session(folder) -> None:
    path = str(Path(folder).resolve())
    items = [path] + [p for p in recent_sessions() if p != path]
    _update("recent", items[:RECENT])


PLACES = 50          # sessions whose last place is remembered


def _place_key(folder, annotator: str, pose_set: str | None) -> list[str]:
    return [str(Path(folder).resolve()), annotator, pose_set or ""]


def last_place(folder, annotator: str, pose_set: str | None = None):
    """Where this annotator left this session: (time, (view start, view
    end)), or None."""
    key = _place_key(folder, annotator, pose_set)
    for p in read().get("places", []):
        try:
            if [p["session"], p["annotator"], p.get("pose_set", "")] == key:
                t, (x0, x1) = float(p["time"]), map(float, p["view"])
                return t, (x0, x1)
        except (KeyError, TypeError, ValueError):
            continue
    return None


def remember_place(folder, annotator: str, pose_set: str | None, t: float, view) -> None:
    """Keep where the annotator is (playhead and timeline zoom) for the next
    time they open the session."""
    import tomlkit

    key = _place_key(folder, annotator, pose_set)
    kept = [p for p in read().get("places", []) if isinstance(p, dict) and
            [p.get("session"), p.get("annotator"), p.get("pose_set", "")] != key]
    here = {"session": key[0], "annotator": annotator, "pose_set": key[2],
            "time": round(float(t), 6), "view": [round(float(v), 6) for v in view]}
    places = tomlkit.aot()
    for p in [here] + kept[:PLACES - 1]:
        places.append(tomlkit.item(p))
    _update("places", places)
