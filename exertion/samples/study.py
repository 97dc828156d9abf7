"""A generated study: many participants, each a session keyed in full by
one simulated annotator and blind on a pose set by three more.

    python -m exertion.samples.study OUT --participants 40 [--video] [--seed N]

Bodies, fitness and protocols vary per participant (cardio ramps or sets
of curls at different intensities). Without ``--video`` each session gets
a small stand-in video (32x32 px grey at 30 fps, no sound): the tables
take their time base from the video, and it costs a second, where the
rendered face costs minutes; the sync is the known beep time. ``study.toml`` lists the sessions,
the annotators and their assignments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from exertion.io.atomic import atomic_write_text
from exertion.samples.annotators import BLIND, POSE_SET
from exertion.samples.generate import generate
from exertion.samples.scenarios import Phase, Scenario
from exertion.session import Exercise, Participant


def scenario(i: int, rng) -> Scenario:
    """Participant ``i`` (from 1): a random body, fitness and protocol."""
    male = bool(rng.random() < 0.5)
    age = int(rng.integers(19, 61))
    height = float(rng.normal(178 if male else 165, 7))
    bmi = float(rng.uniform(19, 29))
    weight = round(bmi * (height / 100) ** 2, 1)
    level = int(rng.integers(1, 10))
    pid = f"P{i:02d}"
    if i % 2:        # a treadmill ramp and recovery
        hard = float(rng.uniform(0.6, 1.0))
        walk, run_end, end = 40.0, float(rng.uniform(100, 130)), 170.0
        exercises = (Exercise(5, walk, "treadmill walk", "cardio"),
                     Exercise(walk, run_end, "treadmill run", "cardio"),
                     Exercise(run_end, end, "recovery (standing)", "cardio"))
        mid = (walk + run_end) / 2
        phases = (Phase(0, 5, 0.0), Phase(5, walk, 0.3), Phase(walk, mid, hard * 0.75),
                  Phase(mid, run_end, hard), Phase(run_end, end, 0.0))
        kind, duration = "cardio", end
    else:            # three sets of curls with rests
        loads = np.round(np.array([6, 8, 10]) * rng.uniform(0.8, 1.4), 1)
        exercises, phases, t = [], [Phase(0, 8, 0.0)], 8.0
        for k, kg in enumerate(loads):
            exercises.append(Exercise(t, t + 20, f"biceps curls, set {k + 1}", "strength",
                                      float(kg), "both_hands", 10))
            phases.append(Phase(t, t + 20, float(min(1.0, 0.65 + 0.12 * k)), 2.3))
            phases.append(Phase(t + 20, t + 38, 0.0))
            t += 38
        exercises, phases, kind, duration = tuple(exercises), tuple(phases), "strength", t
    skin = tuple(float(x) for x in rng.uniform([0.45, 0.3, 0.22], [0.86, 0.68, 0.58]))
    return Scenario(
        name=f"{pid}-{kind}", title=f"{pid}: {kind} (generated study)",
        participant=Participant(pid, "male" if male else "female", age, round(height),
                                weight, level),
        duration_s=duration, exercises=exercises, phases=phases,
        beep_s=float(rng.uniform(1.5, 4.0)), beep_hz=float(rng.uniform(2500, 4500)),
        seed=1000 + i, start=f"{(i % 27) + 1:02d}.04.2013 09:{i % 60:02d}.00",
        identity={"skin": skin, "jaw_width": float(rng.uniform(0.92, 1.1)),
                  "face_length": float(rng.uniform(0.94, 1.08))})


def placeholder_video(path: Path, duration_s: float, fps: int = 30) -> Path:
    """A tiny grey H.264 video of the session's length (the time base)."""
    import av

    with av.open(str(path), "w") as out:
        vs = out.add_stream("libx264", rate=fps)
        vs.width, vs.height, vs.pix_fmt = 32, 32, "yuv420p"
        frame = np.full((32, 32, 3), 96, np.uint8)
        for _ in range(int(round(duration_s * fps))):
            for packet in vs.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")):
                out.mux(packet)
        for packet in vs.encode():
            out.mux(packet)
    return path


def study_toml(title: str, sessions: list[str]) -> str:
    lines = [f'title = "{title}"', "generated = true", ""]
    for s in sessions:
        lines += ["[[sessions]]", f'folder = "{s}"', ""]
    for name in ["keyer", *BLIND]:
        lines += ["[[annotators]]", f'name = "{name}"', ""]
    for s in sessions:
        lines += ["[[assignments]]", f'session = "{s}"', 'annotator = "keyer"',
                  'kind = "keys"', ""]
        for name in BLIND:
            lines += ["[[assignments]]", f'session = "{s}"', f'annotator = "{name}"',
                      'kind = "poses"', f'pose_set = "{POSE_SET}"', "blind = true", ""]
    return "\n".join(lines)


def generate_study(out, participants: int, video: bool = False, seed: int = 0,
                   progress=None) -> Path:
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not (out / "study.toml").exists():
        raise SystemExit(f"{out}: a folder with other files in it; give a new or empty one")
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    names = []
    for i in range(1, participants + 1):
        sc = scenario(i, rng)
        folder = generate(sc, out, video=video)
        if not video:
            from exertion.io.session_file import update_session_file

            placeholder_video(folder / "video.mp4", sc.duration_s)
            update_session_file(folder, "media", {"video": "video.mp4"})
        names.append(sc.name)
        if progress:
            progress(i, participants, sc.name)
    atomic_write_text(out / "study.toml",
                      study_toml(f"Generated study of {participants} participants", names))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m exertion.samples.study",
                                 description="Generate a study of many participants.")
    ap.add_argument("out", type=Path)
    ap.add_argument("--participants", type=int, default=10)
    ap.add_argument("--video", action="store_true", help="also render each participant's video")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    if not 1 <= a.participants <= 500:
        ap.error("--participants: 1 to 500")
    folder = generate_study(a.out, a.participants, a.video, a.seed,
                            lambda i, n, name: print(f"{i}/{n} {name}", file=sys.stderr))
    print(folder / "study.toml")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
