"""Forward kinematics of a BVH motion and the mapping of its joints to the
body segments the biomechanical model needs.

Joint names of CMU, Mixamo (``mixamorig:``), MotionBuilder/HumanIK and
Unity humanoid skeletons are recognised; a mapping file (TOML, point =
"JointName") overrides. A missing required point is a clear error naming
it and the joints found.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np

from exertion.io.bvh import Motion, MotionError

# point -> candidate joint names (lower case, namespace stripped); "<end>" =
# the joint's End Site.
POINTS = {
    "head_top": ["head<end>", "head_end<joint>", "headtop_end<joint>", "head_top<joint>"],
    "neck": ["neck", "neck1"],
    "hips": ["hips", "pelvis", "root"],
    "l_shoulder": ["leftarm", "leftupperarm", "l_upperarm"],
    "l_elbow": ["leftforearm", "leftlowerarm", "l_forearm"],
    "l_wrist": ["lefthand", "l_hand"],
    "l_hand_end": ["leftfingerbase", "lefthandmiddle1", "lefthand<end>", "lefthandindex1"],
    "r_shoulder": ["rightarm", "rightupperarm", "r_upperarm"],
    "r_elbow": ["rightforearm", "rightlowerarm", "r_forearm"],
    "r_wrist": ["righthand", "r_hand"],
    "r_hand_end": ["rightfingerbase", "righthandmiddle1", "righthand<end>", "righthandindex1"],
    "l_hip": ["leftupleg", "leftupperleg", "l_thigh"],
    "l_knee": ["leftleg", "leftlowerleg", "l_calf"],
    "l_ankle": ["leftfoot", "l_foot"],
    "l_toe_end": ["lefttoebase<end>", "lefttoes<end>", "lefttoe_end<joint>", "lefttoebase"],
    "r_hip": ["rightupleg", "rightupperleg", "r_thigh"],
    "r_knee": ["rightleg", "rightlowerleg", "r_calf"],
    "r_ankle": ["rightfoot", "r_foot"],
    "r_toe_end": ["righttoebase<end>", "righttoes<end>", "righttoe_end<joint>", "righttoebase"],
}


def _plain(name: str) -> str:
    return re.split(r"[:|]", name)[-1].lower().replace(" ", "")


def _rot(axis: str, deg: np.ndarray) -> np.ndarray:
    """Rotation matrices about one axis, (n, 3, 3)."""
    return np.moveaxis(_rot_soa(axis, deg), -1, 0)


def _rot_soa(axis: str, deg: np.ndarray) -> np.ndarray:
    """Rotation matrices about one axis, components first: (3, 3, n)."""
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros((3, 3) + a.shape, dtype=a.dtype)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    k = 3 - i - j
    m[k, k] = 1
    m[i, i] = c
    m[j, j] = c
    m[i, j] = -s
    m[j, i] = s
    return m


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Products of (3, 3, n) rotation stacks, written out per component:
    numpy's matmul loops slowly over many tiny matrices."""
    out = np.empty((3, 3, a.shape[-1]), dtype=np.result_type(a, b))
    for i in range(3):
        a0, a1, a2 = a[i, 0], a[i, 1], a[i, 2]
        for j in range(3):
            np.multiply(a0, b[0, j], out=out[i, j])
            out[i, j] += a1 * b[1, j]
            out[i, j] += a2 * b[2, j]
    return out


