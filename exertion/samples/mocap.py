"""Generated motion-capture sessions (the thesis's first capture kind: full
body motion + a heart-rate log, no video), for the trainer to learn the
metabolic model from out of the box.

A procedural skeleton (CMU joint names, units of 10 cm) runs, squats and
curls dumbbells; its heart rate follows the metabolic model's default
(system.md formula, between-segment power over 60 s steps) with beat noise.
Everything written says it is generated (session title, SDF header).

    python -m exertion.samples.mocap OUT_DIR [--minutes 6]
"""

from __future__ import annotations

import sys
from datetime import datetime
from pathlib import Path

import numpy as np
from exertion.io.atomic import atomic_write_text
from exertion.io.bvh import read_bvh
from exertion.io.hr.sdf import write_sdf
from exertion.io.session_file import write_session
from exertion.session import Exercise, Participant, Session, Sync
from exertion.trainer.biomech import energies, work
from exertion.trainer.metabolic import (WORK_METHOD, MetabolicConstants, metabolic_outputs,
                                        rcn_from_power)

# (name, parent, offset in file units of 10 cm)
SKELETON = [
    ("Hips", None, (0, 0, 0)), ("LeftUpLeg", "Hips", (0.9, -0.6, 0)),
    ("LeftLeg", "LeftUpLeg", (0, -4.3, 0)), ("LeftFoot", "LeftLeg", (0, -4.2, 0)),
    ("LeftToeBase", "LeftFoot", (0, -0.6, 1.3)),
    ("RightUpLeg", "Hips", (-0.9, -0.6, 0)), ("RightLeg", "RightUpLeg", (0, -4.3, 0)),
    ("RightFoot", "RightLeg", (0, -4.2, 0)), ("RightToeBase", "RightFoot", (0, -0.6, 1.3)),
    ("Spine", "Hips", (0, 1.2, 0)), ("Neck", "Spine", (0, 3.9, 0)), ("Head", "Neck", (0, 1.0, 0)),
    ("LeftArm", "Neck", (1.8, -0.5, 0)), ("LeftForeArm", "LeftArm", (0, -2.9, 0)),
    ("LeftHand", "LeftForeArm", (0, -2.6, 0)), ("LeftFingerBase", "LeftHand", (0, -0.8, 0)),
    ("RightArm", "Neck", (-1.8, -0.5, 0)), ("RightForeArm", "RightArm", (0, -2.9, 0)),
    ("RightHand", "RightForeArm", (0, -2.6, 0)), ("RightFingerBase", "RightHand", (0, -0.8, 0)),
]
ENDS = {"LeftToeBase": (0, 0, 0.6), "RightToeBase": (0, 0, 0.6), "Head": (0, 2.0, 0),
        "LeftFingerBase": (0, -0.6, 0), "RightFingerBase": (0, -0.6, 0)}
JOINT = {name: i for i, (name, _, _) in enumerate(SKELETON)}
HIP_HEIGHT = 9.7  # file units: standing hip height


def _order():
    kids = {}
    for name, parent, _ in SKELETON:
        kids.setdefault(parent, []).append(name)
    order = []

    def walk(n):
        order.append(n)
        for k in kids.get(n, []):
            walk(k)
    walk("Hips")
    return order, kids


def activity(kind: str, seconds: float, rate: float, rng, speed: float = 3.0,
             rep_hz: float = 0.45):
    """Root position (n, 3) and joint rotations {joint: (n, 3) Z Y X degrees}.
    ``run`` moves at ``speed`` m/s (slower is a walk: shorter, slower
    strides); ``curl`` lifts ``rep_hz`` times a second."""
    n = int(round(seconds * rate))
    t = np.arange(n) / rate
    root = np.zeros((n, 3))
    root[:, 1] = HIP_HEIGHT
    rot = {}
    sway = 0.3 * np.sin(2 * np.pi * 0.2 * t + rng.uniform(0, 6))
    if kind == "run":
        f = 0.55 + 0.3 * speed   # strides per second (1.4 at 3 m/s)
        a = min(1.0, 0.45 + 0.18 * speed)
        ph = 2 * np.pi * f * t
        root[:, 2] = 10.0 * speed * t
        root[:, 1] += 0.5 * a * a * np.abs(np.sin(ph))
        for side, s in (("Left", 1), ("Right", -1)):
            hip = 35 * a * np.sin(ph + (0 if s > 0 else np.pi))
            knee = -45 * a - 40 * a * np.maximum(0, np.sin(ph + (0 if s > 0 else np.pi) - 1))
            rot[JOINT[f"{side}UpLeg"]] = np.stack([0 * t, 0 * t, -hip], 1)
            rot[JOINT[f"{side}Leg"]] = np.stack([0 * t, 0 * t, -knee], 1)
            arm = 40 * a * np.sin(ph + (np.pi if s > 0 else 0))
            rot[JOINT[f"{side}Arm"]] = np.stack([0 * t, 0 * t, -arm], 1)
            rot[JOINT[f"{side}ForeArm"]] = np.stack([0 * t, 0 * t, np.full(n, -80.0)], 1)
    elif kind == "squat":
        depth = (1 - np.cos(2 * np.pi * 0.4 * t)) / 2   # 0..1, 2.5 s per squat
        root[:, 1] -= 3.5 * depth
        for side in ("Left", "Right"):
            rot[JOINT[f"{side}UpLeg"]] = np.stack([0 * t, 0 * t, -95 * depth], 1)
            rot[JOINT[f"{side}Leg"]] = np.stack([0 * t, 0 * t, 110 * depth], 1)
        rot[JOINT["Spine"]] = np.stack([0 * t, 0 * t, -25 * depth], 1)
    elif kind == "curl":
        lift = (1 - np.cos(2 * np.pi * rep_hz * t)) / 2
        for side in ("Left", "Right"):
            rot[JOINT[f"{side}ForeArm"]] = np.stack([0 * t, 0 * t, -140 * lift], 1)
    root[:, 0] += sway
    return root, rot


