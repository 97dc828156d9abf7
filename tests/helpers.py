"""Small session folders for tests, written as a user would write them."""

from pathlib import Path

VALID = """\
format_version = 1
title = "test session"

[participant]
id = "P01"
sex = "female"
age = 29
height_cm = 168
weight_kg = 61.5
training_level = 6

[heart_rate]
log = "hr.sdf"
format = "auto"

[sync]
hr_offset_s = 2.5
method = "manual"

[[exercises]]
start_s = 0
end_s = 60
name = "treadmill"
kind = "cardio"

[[exercises]]
start_s = 60
end_s = 120
name = "curls"
kind = "strength"
load_kg = 8
where = "both_hands"
reps = 12
"""

SDF = """[HEADER]
INTERVAL=10
STARTTIME=07.05.2009 14:16.07
DURATION=30
[POINTS]
"T6LOG",07.05.2009,14:16.07,0,0.000,0,100,0.1,20,30,18.0,6.0,0,0,0.00,0.000,0,24
"T6LOG",07.05.2009,14:16.17,0,0.000,0,110,0.2,21,31,19.0,6.1,0,0,0.00,0.000,0,24
"T6LOG",07.05.2009,14:16.27,0,0.000,0,120,0.3,22,32,20.0,6.2,0,0,0.00,0.000,0,24
[CUSTOM1]
600
590
"""


def make_session(folder: Path, toml: str = VALID) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "session.toml").write_text(toml, encoding="utf-8")
    (folder / "hr.sdf").write_text(SDF, encoding="latin-1")
    return folder


def keyed_session(folder: Path):
    """A session keyed by zoe: mouth_open monotone through four keys, brows
    linear through two; returns (folder, {channel: Track}) as saved."""
    import numpy as np

    from exertion.io.session_file import load_session
    from exertion.io.store import AnnotationStore
    from exertion.track import Track

    folder = make_session(folder)
    store = AnnotationStore.open(load_session(folder), "zoe", frame_rate=30, autosave_s=1e9)
    for t, v in ((0.0, 0.1), (0.5, 0.7), (1.2, 0.2), (2.0, 0.9)):
        store.editor.set_key("mouth_open", t, v)
    store.editor.set_interpolation("mouth_open", "monotone")
    for t, v in ((0.3, 0.0), (1.5, 0.6)):
        store.editor.set_key("brows", t, v)
    store.save()
    tracks = {c: Track(np.array(tr.times), np.array(tr.values), tr.interpolation)
              for c, tr in store.annotation.tracks.items()}
    store.close()
    return folder, tracks
