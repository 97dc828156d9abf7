"""``session.toml``: read with precise errors, write atomically.

Layout (format_version 1; docs/session-format.md has the whole story)::

    format_version = 1
    title = "..."
    generated = true  (optional: made by a program, not recorded from a person)
    [participant]   id, sex, age, height_cm, weight_kg, training_level,
                    resting_metabolism_kcal (optional)
    [media]         video = "video.mp4"            (optional table)
    [heart_rate]    log = "hr.sdf", format = "auto" (optional table)
    [sync]          hr_offset_s, method = none|auto|manual, confidence
    [[exercises]]   start_s, end_s, name, kind, load_kg, where, reps
    [[channels]]    id, label, colour   (default: the four of system.md)
    [motion]        bvh = "motion.bvh" and/or work = "work.csv", offset_s  (optional)
    [avatar]        head = "face.glb", mapping = "face-map.toml"  (optional: the
                    annotator's avatar, relative to the folder or absolute)
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import tomlkit

from exertion.channels import DEFAULT_CHANNELS, Channel, channel_for
from exertion.errors import InputError, SessionError
from exertion.io.atomic import atomic_write_text
from exertion.io.checks import Checker, shown
from exertion.session import (EXERCISE_KINDS, LOAD_PLACES, SEXES, SYNC_METHODS, Camera,
                              Exercise, Participant, Session, Sync)

SESSION_FILE = "session.toml"
FORMAT_VERSION = 1
HR_FORMATS = ("auto", "sdf", "table", "fit", "tcx", "hrm", "sml", "movescount")

_TOP = ("format_version", "title", "generated", "participant", "media", "heart_rate", "sync",
        "exercises", "channels", "motion", "avatar")
_PARTICIPANT = ("id", "sex", "age", "height_cm", "weight_kg", "training_level",
                "resting_metabolism_kcal")
_EXERCISE = ("start_s", "end_s", "name", "kind", "load_kg", "where", "reps")
_SEX_ALIASES = {"f": "female", "m": "male", "F": "female", "M": "male",
                "Female": "female", "Male": "male"}
_CHANNEL_ID = re.compile(r"^[a-z][a-z0-9_]*$")
_COLOUR = re.compile(r"^#[0-9a-fA-F]{6}$")


def load_session(folder: str | Path, check_files: bool = True) -> Session:
    """Read a session folder's ``session.toml``; every problem is reported."""
    folder = Path(folder)
    path = folder / SESSION_FILE
    if not folder.is_dir():
        raise InputError(f"{folder}: not a session folder (no such folder)")
    if not path.is_file():
        raise InputError(f"{folder}: not a session folder (no {SESSION_FILE})")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as e:
        raise SessionError(f"{SESSION_FILE}: not UTF-8 text (byte {e.start})") from None
    except tomllib.TOMLDecodeError as e:
        raise SessionError(f"{SESSION_FILE}: not valid TOML: {e}") from None
    return parse_session(data, folder, check_files)


