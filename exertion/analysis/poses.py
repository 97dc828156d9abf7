"""Representative poses: the frames several annotators key independently.

How they are picked (deterministic): the synced span (or the whole video)
is cut into strata, one per exercise and one per rest between exercises;
each stratum gets poses in proportion to its length (at least one). Within
a stratum, poses spread over time and effort by farthest-point sampling in
(time, effort) space, effort being the normalised heart rate rcn where the
session is synced (time alone otherwise), starting from the highest effort.
Times are snapped to frames.
"""

from __future__ import annotations

import numpy as np

from exertion.errors import InputError
from exertion.trainer import physiology as phys


def session_effort(session, log, duration_s: float):
    """Effort over video time for a synced session: rcn from its heart rate
    (the physiology defaults), with the synced span as ``.span``."""
    p = session.participant
    hr_max = phys.hr_max_tanaka(p.age)
    hr_rest = phys.hr_rest_default(p.age, p.bmi, p.sex == "male", p.training_level)

    def effort(t):
        hr = np.interp(session.sync.video_to_log(t), log.hr.times, log.hr.values)
        return np.clip(phys.rcn_from_hr(hr, hr_rest, hr_max), 0, 1)
    t0, t1 = log.span
    effort.span = (max(0.0, session.sync.log_to_video(t0)),
                   min(duration_s, session.sync.log_to_video(t1)))
    return effort


def strata(session, t0: float, t1: float) -> list[tuple[float, float, str]]:
    out, cursor = [], t0
    for e in sorted(session.exercises, key=lambda e: e.start_s):
        a, b = max(e.start_s, t0), min(e.end_s, t1)
        if b <= a:
            continue
        if a - cursor > 2:
            out.append((cursor, a, "rest"))
        out.append((a, b, e.name))
        cursor = b
    if t1 - cursor > 2:
        out.append((cursor, t1, "rest"))
    return out or [(t0, t1, "session")]


def pick_poses(session, fps: float, duration: float, count: int = 18, effort=None):
    """[(time_s, stratum name, effort)] for ``count`` poses.

    ``effort``: a function of video time giving 0-1 (rcn), or None."""
    if count < 1:
        raise InputError("--count must be at least 1")
    t0, t1 = 0.0, duration
    if effort is not None and hasattr(effort, "span"):
        t0, t1 = effort.span
    parts = strata(session, t0, t1)
    lengths = np.array([b - a for a, b, _ in parts])
    share = np.maximum(1, np.floor(count * lengths / lengths.sum()).astype(int))
    while share.sum() > count:
        share[np.argmax(share)] -= 1
    while share.sum() < count:
        share[np.argmax(lengths / share)] += 1
    poses = []
    for (a, b, name), k in zip(parts, share):
        grid = np.arange(np.ceil(a * fps), np.floor(b * fps)) / fps
        grid = grid[(grid > a + 0.5) & (grid < b - 0.5)] if b - a > 2 else grid
        if len(grid) == 0:
            continue
        e = effort(grid) if effort is not None else np.zeros(len(grid))
        pts = np.stack([(grid - a) / max(b - a, 1e-9), e], axis=1)
        chosen = [int(np.argmax(e))] if effort is not None else [len(grid) // 2]
        dist = np.linalg.norm(pts - pts[chosen[0]], axis=1)
        while len(chosen) < min(k, len(grid)):
            nxt = int(np.argmax(dist))
            chosen.append(nxt)
            dist = np.minimum(dist, np.linalg.norm(pts - pts[nxt], axis=1))
        for i in sorted(chosen):
            poses.append((round(float(grid[i]) * fps) / fps, name, float(e[i])))
    return sorted(poses)
