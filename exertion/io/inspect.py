"""What ``exertion check`` and ``exertion info`` report about a session."""

from __future__ import annotations

from pathlib import Path

from exertion.errors import InputError, SessionError
from exertion.io.annotation_file import read_annotation
from exertion.io.bvh import read_bvh
from exertion.io.hr import read_hr_log
from exertion.io.session_file import load_session
from exertion.io.video import VideoSource
from exertion.io.worklog import read_work_log
from exertion.session import Session


def video_info(session: Session):
    """The session video's facts (frame-exact count from its packet index)."""
    with VideoSource(session.video, prefetch=False, cache_mb=64) as v:
        return v.info


def check_session(folder: str | Path) -> tuple[Session, list[str]]:
    """Every problem in a session folder. session.toml problems raise
    (nothing else can be checked without it); others are collected."""
    session = load_session(folder)
    problems: list[str] = []
    fps = None
    if session.video is not None:
        try:
            fps = video_info(session).fps
        except InputError as e:
            problems.append(f"media.video: {e}")
    if session.hr_log is not None:
        try:
            read_hr_log(session.hr_log, session.hr_format)
        except InputError as e:
            problems.append(f"heart_rate.log: {e}")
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
    for name in session.annotators():
        try:
            read_annotation(session.annotation_path(name), session.channels, fps)
        except SessionError as e:
            problems.extend(e.problems)
    return session, problems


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
    for name in session.annotators():
        a, _, _ = read_annotation(session.annotation_path(name), session.channels, fps)
        info["annotators"][name] = {"keys": a.key_count, "by_channel": a.key_counts(),
                                    "modified": a.modified}
    return info
