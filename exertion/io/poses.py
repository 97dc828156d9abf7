"""Pose sets stored with a session (chosen by ``exertion poses``)."""

from __future__ import annotations

import json

from exertion.errors import InputError


def pose_file(session, name: str):
    return session.folder / "poses" / f"{name}.json"


def load_pose_set(session, name: str) -> list[float]:
    f = pose_file(session, name)
    try:
        data = json.loads(f.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{session.folder}: no pose set {name!r} (make one with "
                         f"exertion poses)") from None
    except json.JSONDecodeError as e:
        raise InputError(f"poses/{name}.json: not valid JSON (line {e.lineno}): {e.msg}") \
            from None
    times = [p["time_s"] for p in data.get("poses", []) if isinstance(p, dict) and "time_s" in p]
    if not times:
        raise InputError(f"poses/{name}.json: no poses")
    return sorted(float(t) for t in times)