def parse_session(data: dict, folder: Path, check_files: bool = True) -> Session:
    c = Checker(SESSION_FILE)
    version = c.number(data, "format_version", "format_version", lo=1, integer=True)
    if version is not None and version > FORMAT_VERSION:
        raise SessionError(f"{SESSION_FILE}: format_version {version} is newer than this "
                           f"exertion understands ({FORMAT_VERSION}); update exertion")
    c.unknown(data, _TOP)
    title = c.string(data, "title", "title", required=False, default="")
    generated = c.flag(data, "generated", "generated")

    participant = None
    p = c.table(data, "participant", "participant")
    if p is not None:
        c.unknown(p, _PARTICIPANT, "participant")
        values = dict(
            id=c.string(p, "id", "participant.id"),
            sex=c.string(p, "sex", "participant.sex", choices=SEXES, aliases=_SEX_ALIASES),
            age=c.number(p, "age", "participant.age", 5, 110),
            height_cm=c.number(p, "height_cm", "participant.height_cm", 50, 250),
            weight_kg=c.number(p, "weight_kg", "participant.weight_kg", 15, 300),
            training_level=c.number(p, "training_level", "participant.training_level", 0, 10),
            resting_metabolism_kcal=c.number(p, "resting_metabolism_kcal",
                                             "participant.resting_metabolism_kcal", 500, 5000,
                                             required=False),
        )
        if all(v is not None for k, v in values.items() if k != "resting_metabolism_kcal"):
            participant = Participant(**values)

    def file_field(table, key, field):
        rel = c.string(table, key, field, required=False)
        if rel is None:
            return None
        p = (folder / rel)
        if check_files and not p.is_file():
            c.problem(field, f"file not found: {rel}")
        return p

    video = hr_log = motion = motion_work = None
    motion_offset = 0.0
    hr_format = "auto"
    cameras = []
    media = c.table(data, "media", "media", required=False)
    if media is not None:
        c.unknown(media, ("video", "cameras"), "media")
        video = file_field(media, "video", "media.video")
        cams = media.get("cameras", [])
        if not isinstance(cams, list) or not all(isinstance(x, dict) for x in cams):
            c.problem("media.cameras", "expected [[media.cameras]] tables")
            cams = []
        for i, cam in enumerate(cams):
            where = f"media.cameras[{i}]"
            c.unknown(cam, ("name", "file", "offset_s", "confidence"), where)
            name = c.string(cam, "name", f"{where}.name")
            path = file_field(cam, "file", f"{where}.file")
            if path is None and "file" not in cam:
                c.problem(f"{where}.file", "missing (the camera's video file)")
            offset = c.number(cam, "offset_s", f"{where}.offset_s", -86400, 86400,
                              required=False)
            conf = c.number(cam, "confidence", f"{where}.confidence", 0, 1, required=False)
            if name is not None and any(k.name == name for k in cameras):
                c.problem(f"{where}.name", f"{name!r} is used twice")
            if name is not None and path is not None:
                cameras.append(Camera(name, path, offset, conf))
    hr = c.table(data, "heart_rate", "heart_rate", required=False)
    if hr is not None:
        c.unknown(hr, ("log", "format"), "heart_rate")
        hr_log = file_field(hr, "log", "heart_rate.log")
        if hr_log is None and "log" not in hr:
            c.problem("heart_rate.log", "missing (required in a [heart_rate] table)")
        hr_format = c.string(hr, "format", "heart_rate.format", required=False, default="auto",
                             choices=HR_FORMATS)
    mo = c.table(data, "motion", "motion", required=False)
    if mo is not None:
        c.unknown(mo, ("bvh", "work", "offset_s"), "motion")
        motion = file_field(mo, "bvh", "motion.bvh")
        motion_work = file_field(mo, "work", "motion.work")
        motion_offset = c.number(mo, "offset_s", "motion.offset_s", -86400, 86400,
                                 required=False, default=0.0)

    # the avatar may live outside the folder and may be missing on another
    # machine: the annotator then shows the built-in head and says why
    avatar_head = avatar_mapping = None
    av = c.table(data, "avatar", "avatar", required=False)
    if av is not None:
        c.unknown(av, ("head", "mapping"), "avatar")
        for key in ("head", "mapping"):
            rel = c.string(av, key, f"avatar.{key}", required=False)
            if rel:
                path = folder / Path(rel).expanduser()
                if key == "head":
                    avatar_head = path
                else:
                    avatar_mapping = path

    sync = Sync()
    s = c.table(data, "sync", "sync", required=False)
    if s is not None:
        c.unknown(s, ("hr_offset_s", "method", "confidence"), "sync")
        method = c.string(s, "method", "sync.method", required=False, default="none",
                          choices=SYNC_METHODS)
        offset = c.number(s, "hr_offset_s", "sync.hr_offset_s", -86400, 86400,
                          required=method not in (None, "none"))
        conf = c.number(s, "confidence", "sync.confidence", 0, 1, required=False)
        sync = Sync(offset, method or "none", conf)

    exercises = _exercises(c, data.get("exercises", []))
    channels = _channels(c, data.get("channels"))

    if c.problems:
        raise SessionError(c.problems)
    return Session(folder=folder, participant=participant, video=video, hr_log=hr_log,
                   hr_format=hr_format, exercises=exercises, sync=sync, channels=channels,
                   generated=generated,
                   motion=motion, motion_work=motion_work, motion_offset_s=motion_offset or 0.0,
                   avatar_head=avatar_head, avatar_mapping=avatar_mapping, cameras=cameras,
                   format_version=version, title=title)


MAX_SESSION_S = 86400.0      # a session of at most a day


