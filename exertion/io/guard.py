"""Outputs never land on what a user made.

Every command that writes a file asks here first: an output is refused when
it is one of the command's own inputs, a study's study.toml, or one of a
session's own files (session.toml, its media and other cameras, heart-rate
log, work log and BVH, its avatar with its mapping and textures, anything
under ``annotations/`` or ``poses/``: a file put there would be read as an
annotator's keys or a pose set). A file output needs an existing folder; a
folder output may not be a session folder or hold one.
"""

from __future__ import annotations

from pathlib import Path

from exertion.errors import InputError
from exertion.io.session_file import SESSION_FILE, load_session
from exertion.io.study_file import STUDY_FILE

SESSION_FOLDERS = ("annotations", "poses")


def _real(p) -> Path:
    return Path(p).expanduser().resolve(strict=False)


def session_owned(session) -> list[Path]:
    """The files a session owns (as named in its session.toml): its media,
    logs and motion, its other cameras' videos, its avatar with the mapping
    and the files a .gltf avatar refers to (textures, buffers)."""
    own = [session.folder / SESSION_FILE]
    own += [p for p in (session.video, session.hr_log, session.motion, session.motion_work)
            if p is not None]
    own += [c.file for c in getattr(session, "cameras", None) or []]
    for p in (getattr(session, "avatar_head", None), getattr(session, "avatar_mapping", None)):
        if p is not None:
            own.append(Path(p) if Path(p).is_absolute() else session.folder / p)
    head = getattr(session, "avatar_head", None)
    if head is not None and Path(head).suffix.lower() == ".gltf":
        own += gltf_files(Path(head) if Path(head).is_absolute() else session.folder / head)
    return own


def gltf_files(path: Path) -> list[Path]:
    """The files beside a .gltf that it refers to (images, buffers)."""
    import json

    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return []
    out = []
    for key in ("images", "buffers"):
        for item in doc.get(key, []) if isinstance(doc, dict) else []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and uri and not uri.startswith("data:") and "://" not in uri:
                from urllib.parse import unquote

                out.append(path.parent / unquote(uri))
    return out


def _studies_around(real: Path) -> list[Path]:
    """Study folders (holding study.toml) at or above ``real``."""
    return [f for f in [real, *list(real.parents)[:4]] if (f / STUDY_FILE).is_file()]


def _inside(path: Path, folder: Path) -> bool:
    try:
        path.relative_to(folder)
        return True
    except ValueError:
        return False


def _sessions_around(real: Path, given) -> list:
    """The sessions given, and any session whose folder holds ``real``."""
    out = list(given)
    seen = {_real(s.folder) for s in out}
    for folder in [real, *list(real.parents)[:4]]:
        if folder in seen or not (folder / SESSION_FILE).is_file():
            continue
        try:
            out.append(load_session(folder, check_files=False))
        except InputError:  # unreadable settings: still guard what every session owns
            out.append(_Bare(folder))
        seen.add(folder)
    return out


class _Bare:
    """A session folder whose session.toml cannot be read."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.video = self.hr_log = self.motion = self.motion_work = None


def check_output(path, *, inputs=(), sessions=(), folder: bool = False,
                 suffixes: tuple[str, ...] | None = None, what: str = "-o",
                 marker: str | None = None) -> Path:
    """``path`` if a command may write it, else an InputError naming why.

    A folder output with a ``marker`` (the file that command writes there,
    such as a model's manifest.json) must be new, empty, or hold that file:
    a command writes over its own earlier output, never over a folder of the
    user's other files."""
    path = Path(path)
    real = _real(path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise InputError(f"{path}: {what} writes {' or '.join(suffixes)} files (give a name "
                         f"ending in {' or '.join(suffixes)})")
    for p in inputs:
        if p is not None and _real(p) == real:
            raise InputError(f"{path}: that is an input of this command; {what} must name "
                             "another file")
    for study in _studies_around(real):
        if real == study / STUDY_FILE:
            raise InputError(f"{path}: that is the study's own {STUDY_FILE}; {what} must name "
                             "a file outside the study's files")
        if folder and real == study:
            raise InputError(f"{path}: that folder holds the study {study}; {what} must name "
                             "another folder")
    for s in _sessions_around(real, sessions):
        sf = _real(s.folder)
        if folder and (real == sf or _inside(sf, real)):
            raise InputError(f"{path}: that folder holds the session {s.folder}; {what} must "
                             "name another folder")
        for own in session_owned(s):
            if _real(own) == real:
                raise InputError(f"{path}: that is the session's own {own.name}; {what} must "
                                 "name a file outside the session's files")
        for sub in SESSION_FOLDERS:
            if _inside(real, sf / sub):
                raise InputError(f"{path}: inside the session's {sub}/ folder, which only "
                                 f"exertion writes; {what} must name a file elsewhere")
    if folder:
        if real.exists() and not real.is_dir():
            raise InputError(f"{path}: a file is there; {what} names a folder to write")
        if marker and real.is_dir() and any(real.iterdir()) and not (real / marker).exists():
            raise InputError(f"{path}: a folder of other files (no {marker}); {what} must "
                             "name a new or empty folder, or one this command wrote")
    else:
        if real.is_dir():
            raise InputError(f"{path}: a folder is there; {what} names a file to write")
        if not real.parent.is_dir():
            raise InputError(f"{path}: the folder {path.parent} does not exist")
    return path
