import re
import subprocess
import sys

import numpy as np
import pytest

from exertion.io.bvh import MotionError, read_bvh
from exertion.trainer.biomech import energies, work
from exertion.trainer.skeleton import map_skeleton
from conftest import shared

# a small CMU-named skeleton: (name, parent, offset)
SKELETON = [
    ("Hips", None, (0, 0, 0)), ("LeftUpLeg", "Hips", (1.5, -1, 0)),
    ("LeftLeg", "LeftUpLeg", (0, -8, 0)), ("LeftFoot", "LeftLeg", (0, -8, 0)),
    ("LeftToeBase", "LeftFoot", (0, -1, 2)),
    ("RightUpLeg", "Hips", (-1.5, -1, 0)), ("RightLeg", "RightUpLeg", (0, -8, 0)),
    ("RightFoot", "RightLeg", (0, -8, 0)), ("RightToeBase", "RightFoot", (0, -1, 2)),
    ("Spine", "Hips", (0, 2, 0)), ("Neck", "Spine", (0, 8, 0)), ("Head", "Neck", (0, 2, 0)),
    ("LeftArm", "Neck", (3, -1, 0)), ("LeftForeArm", "LeftArm", (0, -5, 0)),
    ("LeftHand", "LeftForeArm", (0, -5, 0)), ("LeftFingerBase", "LeftHand", (0, -1.5, 0)),
    ("RightArm", "Neck", (-3, -1, 0)), ("RightForeArm", "RightArm", (0, -5, 0)),
    ("RightHand", "RightForeArm", (0, -5, 0)), ("RightFingerBase", "RightHand", (0, -1.5, 0)),
]
ENDS = {"LeftToeBase": (0, 0, 1), "RightToeBase": (0, 0, 1), "Head": (0, 3, 0),
        "LeftFingerBase": (0, -1, 0), "RightFingerBase": (0, -1, 0)}


def write_bvh(path, root_positions, rotations=None, frame_time=1 / 120, crlf=False):
    """A BVH file: root XYZ per frame; other joints' rotations zero unless given
    (joint index -> (n, 3) degrees in Z Y X order)."""
    kids = {}
    for name, parent, _ in SKELETON:
        kids.setdefault(parent, []).append(name)
    offsets = {n: o for n, _, o in SKELETON}
    lines = ["HIERARCHY"]

    def emit(name, depth):
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {' '.join(map(str, offsets[name]))}")
        ch = "6 Xposition Yposition Zposition" if depth == 0 else "3"
        lines.append(f"{pad}  CHANNELS {ch} Zrotation Yrotation Xrotation")
        for k in kids.get(name, []):
            emit(k, depth + 1)
        if name in ENDS:
            lines.extend([f"{pad}  End Site", f"{pad}  {{",
                          f"{pad}    OFFSET {' '.join(map(str, ENDS[name]))}", f"{pad}  }}"])
        lines.append(f"{pad}}}")
    emit("Hips", 0)
    n = len(root_positions)
    order = []

    def walk(name):
        order.append(name)
        for k in kids.get(name, []):
            walk(k)
    walk("Hips")
    data = np.zeros((n, 3 + 3 * len(order)))
    data[:, :3] = root_positions
    for j, r in (rotations or {}).items():
        data[:, 3 + 3 * j: 6 + 3 * j] = r
    lines += ["MOTION", f"Frames: {n}", f"Frame Time: {frame_time}"]
    lines += [" ".join(f"{v:.5f}" for v in row) for row in data]
    path.write_text(("\r\n" if crlf else "\n").join(lines) + "\n")
    return path


def test_real_cmu_files_read_with_their_tpose_detected():
    for f, frames in (("motion/cmu-12_01-walk.bvh", 523), ("motion/cmu-01_01-jumps.bvh", 2751)):
        m = read_bvh(shared(f))
        assert len(m.joints) == 31 and m.tpose_frame and len(m.frames) == frames
        assert m.rate == pytest.approx(120, rel=1e-3)


