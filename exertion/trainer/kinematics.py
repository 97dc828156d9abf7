"""Forward kinematics of a BVH motion: global joint positions and
rotations per frame, vectorised over frames (one stack of 3x3 matrices per
joint, written out per component), in the file's units times a scale.

A root whose OFFSET and absolute position channels both hold the hip height
(``Motion.root_offset_in_position``) counts it once.
"""

from __future__ import annotations

import numpy as np

from exertion.io.bvh import Motion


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
        if joint.parent < 0 and motion.root_offset_in_position:
            off = np.zeros(3, np.float32)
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
