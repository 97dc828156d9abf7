"""What ``exertion check`` and ``exertion info`` report about a session."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exertion.errors import InputError, SessionError
from exertion.io.store import current_keys
from exertion.io.bvh import read_bvh
from exertion.io.hr import read_hr_log
from exertion.io.poses import rating_files
from exertion.io.proposal_file import read_layer
from exertion.io.ratings import mixed_keyings
from exertion.io.session_file import load_session
from exertion.io.video import VideoSource
from exertion.io.worklog import read_work_log
from exertion.session import Session


def video_info(session: Session):
    """The session video's facts (frame-exact count from its packet index)."""
    with VideoSource(session.video, prefetch=False, cache_mb=64) as v:
        return v.info


def coverage_warning(session: Session, log, video_duration: float | None) -> str | None:
    """The synced log ends well before the span it should cover (the video,
    or its last exercise): rows past its end cannot be exported."""
    if log is None or session.sync.hr_offset_s is None or not len(log.hr.times):
        return None
    ends = [video_duration] if video_duration else []
    ends += [e.end_s for e in session.exercises]
    if not ends:
        return None
    should = min(video_duration, max(ends)) if video_duration else max(ends)
    ends_at = session.sync.log_to_video(log.span[1])
    step = float(np.median(np.diff(log.hr.times))) if len(log.hr.times) > 1 else 1.0
    if ends_at < should - max(2 * step, 2.0):
        return (f"heart_rate.log: the log ends at {ends_at:.1f} s of the video, "
                f"{should - ends_at:.1f} s before the span it should cover ends "
                f"({should:.1f} s): no training rows after it")
    return None


def check_session(folder: str | Path) -> tuple[Session, list[str], list[str]]:
    """Every problem in a session folder, and warnings. session.toml problems
    raise (nothing else can be checked without it); others are collected."""
    session = load_session(folder)
    problems: list[str] = []
    notes: list[str] = []
    fps = duration = log = None
    if session.video is not None:
        try:
            v = video_info(session)
            fps, duration = v.fps, v.duration_s
        except InputError as e:
            problems.append(f"media.video: {e}")
    home = Path(session.folder).resolve()
    for i, cam in enumerate(session.cameras):
        where = f"media.cameras[{i}] ({cam.name})"
        if not Path(cam.file).resolve().is_relative_to(home):
            notes.append(f"{where}: {cam.file} lies outside the session folder: copy it in, "
                         "or the session is incomplete wherever it is moved")
        try:
            with VideoSource(cam.file, prefetch=False, cache_mb=16) as v:
                if not v.info.frame_count:
                    problems.append(f"{where}: {cam.file.name}: no video frames")
        except InputError as e:
            problems.append(f"{where}: {e}")
    if duration:
        late = [e for e in session.exercises if e.end_s > duration + 1.0]
        if late:
            notes.append(f"exercises: {late[0].name!r} ends at {late[0].end_s:g} s, past the "
                         f"video's end ({duration:.3f} s)"
                         + (f"; {len(late) - 1} more" if len(late) > 1 else "")
                         + ": no training rows there")
    if session.hr_log is not None:
        try:
            log = read_hr_log(session.hr_log, session.hr_format)
            notes += [f"heart_rate.log: {w}" for w in log.warnings if "impossible" in w
                      or "shorter" in w]
        except InputError as e:
            problems.append(f"heart_rate.log: {e}")
    w = coverage_warning(session, log, duration)
    if w:
        notes.append(w)
    if session.motion_work is not None:
        try:
            read_work_log(session.motion_work)
        except InputError as e:
            problems.append(f"motion.work: {e}")
    if session.motion is not None:
        try:
            read_bvh(session.motion)
        except InputError as e:
            problems.append(f"motion.bvh: {e}")
    keyings = {}
    for name in session.annotators():
        keys = _checked_keys(problems, session, name, fps)
        if keys is None:
            continue
        keyings[name] = keys.annotation
        if keys.journal_edits:
            notes.append(f"annotations/{name}.json: {keys.journal_edits} edit"
                         f"{'s' if keys.journal_edits != 1 else ''} in the journal not yet "
                         "saved (exertion annotate saves them; export includes them)")
        notes += [f"annotations/{name}.json: {n}" for n in keys.notes]
    for pose_set, name in rating_files(session):
        keys = _checked_keys(problems, session, name, fps, pose_set)
        if keys is not None:
            notes += [f"annotations/poses/{pose_set}/{name}.json: {n}" for n in keys.notes]
    notes += mixed_keyings(session, keyings)
    for name in session.proposal_layers():
        try:
            read_layer(session.annotation_path(name), session.channels)
        except SessionError as e:
            problems.extend(e.problems)
        except InputError as e:
            problems.append(str(e))
    return session, problems, notes