def _apply(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(3, 3, n) rotations applied to one vector -> (n, 3)."""
    out = np.empty((r.shape[-1], 3), dtype=r.dtype)
    for i in range(3):
        out[:, i] = r[i, 0] * v[0] + r[i, 1] * v[1] + r[i, 2] * v[2]
    return out


def forward_kinematics(motion: Motion, frames: np.ndarray | None = None, scale: float = 1.0,
                       needed: set[int] | None = None):
    """Global joint positions (n, J, 3), rotations {joint: (3, 3, n)} and End
    Site positions {joint: (n, 3)}, in the file's units x ``scale``; only the
    ``needed`` joints and their ancestors when given."""
    f = motion.frames if frames is None else frames
    # single precision: half the memory traffic, still 0.1 um on a 2 m body
    f = np.asarray(f, dtype=np.float32)
    n = len(f)
    J = len(motion.joints)
    if needed is not None:
        keep = set()
        for j in needed:
            while j >= 0 and j not in keep:
                keep.add(j)
                j = motion.joints[j].parent
    pos = np.zeros((n, J, 3), np.float32)
    rot: dict[int, np.ndarray] = {}
    ends = {}
    for j, joint in enumerate(motion.joints):
        if needed is not None and j not in keep:
            continue
        local = None
        trans = np.zeros((n, 3))
        for k, ch in enumerate(joint.channels):
            col = f[:, joint.first_channel + k]
            c = ch.lower()
            if c.endswith("rotation"):
                r = _rot_soa(c[0], col)
                local = r if local is None else _mul(local, r)
            elif c.endswith("position"):
                trans[:, "xyz".index(c[0])] = col
        if local is None:
            local = np.broadcast_to(np.eye(3, dtype=np.float32)[:, :, None], (3, 3, n)).copy()
        off = (joint.offset * scale).astype(np.float32)
        if joint.parent < 0:
            pos[:, j] = off + trans * scale
            rot[j] = local
        else:
            p = joint.parent
            pos[:, j] = pos[:, p] + _apply(rot[p], off)
            rot[j] = _mul(rot[p], local)
        if joint.end_site is not None:
            ends[j] = pos[:, j] + _apply(rot[j], joint.end_site * scale)
    return pos, rot, ends


def map_points(motion: Motion, mapping_file: str | Path | None = None) -> dict[str, tuple]:
    """point -> ("joint", index) or ("end", index)."""
    names = {_plain(j.name): i for i, j in enumerate(motion.joints)}
    override = {}
    if mapping_file is not None:
        try:
            override = tomllib.loads(Path(mapping_file).read_text(encoding="utf-8"))
            override = override.get("points", override)
        except (OSError, tomllib.TOMLDecodeError) as e:
            raise MotionError(f"{mapping_file}: cannot read the mapping ({e})") from None
    out = {}
    for point, cands in POINTS.items():
        if point in override:
            cands = [_plain(override[point])] + [_plain(override[point]) + "<end>"]
        for c in cands:
            is_end = c.endswith("<end>")
            base = c.replace("<end>", "").replace("<joint>", "")
            if base in names:
                i = names[base]
                if is_end:
                    if motion.joints[i].end_site is None:
                        # a child joint stands where the End Site would be
                        kids = [k for k, jj in enumerate(motion.joints) if jj.parent == i]
                        if kids:
                            out[point] = ("joint", kids[0])
                            break
                        continue
                    out[point] = ("end", i)
                else:
                    out[point] = ("joint", i)
                break
        else:
            raise MotionError(f"{motion.source}: no joint for {point} (looked for "
                              f"{', '.join(c.replace('<end>', ' end site').replace('<joint>', '') for c in cands)}); "
                              f"joints found: {', '.join(j.name for j in motion.joints)}. "
                              "Give a mapping file: [points] " + point + ' = "JointName"')
    return out


def point_tracks(motion, pos, ends, points) -> dict[str, np.ndarray]:
    return {p: (pos[:, i] if kind == "joint" else ends[i]) for p, (kind, i) in points.items()}


def standing_height(motion: Motion, points) -> float:
    """Head top to the lowest foot point in the rest pose (offsets only), in
    file units."""
    rest = np.zeros((1, motion.frames.shape[1]))
    pos, _, ends = forward_kinematics(motion, rest)
    tr = point_tracks(motion, pos, ends, points)
    up = np.argmax(np.abs(tr["head_top"][0] - tr["hips"][0]))
    low = min(tr[p][0, up] for p in ("l_ankle", "r_ankle", "l_toe_end", "r_toe_end"))
    return float(tr["head_top"][0, up] - low)
