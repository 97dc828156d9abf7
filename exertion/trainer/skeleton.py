"""Which joints of a skeleton are the body points the biomechanical model
needs: mapped by the hierarchy first, names second.

Exporters name and build skeletons their own way (``LeftShoulder`` is the
clavicle in MotionBuilder/HumanIK files and the upper arm in MocapBank
ones; Maya rigs say ``L_upArm_jnt``, Poser ``lShldr``), so names alone
break on the next file. Instead:

1. Sides from markers in the names (Left/Right, a leading ``l``/``L``
   before a capital or ``_``, a trailing ``_l``/``.L``; namespaces such as
   ``mixamorig:`` stripped), or from the rest pose (+X is left) where no
   name says.
2. Limbs are pairs of left/right child chains of one joint; the two longest
   pairs are the legs (attached nearer the root) and the arms.
3. Along each limb's longest chain, zero-length bones collapsed, the
   hip-knee-ankle (shoulder-elbow-wrist) triple is the pair of consecutive
   bones that is longest, with names breaking ties and the wrist being where
   the hand branches into fingers.
4. The head is the longest unsided chain above the arms; the hips are where
   the legs attach.
5. The up axis from the motion (head above feet), the standing height in
   file units from the rest pose where it stands upright (else from the bone
   lengths), and the units guessed from that height.

A mapping file (TOML) wins: ``[points] l_shoulder = "LeftArm"`` (a joint),
``head_top = "Head/end"`` (its End Site), and ``up = "z"`` (or ``-y``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from exertion.io.bvh import Motion, MotionError
from exertion.tomlfile import read_toml
from exertion.trainer.joints import (ARM_WORDS, LEG_WORDS, LIMB, SIDES, ChainPoint, JointTree,
                                     count_words, limb_chain, limb_pairs, limb_points, plain,
                                     role_name, side_of, subtree)
from exertion.trainer.kinematics import forward_kinematics

__all__ = ["Skeleton", "POINTS", "map_skeleton", "point_tracks", "side_of", "plain",
           "role_name"]

POINTS = ("head_top", "neck", "hips") + tuple(f"{s}_{p}" for s in SIDES for limb in LIMB
                                              for p in LIMB[limb])
ANKLE_HEIGHT = 0.039      # of the standing height (Drillis & Contini 1966)
AXES = "xyz"

@dataclass
class Skeleton:
    """How a motion's joints became body points, and what the file is."""

    points: dict[str, tuple[str, int]]   # point -> ("joint", i) | ("end", i)
    orient: dict[str, int]               # point -> the joint whose rotation orients what
    #                                       follows it (the last of a zero-length run)
    up: int                              # 0, 1, 2
    up_sign: float
    up_detected: bool
    height_units: float                  # standing height in file units
    height_method: str
    units: str
    how: dict[str, str] = field(default_factory=dict)   # point -> "hierarchy" | "mapping file"
    notes: list[str] = field(default_factory=list)
    joint_names: list[str] = field(default_factory=list)

    @property
    def up_vector(self) -> np.ndarray:
        v = np.zeros(3)
        v[self.up] = self.up_sign
        return v

    @property
    def up_name(self) -> str:
        return ("-" if self.up_sign < 0 else "+") + AXES[self.up].upper()

    @property
    def horizontal(self) -> tuple[int, int]:
        return tuple(a for a in range(3) if a != self.up)

    def where(self, point: str) -> str:
        kind, i = self.points[point]
        name = self.joint_names[i]
        return f"{name} end site" if kind == "end" else name

    def describe(self) -> dict[str, str]:
        return {p: f"{self.where(p)} ({self.how.get(p, 'hierarchy')})" for p in POINTS}

    def to_dict(self) -> dict:
        return {"up_axis": self.up_name, "up_detected": self.up_detected,
                "height_units": round(self.height_units, 4), "height_method": self.height_method,
                "units": self.units, "points": {p: self.where(p) for p in POINTS},
                "how": {p: self.how.get(p, "hierarchy") for p in POINTS}, "notes": self.notes}


def point_tracks(points: dict, pos: np.ndarray, ends: dict) -> dict[str, np.ndarray]:
    """Each point's positions over frames, from ``forward_kinematics``'s joint
    positions and End Sites."""
    return {p: (pos[:, i] if kind == "joint" else ends[i]) for p, (kind, i) in points.items()}


# -- the whole body -------------------------------------------------------