def _checked_keys(problems: list, session, name: str, fps, pose_set: str | None = None):
    """An annotator's keys (or ratings of ``pose_set``), or None with the
    file's problems added to ``problems``."""
    try:
        return current_keys(session, name, fps, pose_set=pose_set)
    except SessionError as e:
        problems.extend(e.problems)
    except InputError as e:
        problems.append(str(e))
    return None


def session_info(folder: str | Path) -> dict:
    session = load_session(folder)
    p = session.participant
    info: dict = {
        "session": str(session.folder),
        "title": session.title,
        "participant": {k: getattr(p, k) for k in ("id", "sex", "age", "height_cm", "weight_kg",
                                                   "training_level", "resting_metabolism_kcal")},
        "media": None,
        "heart_rate": None,
        "sync": {"hr_offset_s": session.sync.hr_offset_s, "method": session.sync.method,
                 "confidence": session.sync.confidence},
        "exercises": [{"name": e.name, "kind": e.kind, "start_s": e.start_s, "end_s": e.end_s,
                       "load_kg": e.load_kg, "where": e.where} for e in session.exercises],
        "channels": [c.id for c in session.channels],
        "annotators": {},
        "warnings": [],
    }
    fps = None
    if session.video is not None:
        v = video_info(session)
        fps = v.fps
        info["media"] = {"video": session.video.name, "duration_s": round(v.duration_s, 3),
                         "fps": round(v.fps, 3), "frames": v.frame_count,
                         "size": [v.width, v.height], "audio": v.has_audio}
    if session.hr_log is not None:
        log = read_hr_log(session.hr_log, session.hr_format)
        t0, t1 = log.span
        hr = {"log": session.hr_log.name, "format": log.format,
              "start": log.start.isoformat() if log.start else None,
              "span_log_s": [t0, t1], "samples": int(len(log.hr.values))}
        if session.sync.hr_offset_s is not None:
            hr["span_video_s"] = [session.sync.log_to_video(t0), session.sync.log_to_video(t1)]
        info["heart_rate"] = hr
        w = coverage_warning(session, log, info["media"]["duration_s"] if info["media"]
                             else None)
        if w:
            info["warnings"].append(w)
    keyings = {}
    for name in session.annotators():
        keys = current_keys(session, name, fps)
        a = keyings[name] = keys.annotation
        info["annotators"][name] = {"keys": a.key_count, "by_channel": a.key_counts(),
                                    "modified": a.modified,
                                    "journal_edits": keys.journal_edits}
        info["warnings"] += [f"annotations/{name}.json: {n}" for n in keys.notes]
    info["pose_ratings"] = {}
    for pose_set, name in rating_files(session):
        a = current_keys(session, name, fps, pose_set=pose_set).annotation
        info["pose_ratings"].setdefault(pose_set, {})[name] = {
            "keys": a.key_count, "modified": a.modified}
    info["warnings"] += mixed_keyings(session, keyings)
    info["proposal_layers"] = {}
    for name in session.proposal_layers():
        try:
            layer = read_layer(session.annotation_path(name), session.channels)
        except InputError as e:
            info["warnings"].append(str(e))
            continue
        info["proposal_layers"][name] = {
            "keys": {c: len(pc.times) for c, pc in layer.channels.items()},
            "model": layer.provenance.get("model_package", ""), "modified": layer.modified}
    return info
