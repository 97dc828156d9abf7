"""Pose sets stored with a session (chosen by ``exertion poses``): the
files under ``poses/``, their names, where their blind ratings are kept
(``annotations/poses/<set>/``), and which older keyings are pose-only."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from exertion.errors import InputError
from exertion.io.atomic import atomic_write_text
from exertion.io.jsonsafe import dumps

POSE_SET_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
ON_POSE_S = 1e-3      # a key this close to a pose time is a key of that pose


def check_pose_set_name(name: str) -> str:
    """A pose set's name is a plain file name inside ``poses/`` (no folders,
    no ``..``): a name never reaches another file of the session."""
    if not POSE_SET_NAME.match(name or "") or name.endswith(".json"):
        raise InputError(f"pose set name {name!r}: use 1-64 letters, digits, '_', '-' or '.', "
                         "starting with a letter or digit (no folders)")
    return name


def pose_file(session, name: str) -> Path:
    return session.folder / "poses" / f"{check_pose_set_name(name)}.json"


def ratings_dir(session, name: str) -> Path:
    """The folder of a pose set's blind ratings, one file per annotator:
    ``annotations/poses/<name>/``."""
    return session.annotations_dir / "poses" / check_pose_set_name(name)


def raters(session, name: str) -> list[str]:
    """The annotators with blind ratings of pose set ``name``."""
    folder = ratings_dir(session, name)
    return sorted(p.stem for p in folder.glob("*.json")) if folder.is_dir() else []


def rating_files(session) -> list[tuple[str, str]]:
    """(pose set, annotator) for every blind ratings file of the session."""
    return [(p, n) for p in pose_sets(session) for n in raters(session, p)]


def pose_sets(session) -> list[str]:
    """The names of the session's pose sets."""
    folder = session.folder / "poses"
    return sorted(p.stem for p in folder.glob("*.json")) if folder.is_dir() else []


def load_pose_set(session, name: str) -> list[float]:
    f = pose_file(session, name)
    try:
        data = json.loads(f.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{session.folder}: no pose set {name!r} (make one with "
                         f"exertion poses)") from None
    except (UnicodeDecodeError, OSError) as e:
        raise InputError(f"poses/{name}.json: cannot read ({e})") from None
    except json.JSONDecodeError as e:
        raise InputError(f"poses/{name}.json: not valid JSON (line {e.lineno}): {e.msg}") \
            from None
    items = data.get("poses", []) if isinstance(data, dict) else []
    times = []
    for p in items if isinstance(items, list) else []:
        t = p.get("time_s") if isinstance(p, dict) else None
        if isinstance(t, (int, float)) and not isinstance(t, bool) and np.isfinite(t) \
                and t >= 0:
            times.append(float(t))
    if not times:
        raise InputError(f"poses/{name}.json: no poses (a list of {{time_s}} at or after 0 s)")
    return sorted(times)


def save_pose_set(session, name: str, poses, method: str) -> Path:
    """Write ``poses/NAME.json`` (atomically) from (time, stratum, effort) rows.
    An existing pose set is never replaced: annotators' blind keyings are
    made against it, and agreement needs the same poses."""
    path = pose_file(session, name)
    if path.exists():
        raise InputError(f"{path}: a pose set {name!r} exists already (annotators may have "
                         "keyed it); choose another --name")
    path.parent.mkdir(exist_ok=True)
    atomic_write_text(path, dumps({
        "name": name, "method": method,
        "poses": [{"time_s": t, "stratum": s, "effort": round(e, 4)} for t, s, e in poses],
    }, indent=2) + "\n")
    return path


def on_poses(times: np.ndarray, poses) -> np.ndarray:
    """Which of ``times`` sit on one of ``poses``."""
    times = np.asarray(times, float)
    poses = np.asarray(poses, float)
    if not len(times) or not len(poses):
        return np.zeros(len(times), bool)
    return np.min(np.abs(times[:, None] - poses[None, :]), axis=1) < ON_POSE_S


def pose_only(session, annotation) -> bool:
    """True when every key of an annotation sits on the poses of one pose set
    (a blind keying for an agreement check, not a full keying)."""
    keys = [tr.times for tr in annotation.tracks.values()]
    times = np.concatenate(keys) if keys else np.zeros(0)
    if not len(times):
        return False
    for name in pose_sets(session):
        try:
            poses = load_pose_set(session, name)
        except InputError:
            continue
        if on_poses(times, poses).all():
            return True
    return False