def _exercises(c: Checker, items) -> list[Exercise]:
    if not isinstance(items, list):
        c.problem("exercises", f"expected a list of [[exercises]] tables, got {shown(items)}")
        return []
    out = []
    for i, e in enumerate(items):
        f = f"exercises[{i}]"
        if not isinstance(e, dict):
            c.problem(f, f"expected a table, got {shown(e)}")
            continue
        c.unknown(e, _EXERCISE, f)
        start = c.number(e, "start_s", f + ".start_s", lo=0, hi=MAX_SESSION_S)
        end = c.number(e, "end_s", f + ".end_s", lo=0, hi=MAX_SESSION_S)
        name = c.string(e, "name", f + ".name")
        kind = c.string(e, "kind", f + ".kind", choices=EXERCISE_KINDS)
        load = c.number(e, "load_kg", f + ".load_kg", 0, 500, required=False, default=0.0)
        where = c.string(e, "where", f + ".where", required=False, choices=LOAD_PLACES)
        reps = c.number(e, "reps", f + ".reps", 0, 10000, required=False, integer=True)
        if start is not None and end is not None and end <= start:
            c.problem(f + ".end_s", f"must be after start_s ({start:g}), got {end:g}")
            continue
        if load and where is None and "where" not in e:
            c.problem(f + ".where", "required when load_kg > 0 (one of "
                      + ", ".join(LOAD_PLACES) + ")")
        if None in (start, end, name, kind):
            continue
        out.append(Exercise(start, end, name, kind, load or 0.0, where, reps))
    ordered = sorted(range(len(out)), key=lambda i: out[i].start_s)
    for a, b in zip(ordered, ordered[1:]):
        if out[b].start_s < out[a].end_s:
            c.problem("exercises", f"{out[a].name!r} ({out[a].start_s:g}-{out[a].end_s:g} s) "
                      f"overlaps {out[b].name!r} ({out[b].start_s:g}-{out[b].end_s:g} s)")
    return [out[i] for i in ordered]


def _channels(c: Checker, items) -> tuple[Channel, ...]:
    if items is None:
        return DEFAULT_CHANNELS
    if not isinstance(items, list) or not items:
        c.problem("channels", f"expected a non-empty list of [[channels]] tables, "
                  f"got {shown(items)}")
        return DEFAULT_CHANNELS
    out, seen = [], set()
    for i, ch in enumerate(items):
        f = f"channels[{i}]"
        if not isinstance(ch, dict):
            c.problem(f, f"expected a table, got {shown(ch)}")
            continue
        c.unknown(ch, ("id", "label", "colour"), f)
        cid = c.string(ch, "id", f + ".id")
        if cid is None:
            continue
        if not _CHANNEL_ID.match(cid):
            c.problem(f + ".id", f"expected lower-case letters, digits and _, got {cid!r}")
            continue
        if cid in seen:
            c.problem(f + ".id", f"duplicate channel {cid!r}")
            continue
        seen.add(cid)
        label = c.string(ch, "label", f + ".label", required=False)
        colour = c.string(ch, "colour", f + ".colour", required=False)
        if colour is not None and not _COLOUR.match(colour):
            c.problem(f + ".colour", f"expected #rrggbb, got {colour!r}")
            colour = None
        out.append(channel_for(cid, label, colour, index=i))
    return tuple(out) or DEFAULT_CHANNELS


# -- writing ---------------------------------------------------------------