@pytest.mark.parametrize("edit,message", [
    (lambda t: t.replace("Frame Time", "Frame Tim"), "expected 'Frame Time: ...' after MOTION"),
    (lambda t: t.replace("\n0.00000 0.00000", "\n0.00000 nan", 1), "NaN or infinite value"),
    (lambda t: t.replace("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation", 1),
     "CHANNELS says 3, lists 1"),
    (lambda t: t.replace("Zrotation", "Wrotation", 1), "unknown channel 'Wrotation'"),
    (lambda t: t.replace("Frames: 200", "Frames: -3"), "Frames: -3 is negative"),
    (lambda t: t.replace("Frames: 200", "Frames: many"), "Frames: 'many' is not a whole number"),
    (lambda t: re.sub(r"Frame Time: .*", "Frame Time: 0", t), "is not a frame time"),
    (lambda t: re.sub(r"Frame Time: .*", "Frame Time: nan", t), "is not a frame time"),
    (lambda t: re.sub(r"Frame Time: .*", "Frame Time: 1e9", t), "is not a frame time"),
    (lambda t: re.sub(r"Frame Time: .*", "Frame Time: 1e-9", t), "is not a frame time"),
    (lambda t: t.replace("\n0.00000 0.00000", "\n0.00000 1e300", 1), "a value beyond 1e+06"),
    (lambda t: "End Site\n{\n OFFSET 0 0 1\n}\n" + t, "line 1: 'End Site' before any ROOT"),
    (lambda t: "CHANNELS 3 Xrotation Yrotation Zrotation\n" + t, "line 1: CHANNELS before any"),
    (lambda t: t.split("MOTION")[0] + "MOTION\nFrames: 0\nFrame Time: 0.01\n",
     "no frames after 'Frame Time'"),
])
def test_bad_bvh_names_the_file_and_line(tmp_path, edit, message):
    f = write_bvh(tmp_path / "ok.bvh", np.zeros((200, 3)))
    bad = tmp_path / "bad.bvh"
    bad.write_text(edit(f.read_text()))
    with pytest.raises(MotionError) as e:
        read_bvh(bad)
    assert "bad.bvh" in str(e.value) and message in str(e.value)


def test_wrong_channel_count_on_a_frame_line(tmp_path):
    f = write_bvh(tmp_path / "x.bvh", np.zeros((10, 3)))
    lines = f.read_text().split("\n")
    lines[-3] += " 1.0"
    f.write_text("\n".join(lines))
    with pytest.raises(MotionError, match=r"line \d+: 64 values, the hierarchy has 63"):
        read_bvh(f)


def test_a_truncated_file_is_read_with_a_warning(tmp_path):
    f = write_bvh(tmp_path / "ok.bvh", np.zeros((200, 3)))
    f.write_text(f.read_text().rsplit("\n", 3)[0] + "\n")
    m = read_bvh(f)
    assert len(m.frames) == 198
    assert "'Frames: 200' but 198 frame lines: read 198 (the file may be truncated)" in m.notes


def test_joints_are_found_by_the_hierarchy_whatever_their_names(tmp_path):
    f = write_bvh(tmp_path / "x.bvh", np.zeros((10, 3)))
    f.write_text(f.read_text().replace("LeftForeArm", "LeftElbowThing"))
    sk = map_skeleton(read_bvh(f))
    assert sk.where("l_elbow") == "LeftElbowThing" and sk.where("r_elbow") == "RightForeArm"


def test_a_body_without_arms_is_named_with_the_joints_found(tmp_path):
    global SKELETON
    keep = SKELETON
    try:
        SKELETON = [j for j in SKELETON if "Arm" not in j[0] and "Hand" not in j[0]
                    and "Finger" not in j[0]]
        f = write_bvh(tmp_path / "x.bvh", np.zeros((10, 3)))
    finally:
        SKELETON = keep
    with pytest.raises(MotionError, match=r"cannot find two pairs of left and right limbs in "
                                          r"the skeleton \(joints: Hips, LeftUpLeg"):
        energies(read_bvh(f), 1.8, 80, "male")


def test_constant_speed_translation_does_no_work_after_the_start(tmp_path):
    n = 600
    root = np.zeros((n, 3))
    root[:, 1] = 18
    root[:, 2] = np.arange(n) * (1.5 / 120 / 0.08)  # 1.5 m/s once scaled (~0.08 m/unit)
    e = energies(read_bvh(write_bvh(tmp_path / "glide.bvh", root, crlf=True)), 1.8, 80, "male")
    t, w, p, _ = work(e)
    speed = np.linalg.norm(np.diff(e.com, axis=0), axis=1).mean() * 120
    assert 1.0 < speed < 2.5
    assert np.all(w < 1.0)             # moving steadily costs no mechanical work
    assert e.ke_t["trunk"].mean() > 10  # though the body carries kinetic energy