def write_bvh(path: Path, root, rot, rate: float) -> None:
    order, kids = _order()
    offsets = {n: o for n, _, o in SKELETON}
    lines = ["HIERARCHY"]

    def emit(name, depth):
        pad = "\t" * depth
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET {' '.join(f'{v:.4f}' for v in offsets[name])}")
        ch = "6 Xposition Yposition Zposition" if depth == 0 else "3"
        lines.append(f"{pad}\tCHANNELS {ch} Zrotation Yrotation Xrotation")
        for k in kids.get(name, []):
            emit(k, depth + 1)
        if name in ENDS:
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{",
                          f"{pad}\t\tOFFSET {' '.join(f'{v:.4f}' for v in ENDS[name])}",
                          f"{pad}\t}}"])
        lines.append(f"{pad}}}")
    emit("Hips", 0)
    n = len(root)
    data = np.zeros((n, 3 + 3 * len(order)))
    data[:, :3] = root
    data[:, 3:6] = 0.0
    for j, r in rot.items():
        k = order.index(SKELETON[j][0])
        data[:, 3 + 3 * k: 6 + 3 * k] = r
    lines += ["MOTION", f"Frames: {n}", f"Frame Time: {1 / rate:.7f}"]
    lines += [" ".join(f"{v:.3f}" for v in row) for row in data]
    atomic_write_text(path, "\n".join(lines) + "\n")


PLAN = [("rest", 60), ("run", 120), ("rest", 60), ("squat", 60), ("rest", 30), ("curl", 60),
        ("rest", 60)]


def generate(out: Path, minutes: float | None = None, seed: int = 7, rate: float = 30.0,
             participant=None) -> Path:
    """A session folder: motion.bvh, hr.sdf, session.toml (no video)."""
    rng = np.random.default_rng(seed)
    p = participant or Participant("M01", "male", 31, 178, 76, 5)
    plan = PLAN
    if minutes is not None:
        scale = minutes * 60 / sum(s for _, s in PLAN)
        plan = [(k, max(5, round(s * scale))) for k, s in PLAN]
    roots, rots, exercises, t0 = [], [], [], 0.0
    for kind, secs in plan:
        root, rot = activity(kind, secs, rate, rng)
        if roots:
            root[:, 2] += roots[-1][-1, 2]
        roots.append(root)
        rots.append(rot)
        if kind != "rest":
            load = 8.0 if kind == "curl" else 0.0
            exercises.append(Exercise(t0, t0 + secs, kind, "cardio" if kind == "run" else
                                      "strength", load, "both_hands" if load else None,
                                      None if kind == "run" else int(secs * 0.42)))
        t0 += secs
    root = np.concatenate(roots)
    rot = {j: np.concatenate([r.get(j, np.zeros((len(rr), 3))) for r, rr in zip(rots, roots)])
           for j in set().union(*rots)}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_bvh(out / "motion.bvh", root, rot, rate)
    e = energies(read_bvh(out / "motion.bvh"), p.height_cm / 100, p.weight_kg, p.sex)
    _, _, power, _ = work(e, 1.0, WORK_METHOD)
    rcn = rcn_from_power(power, MetabolicConstants.published(p.training_level), rcn0=0.1)
    m = metabolic_outputs(rcn, p)
    hr = m["hr"] + rng.normal(0, 1.5, len(rcn))
    t = np.arange(len(rcn), dtype=float)
    keep = t % 2 == 0
    write_sdf(out / "hr.sdf", datetime(2012, 5, 3, 9, 0, 0), t[keep], np.round(hr[keep]),
              {k: m[k][keep] for k in ("epoc", "respiration", "vo2", "energy")},
              header={"GENERATED_BY": "exertion.samples.mocap"}, interval=2)
    s = Session(out, p, hr_log=out / "hr.sdf", exercises=exercises, motion=out / "motion.bvh",
                sync=Sync(0.0, "manual", None),
                title="Motion capture: run, squats, curls (generated sample)", generated=True)
    write_session(s)
    return out


if __name__ == "__main__":
    args = sys.argv[1:]
    minutes = None
    if "--minutes" in args:
        i = args.index("--minutes")
        minutes = float(args[i + 1])
        del args[i:i + 2]
    print(generate(Path(args[0] if args else "mocap_session"), minutes))