def _override(mapping_file) -> tuple[dict[str, str], str | None]:
    if mapping_file is None:
        return {}, None
    data = read_toml(mapping_file, MotionError)
    pts = data.get("points", data)
    up = data.get("up")
    if not isinstance(pts, dict) or (up is not None and not isinstance(up, str)):
        raise MotionError(f"{mapping_file}: expected [points] point = \"JointName\" and "
                          "optionally up = \"y\"")
    unknown = [k for k in pts if k not in POINTS and k != "up"]
    if unknown:
        raise MotionError(f"{mapping_file}: unknown point {unknown[0]!r} (points: "
                          f"{', '.join(POINTS)})")
    bad = [k for k, v in pts.items() if k != "up" and not isinstance(v, str)]
    if bad:
        raise MotionError(f"{mapping_file}: {bad[0]}: expected a joint name in quotes")
    return {k: v for k, v in pts.items() if k != "up"}, up


def _resolve(motion: Motion, point: str, name: str, source) -> tuple[str, int]:
    want_end = name.lower().endswith("/end")
    base = plain(name[:-4] if want_end else name)
    for i, j in enumerate(motion.joints):
        if plain(j.name) == base:
            if want_end:
                if j.end_site is None:
                    raise MotionError(f"{source}: {point} = {name!r}: {j.name} has no End Site")
                return ("end", i)
            return ("joint", i)
    raise MotionError(f"{source}: {point} = {name!r}: no such joint (joints: "
                      f"{', '.join(j.name for j in motion.joints)[:400]})")


def _fail(motion: Motion, what: str):
    raise MotionError(f"{motion.source}: cannot find {what} in the skeleton (joints: "
                      f"{', '.join(j.name for j in motion.joints)[:400]}); give a mapping file: "
                      "[points] l_shoulder = \"JointName\" ...")


def _neck(t: JointTree, pts: list[ChainPoint]) -> ChainPoint:
    """The base of the neck: a joint named neck at or just above the arms,
    else the first joint above them."""
    for p in pts[:2]:
        for j in p.run:
            if p.kind == "joint" and "neck" in role_name(t.m.joints[j].name):
                return ChainPoint("joint", j, p.run[p.run.index(j):], p.at)
    return pts[1] if len(pts) > 1 else pts[0]


def _by_hierarchy(t: JointTree):
    """point -> ChainPoint, from the hierarchy."""
    pairs = sorted(limb_pairs(t), key=lambda p: -p.reach)
    if len(pairs) < 2:
        _fail(t.m, "two pairs of left and right limbs")
    a, b = pairs[0], pairs[1]
    named = a.named and b.named
    if a.attach in t.ancestors(b.attach) and a.attach != b.attach:
        legs, arms = a, b
    elif b.attach in t.ancestors(a.attach) and a.attach != b.attach:
        legs, arms = b, a
    else:
        def leggy(p):
            js = [j for k in p.kids.values() for j in subtree(t, k)]
            return count_words(t, js, LEG_WORDS) - count_words(t, js, ARM_WORDS)
        legs, arms = (a, b) if leggy(a) >= leggy(b) else (b, a)
    found: dict[str, ChainPoint] = {}
    for limb, pair in (("leg", legs), ("arm", arms)):
        for side, kid in pair.kids.items():
            pts = limb_chain(t, pair.attach, kid)
            got = limb_points(t, pts, limb)
            if got is None:
                _fail(t.m, f"the {'left' if side == 'l' else 'right'} {limb}'s joints")
            for role, p in zip(LIMB[limb], got):
                found[f"{side}_{role}"] = p
    found["hips"] = ChainPoint("joint", legs.attach, [legs.attach], 0.0)
    # the head: the longest unsided chain above the arms
    chest = arms.attach
    up_kids = [k for k in t.kids[chest] if t.subtree_side(k) is None]
    if not up_kids:
        _fail(t.m, "the neck and head above the arms")
    neck = max(up_kids, key=lambda k: t.bone[k] + t.reach[k])
    pts = limb_chain(t, chest, neck)
    found["neck"] = _neck(t, pts)
    found["head_top"] = pts[-1]
    notes = [] if named else ["no joint names say left or right: sides taken from the rest "
                              "pose (+X is left)"]
    return found, notes