def test_a_dropped_body_exchanges_potential_for_kinetic_energy(tmp_path):
    n = 60
    t = np.arange(n) / 120
    scale = 1.8 / 23.0
    root = np.zeros((n, 3))
    root[:, 1] = 40 - 0.5 * 9.81 * t ** 2 / scale
    e = energies(read_bvh(write_bvh(tmp_path / "drop.bvh", root)), 1.8, 80, "male")
    _, between, _, _ = work(e, step_s=0.5, method="between")
    _, segs, _, _ = work(e, step_s=0.5, method="segments")
    assert between.sum() < 0.05 * segs.sum()  # the total is conserved
    assert segs.sum() > 50                     # while each segment gains kinetic energy


def test_cmu_walk_and_jumps_work_is_of_the_published_order():
    walk = energies(read_bvh(shared("motion/cmu-12_01-walk.bvh")), 1.78, 75, "male")
    jump = energies(read_bvh(shared("motion/cmu-01_01-jumps.bvh")), 1.78, 75, "male")
    _, ww, wp, _ = work(walk)
    _, jw, jp, _ = work(jump)
    dist = np.linalg.norm(walk.com[-1, [0, 2]] - walk.com[0, [0, 2]])
    assert 0.9 < dist / walk.time[-1] < 1.6        # a walk
    per_kg_m = ww.sum() / 75 / dist
    assert 0.5 < per_kg_m < 4.0                     # Winter: level walking ~1.09 J/kg/m
    between = work(walk, method="between")[1].sum() / 75 / dist
    assert between < per_kg_m                       # W_n >= W_wb
    assert jp.mean() > 2 * wp.mean()                # jumping does more work per second
    hip = work(walk, method="hip")[1].sum()
    com = work(walk, method="com")[1].sum()
    assert hip != com and hip > 0                   # the root alone moves differently
    assert not walk.glitch.any() and not jump.glitch.any()


def test_glitches_are_detected_and_left_out(tmp_path):
    n = 240
    root = np.zeros((n, 3))
    root[:, 1] = 18
    root[120, 0] = 400   # one frame where the tracker throws the body 30 m sideways
    e = energies(read_bvh(write_bvh(tmp_path / "g.bvh", root)), 1.8, 80, "male")
    assert 1 <= e.glitch.sum() <= 20
    _, w, _, _ = work(e)
    assert w.max() < 100
    assert any("glitches" in n for n in e.notes)


def test_loads_add_work_to_a_curl(tmp_path):
    n = 480
    root = np.zeros((n, 3))
    root[:, 1] = 18
    curl = np.zeros((n, 3))
    curl[:, 2] = -70 * (1 - np.cos(2 * np.pi * np.arange(n) / 120)) / 2   # X rotation
    rots = {13: curl, 17: curl}   # forearms
    f = write_bvh(tmp_path / "curl.bvh", root, rots)
    plain = work(energies(read_bvh(f), 1.8, 80, "male"))[1].sum()
    loaded = work(energies(read_bvh(f), 1.8, 80, "male", {"left": 10, "right": 10}))[1].sum()
    assert loaded > plain + 100


def test_motion_command(tmp_path):
    r = subprocess.run([sys.executable, "-m", "exertion", "motion",
                        str(shared("motion/cmu-12_01-walk.bvh")), "--height", "1.78",
                        "--weight", "75", "--sex", "m", "--json"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    import json

    s = json.loads(r.stdout)
    assert s["glitch_frames"] == 0 and 0.5 < s["work_j_per_kg_per_m"] < 4
    assert len(s["per_step"]["work_j"]) == 4


def test_a_single_frame_reads_but_has_no_motion(tmp_path):
    f = write_bvh(tmp_path / "one.bvh", np.zeros((1, 3)))
    m = read_bvh(f)
    assert len(m.frames) == 1
    with pytest.raises(MotionError, match="1 frame: a motion needs at least two frames"):
        energies(m, 1.8, 80, "male")
