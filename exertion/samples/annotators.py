"""Sample sessions, made ready to analyse: synced by their beep (as
``exertion sync`` does), keyed in full by one simulated annotator, and keyed
blind on an 18-pose set by three more with their own bias and noise."""

from __future__ import annotations

import numpy as np

from exertion.analysis.poses import pick_poses, session_effort
from exertion.annotation import Annotation
from exertion.editor import Editor
from exertion.io.annotation_file import write_annotation
from exertion.io.hr import read_hr_log
from exertion.io.poses import save_pose_set
from exertion.io.session_file import load_session
from exertion.io.store import keys_path
from exertion.io.sync import sync_session
from exertion.samples.effort import FPS, Truth
from exertion.samples.scenarios import Scenario

POSE_SET = "poses18"
# name: (bias, noise sd) on the 0-1 scale
BLIND = {"ann_a": (0.04, 0.05), "ann_b": (-0.03, 0.08), "ann_c": (0.0, 0.06)}


def _stamp(sc: Scenario) -> str:
    d, t = sc.start.split(" ")
    day, month, year = d.split(".")
    return f"{year}-{month}-{day}T{t.replace('.', ':')}.000+00:00"


def add_annotations(folder, sc: Scenario, truth: Truth) -> None:
    s = load_session(folder)
    if s.video is not None:
        sync_session(s)                 # found by its beep, as a user would
    else:                               # no video, no beep to hear: the truth's offset
        from exertion.io.session_file import save_sync
        from exertion.session import Sync

        save_sync(folder, Sync(sc.beep_s, "manual"))
    s = load_session(folder)
    rng = np.random.default_rng(sc.seed + 99)
    stamp = _stamp(sc)
    s.annotations_dir.mkdir(exist_ok=True)
    channels = [c.id for c in s.channels]
    t = truth.frame_t

    # one annotator keys the whole session (every half second, then thinned)
    full = Annotation("keyer", s.channels, frame_rate=FPS, created=stamp, modified=stamp)
    ed = Editor(full)
    step = int(FPS / 2)
    for ch in channels:
        v = np.clip(truth.curves[ch][::step] + rng.normal(0, 0.03, len(t[::step])) + 0.02, 0, 1)
        ed.write_run(ch, t[::step], v)
        ed.thin(ch, 0.0, float(t[-1]), 0.02)
    full.modified = stamp
    full.tool_version = "generated"
    write_annotation(s.annotation_path("keyer"), full, 0)

    effort = session_effort(s, read_hr_log(s.hr_log), sc.duration_s)
    poses = pick_poses(s, FPS, sc.duration_s, 18, effort)
    save_pose_set(s, POSE_SET, poses, "strata by exercise, farthest points in (time, effort)")
    frames = np.array([round(pt * FPS) for pt, _, _ in poses])
    for name, (bias, sd) in BLIND.items():
        a = Annotation(name, s.channels, frame_rate=FPS, created=stamp, modified=stamp)
        ed = Editor(a)
        for ch in channels:
            v = np.clip(truth.curves[ch][frames] + bias + rng.normal(0, sd, len(frames)), 0, 1)
            ed.write_run(ch, frames / FPS, v)
        a.modified = stamp
        a.tool_version = "generated"
        path = keys_path(s, name, POSE_SET)         # blind ratings: kept apart
        path.parent.mkdir(parents=True, exist_ok=True)
        write_annotation(path, a, 0)