def _up_axis(tr: dict, forced: str | None, source) -> tuple[int, float, bool, str | None]:
    if forced is not None:
        f = forced.strip().lower()
        m = re.fullmatch(r"([+-]?)([xyz])", f)
        if not m:
            raise MotionError(f"{source}: up = {forced!r}: use x, y or z (with - for down)")
        return AXES.index(m.group(2)), -1.0 if m.group(1) == "-" else 1.0, False, None
    v = tr["head_top"] - 0.5 * (tr["l_ankle"] + tr["r_ankle"])
    med = np.median(v, axis=0)
    axis = int(np.argmax(np.abs(med)))
    if np.abs(med[axis]) >= 0.6 * np.linalg.norm(med):
        return axis, float(np.sign(med[axis]) or 1.0), True, None
    return 1, 1.0, False, "the motion does not show which way is up (head above the feet): " \
        "Y taken as up (say up = \"z\" in a mapping file otherwise)"


def _units(h: float) -> str:
    for lo, hi, name in ((1.2, 2.3, "metres"), (20, 45, "CMU-style units of about 5.6 cm"),
                         (48, 90, "inches"), (115, 235, "centimetres"),
                         (1150, 2350, "millimetres")):
        if lo <= h <= hi:
            return name
    return "units not recognised by the height"


def map_skeleton(motion: Motion, mapping_file=None) -> Skeleton:
    """Map a motion's joints to the body points (see the module docstring)."""
    if len(motion.joints) < 5:
        _fail(motion, "a body (a head, two arms and two legs)")
    override, up_forced = _override(mapping_file)
    t = JointTree(motion)
    how: dict[str, str] = {}
    notes: list[str] = []
    try:
        found, notes = _by_hierarchy(t)
        points = {p: (q.kind, q.index) for p, q in found.items()}
        orient = {p: q.run[-1] for p, q in found.items() if q.kind == "joint"}
    except MotionError:
        if len(override) < len(POINTS):
            raise
        points, orient = {}, {}
    for point, name in override.items():
        points[point] = _resolve(motion, point, name, mapping_file)
        if points[point][0] == "joint":
            orient[point] = points[point][1]
        how[point] = "mapping file"
    # the motion's frames (a sample) for the up axis and the standing height
    n = len(motion.frames)
    sample = motion.frames[np.unique(np.linspace(0, n - 1, min(n, 240)).astype(int))]
    needed = {i for _, i in points.values()}
    pos, _, ends = forward_kinematics(motion, sample, needed=needed)
    tr = {p: v.astype(float) for p, v in point_tracks(points, pos, ends).items()}
    up, sign, detected, note = _up_axis(tr, up_forced, mapping_file)
    if note:
        notes.append(note)
    height, method = _standing_height(t, points, tr, up, sign)
    return Skeleton(points, orient, up, sign, detected, height, method, _units(height), how,
                    notes, [j.name for j in motion.joints])


def _rest(t: JointTree, point) -> np.ndarray:
    kind, i = point
    return t.rest_end[i] if kind == "end" else t.rest[i]


def _standing_height(t: JointTree, points, tr, up: int, sign: float) -> tuple[float, str]:
    """Head top to the soles, in file units: from the rest pose when it
    stands upright along the up axis, else from the bone lengths."""
    u = np.zeros(3)
    u[up] = sign
    rest = {p: _rest(t, q) for p, q in points.items()}
    legs = [np.linalg.norm(rest[f"{s}_hip"] - rest[f"{s}_knee"])
            + np.linalg.norm(rest[f"{s}_knee"] - rest[f"{s}_ankle"]) for s in SIDES]
    drop = [float((rest[f"{s}_hip"] - rest[f"{s}_ankle"]) @ u) for s in SIDES]
    head_up = float((rest["head_top"] - rest["hips"]) @ u)
    upright = min(d / max(L, 1e-9) for d, L in zip(drop, legs)) >= 0.9 and head_up > 0
    if upright:
        low = min(float(rest[p] @ u) for p in ("l_ankle", "r_ankle", "l_toe_end", "r_toe_end"))
        return float(rest["head_top"] @ u) - low, "from the rest pose"
    med = lambda v: float(np.median(np.linalg.norm(v, axis=1)))  # noqa: E731
    trunk = med(tr["neck"] - tr["hips"])
    head = med(tr["head_top"] - tr["neck"])
    hip_drop = float(np.median(np.maximum(
        ((tr["hips"] - 0.5 * (tr["l_hip"] + tr["r_hip"])) @ u), 0.0)))
    h = (float(np.mean(legs)) + hip_drop + trunk + head) / (1 - ANKLE_HEIGHT)
    return h, "from the bone lengths (the rest pose does not stand upright)"