def session_document(session: Session) -> tomlkit.TOMLDocument:
    """A ``session.toml`` document for a Session (paths relative to its folder)."""
    doc = tomlkit.document()
    doc.add("format_version", FORMAT_VERSION)
    if session.title:
        doc.add("title", session.title)
    if session.generated:
        doc.add("generated", True)
    p = session.participant
    pt = tomlkit.table()
    for k in _PARTICIPANT:
        v = getattr(p, k)
        if v is not None:
            pt.add(k, v)
    doc.add("participant", pt)

    def rel(path):
        path = Path(path)
        try:
            return path.relative_to(session.folder).as_posix()
        except ValueError:
            return str(path)

    if session.video:
        media = tomlkit.table()
        media.add("video", rel(session.video))
        if session.cameras:
            aot = tomlkit.aot()
            for cam in session.cameras:
                t = {"name": cam.name, "file": rel(cam.file)}
                if cam.offset_s is not None:
                    t["offset_s"] = cam.offset_s
                if cam.confidence is not None:
                    t["confidence"] = cam.confidence
                aot.append(tomlkit.item(t))
            media.add("cameras", aot)
        doc.add("media", media)
    if session.hr_log:
        doc.add("heart_rate", {"log": rel(session.hr_log), "format": session.hr_format})
    sync = {"method": session.sync.method}
    if session.sync.hr_offset_s is not None:
        sync["hr_offset_s"] = session.sync.hr_offset_s
    if session.sync.confidence is not None:
        sync["confidence"] = session.sync.confidence
    doc.add("sync", sync)
    if session.motion or session.motion_work:
        mo = {}
        if session.motion:
            mo["bvh"] = rel(session.motion)
        if session.motion_work:
            mo["work"] = rel(session.motion_work)
        if session.motion_offset_s:
            mo["offset_s"] = session.motion_offset_s
        doc.add("motion", mo)
    if session.avatar_head:
        av = {"head": rel(session.avatar_head)}
        if session.avatar_mapping:
            av["mapping"] = rel(session.avatar_mapping)
        doc.add("avatar", av)
    if session.exercises:
        aot = tomlkit.aot()
        for e in session.exercises:
            t = {k: getattr(e, k) for k in _EXERCISE if getattr(e, k) is not None}
            aot.append(tomlkit.item(t))
        doc.add("exercises", aot)
    if tuple(session.channels) != DEFAULT_CHANNELS:
        aot = tomlkit.aot()
        for ch in session.channels:
            aot.append(tomlkit.item({"id": ch.id, "label": ch.label, "colour": ch.colour}))
        doc.add("channels", aot)
    return doc


def write_session(session: Session) -> Path:
    path = Path(session.folder) / SESSION_FILE
    atomic_write_text(path, tomlkit.dumps(session_document(session)))
    return path


def update_session_file(folder: str | Path, table: str, values: dict) -> None:
    """Set fields of one table in ``session.toml``, keeping the user's
    comments and layout, atomically."""
    path = Path(folder) / SESSION_FILE
    doc = tomlkit.parse(path.read_text(encoding="utf-8"))
    if table not in doc:
        doc.add(table, tomlkit.table())
    for k, v in values.items():
        if v is None:
            doc[table].pop(k, None)
        else:
            doc[table][k] = v
    atomic_write_text(path, tomlkit.dumps(doc))


def save_camera_offset(folder: str | Path, name: str, offset_s: float,
                       confidence: float | None) -> None:
    """Store one camera's offset (and the sound match's confidence, or none
    for a manual one) in session.toml, keeping the rest as written."""
    path = Path(folder) / SESSION_FILE
    doc = tomlkit.parse(path.read_text(encoding="utf-8"))
    cams = doc.get("media", {}).get("cameras", [])
    for cam in cams:
        if cam.get("name") == name:
            cam["offset_s"] = round(float(offset_s), 6)
            if confidence is None:
                cam.pop("confidence", None)
            else:
                cam["confidence"] = round(float(confidence), 3)
            break
    else:
        raise InputError(f"{path}: no camera named {name!r} in [[media.cameras]]")
    atomic_write_text(path, tomlkit.dumps(doc))


def replace_exercises(folder: str | Path, exercises) -> None:
    """Set session.toml's [[exercises]], keeping everything else as the user
    wrote it; the result is checked as a whole before it is written."""
    path = Path(folder) / SESSION_FILE
    doc = tomlkit.parse(path.read_text(encoding="utf-8"))
    aot = tomlkit.aot()
    for e in exercises:
        aot.append(tomlkit.item({k: getattr(e, k) for k in _EXERCISE
                                 if getattr(e, k) is not None}))
    if "exercises" in doc:
        del doc["exercises"]
    doc.add("exercises", aot)
    text = tomlkit.dumps(doc)
    parse_session(tomllib.loads(text), Path(folder))        # a SessionError if it would not load
    atomic_write_text(path, text)


def save_sync(folder: str | Path, sync: Sync) -> None:
    """Store a sync in ``session.toml`` (the one place a sync is written):
    offsets to the microsecond, a confidence only for a found beep."""
    update_session_file(folder, "sync", {
        "hr_offset_s": None if sync.hr_offset_s is None else round(sync.hr_offset_s, 6),
        "method": sync.method,
        "confidence": None if sync.confidence is None or sync.method != "auto"
        else round(sync.confidence, 3)})
