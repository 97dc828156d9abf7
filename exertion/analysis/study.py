"""A study's progress and agreement, across its sessions.

Progress, per assignment: for a full keying, the share of the session each
channel's keys span (first key to last, of the video's length); for a pose
set, the share of its poses keyed on every channel. An assignment is done
at 95 % (keys) or every pose (poses). Unsaved journal edits count.

Agreement: every session's pose-set values (poses x annotators x channels,
as ``agreement.compute`` takes them) stacked over the study, so ICC and the
rest are over all pose sets at once; an assigned annotator with no keys yet
is left out (ICC takes complete rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exertion.analysis.agreement import Agreement, compute_values, pose_values
from exertion.errors import InputError
from exertion.io.inspect import video_info
from exertion.io.poses import load_pose_set
from exertion.io.ratings import rating_of
from exertion.io.session_file import load_session
from exertion.io.store import current_keys

DONE_SPAN = 0.95


@dataclass
class Progress:
    session: str
    annotator: str
    kind: str
    pose_set: str | None
    share: dict[str, float]          # channel -> 0..1
    keys: int
    modified: str
    done: bool


def _annotation(session, name, fps, pose_set=None):
    """An annotator's full keying, or with ``pose_set`` their ratings of it
    (or an older keying that holds them); None before they start."""
    if pose_set is not None:
        return rating_of(session, pose_set, name, fps)
    if name not in session.annotators():
        return None
    return current_keys(session, name, fps).annotation


def progress(study) -> list[Progress]:
    out = []
    for a in study.assignments:
        s = load_session(study.session_folder(a.session))
        info = video_info(s) if s.video else None
        fps = info.fps if info else None
        ann = _annotation(s, a.annotator, fps, a.pose_set if a.kind == "poses" else None)
        channels = [c.id for c in s.channels]
        share = dict.fromkeys(channels, 0.0)
        keys, modified = 0, ""
        if ann is not None:
            keys = sum(len(t) for t in ann.tracks.values())
            modified = ann.modified or ""
            if a.kind == "keys":
                span = info.duration_s if info else None
                for ch in channels:
                    tr = ann.tracks.get(ch)
                    if tr is not None and len(tr) > 1 and span:
                        share[ch] = min(1.0, float(tr.times[-1] - tr.times[0]) / span)
            else:
                poses = load_pose_set(s, a.pose_set)
                for ch in channels:
                    tr = ann.tracks.get(ch)
                    if tr is not None and poses:
                        share[ch] = float(np.mean(tr.find(poses) >= 0))
        done = all(v >= (DONE_SPAN if a.kind == "keys" else 1.0) for v in share.values())
        out.append(Progress(a.session, a.annotator, a.kind, a.pose_set, share, keys, modified,
                            done))
    return out


def next_assignment(study, annotator: str):
    """The annotator's first unfinished assignment, or None."""
    for a, p in zip(study.assignments, progress(study)):
        if a.annotator == annotator and not p.done:
            return a
    return None


def study_agreement(study) -> Agreement:
    """Agreement over every pose set of the study keyed by its annotators."""
    blocks, poses_all = [], []
    raters = sorted({a.annotator for a in study.assignments if a.kind == "poses"})
    channels = None
    for name in study.sessions:
        sets = sorted({a.pose_set for a in study.assignments
                       if a.session == name and a.kind == "poses"})
        if not sets:
            continue
        s = load_session(study.session_folder(name))
        fps = video_info(s).fps if s.video else None
        chans = [c.id for c in s.channels]
        if channels is None:
            channels = chans
        elif chans != channels:
            raise InputError(f"{name}: its channels differ from the study's first session's: "
                             "agreement needs the same channels")
        for pose_set in sets:
            times = load_pose_set(s, pose_set)
            anns = {}
            for r in raters:
                ann = _annotation(s, r, fps, pose_set)
                if ann is not None:
                    anns[r] = ann
            present = pose_values(anns, times, channels)
            block = np.full((len(times), len(raters), len(channels)), np.nan)
            for j, r in enumerate(anns):
                block[:, raters.index(r)] = present[:, j]
            blocks.append(block)
            poses_all += [float(t) for t in times]
    if not blocks:
        raise InputError(f"{study.folder}: no pose-set assignments to compare")
    vals = np.concatenate(blocks)
    keyed = np.isfinite(vals).any(axis=(0, 2))        # raters who have keyed something yet
    return compute_values([r for r, k in zip(raters, keyed) if k], poses_all, channels,
                          vals[:, keyed])
