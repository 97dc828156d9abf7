"""A BVH skeleton's joint tree, and what its names say: sides (Left/Right,
``lThigh``, ``L_upArm_jnt``, ``_l``), roles (upper arm, knee, wrist ...),
limb pairs, and the points along each limb's chain. ``trainer.skeleton``
maps a body with it."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from exertion.io.bvh import Motion
from exertion.trainer.kinematics import forward_kinematics

SIDES = ("l", "r")
LIMB = {"leg": ("hip", "knee", "ankle", "toe_end"), "arm": ("shoulder", "elbow", "wrist",
                                                            "hand_end")}
HAND_REACH = 0.45         # the hand's end: at most this share of the forearm past the wrist

# role -> (names that say it, names that say it is something else)
ROLE_WORDS = {
    "hip": (r"upleg|upperleg|thigh|femur|hip", r"knee|shin|calf|foot"),
    "knee": (r"knee|shin|calf|lowleg|lowerleg|^leg$", r"upleg|upperleg|thigh|hip"),
    "ankle": (r"foot|ankle", r"knee|shin|calf|^leg$|toe"),
    "shoulder": (r"upperarm|uparm|^arm$|shldr|humerus", r"collar|clav|forearm|hand"),
    "elbow": (r"elbow|forearm|lowarm|lowerarm|radius", r"upperarm|uparm|^arm$|shldr|hand"),
    "wrist": (r"hand|wrist|palm", r"forearm|lowarm|elbow"),
}
LEG_WORDS = r"leg|thigh|knee|shin|calf|foot|ankle|toe|hip"
ARM_WORDS = r"arm|shoulder|shldr|collar|clav|elbow|hand|wrist|finger"


def plain(name: str) -> str:
    """A joint name without namespace, lower case, no spaces."""
    return re.split(r"[:|]", name)[-1].lower().replace(" ", "")


def side_of(name: str) -> str | None:
    """'l', 'r' or None from the side markers in a joint's name."""
    bare = re.split(r"[:|]", name)[-1]
    low = bare.lower()
    if "left" in low and "right" not in low:
        return "l"
    if "right" in low and "left" not in low:
        return "r"
    m = re.match(r"^([lLrR])(?=[A-Z_.\-])", bare) or re.search(r"[_.\-]([lLrR])$", bare) \
        or re.search(r"[_.\-]([lLrR])[_.\-]", bare)
    return m.group(1).lower() if m else None


def role_name(name: str) -> str:
    """A name stripped of side markers and rig decoration, for role words."""
    bare = re.split(r"[:|]", name)[-1]
    bare = re.sub(r"(?i)left|right", "", bare)
    bare = re.sub(r"^[lLrR](?=[A-Z_.\-])", "", bare)
    bare = re.sub(r"[_.\-][lLrR](?=$|[_.\-])", "", bare)
    bare = re.sub(r"(?i)(_?jnt|_?joint|_bind|_def)$", "", bare)
    return re.sub(r"[^a-z0-9]", "", bare.lower())


# -- the tree ---------------------------------------------------------------

class JointTree:
    def __init__(self, motion: Motion):
        self.m = motion
        self.J = len(motion.joints)
        self.kids = [[] for _ in range(self.J)]
        for i, j in enumerate(motion.joints):
            if j.parent >= 0:
                self.kids[j.parent].append(i)
        self.bone = np.array([np.linalg.norm(j.offset) for j in motion.joints])
        self.end = np.array([np.linalg.norm(j.end_site) if j.end_site is not None else 0.0
                             for j in motion.joints])
        # reach: the longest path from a joint down to a leaf (bone lengths)
        self.reach = np.zeros(self.J)
        for i in reversed(range(self.J)):
            below = [self.bone[k] + self.reach[k] for k in self.kids[i]]
            self.reach[i] = max(below + [self.end[i]])
        rest = np.zeros((1, motion.frames.shape[1]))
        pos, _, ends = forward_kinematics(motion, rest)
        self.rest = pos[0].astype(float)
        self.rest_end = {k: v[0].astype(float) for k, v in ends.items()}
        self.side = [side_of(j.name) for j in motion.joints]

    def ancestors(self, i: int) -> list[int]:
        out = []
        while i >= 0:
            out.append(i)
            i = self.m.joints[i].parent
        return out

    def subtree_side(self, i: int) -> str | None:
        """A child chain's side: its own name's, else its descendants' majority."""
        if self.side[i]:
            return self.side[i]
        votes = {"l": 0, "r": 0}
        for k in subtree(self, i)[1:]:
            if self.side[k]:
                votes[self.side[k]] += 1
        if votes["l"] != votes["r"]:
            return "l" if votes["l"] > votes["r"] else "r"
        return None

    def longest_path(self, i: int) -> list[int]:
        path = [i]
        while self.kids[path[-1]]:
            # the farthest reach; on a tie, a real bone over a zero-length one
            k = max(self.kids[path[-1]], key=lambda c: (self.bone[c] + self.reach[c],
                                                        self.bone[c]))
            if self.bone[k] + self.reach[k] <= self.end[path[-1]]:
                break   # the End Site reaches farther than any child
            path.append(k)
        return path


@dataclass
class LimbPair:
    attach: int
    kids: dict[str, int]     # side -> child
    reach: float
    named: bool


def limb_pairs(t: JointTree) -> list[LimbPair]:
    """Left/right child chains of one joint, by name markers, else mirrored
    rest offsets (+X left, the BVH convention)."""
    out = []
    for p in range(t.J):
        by_side: dict[str, list[int]] = {"l": [], "r": []}
        for k in t.kids[p]:
            s = t.subtree_side(k)
            if s:
                by_side[s].append(k)
        if by_side["l"] and by_side["r"]:
            kids = {s: max(v, key=lambda c: t.bone[c] + t.reach[c]) for s, v in by_side.items()}
            out.append(LimbPair(p, kids, min(t.bone[c] + t.reach[c] for c in kids.values()), True))
    if len(out) >= 2:
        return out
    taken = {k for pair in out for k in pair.kids.values()}
    for p in range(t.J):   # no names say the side: mirrored children
        ks = t.kids[p]
        for a in range(len(ks)):
            for b in range(a + 1, len(ks)):
                ka, kb = ks[a], ks[b]
                if ka in taken or kb in taken:
                    continue
                oa, ob = t.m.joints[ka].offset, t.m.joints[kb].offset
                ra, rb = t.bone[ka] + t.reach[ka], t.bone[kb] + t.reach[kb]
                if min(ra, rb) <= 0 or abs(ra - rb) > 0.1 * max(ra, rb):
                    continue
                if oa[0] * ob[0] < 0 and np.linalg.norm(oa[1:] - ob[1:]) < \
                        0.25 * max(np.linalg.norm(oa), np.linalg.norm(ob), 1e-9):
                    left, right = (ka, kb) if oa[0] > 0 else (kb, ka)
                    out.append(LimbPair(p, {"l": left, "r": right}, min(ra, rb), False))
    return out


def count_words(t: JointTree, joints, pattern) -> int:
    return sum(bool(re.search(pattern, role_name(t.m.joints[j].name))) for j in joints)


def subtree(t: JointTree, i: int) -> list[int]:
    out, stack = [], [i]
    while stack:
        k = stack.pop()
        out.append(k)
        stack += t.kids[k]
    return out


# -- a limb's chain -----------------------------------------------------------

@dataclass
class ChainPoint:
    kind: str            # "joint" | "end"
    index: int           # the first joint of a zero-length run (or the End Site's joint)
    run: list[int]       # every joint at this place
    at: float            # distance along the chain from its start


def limb_chain(t: JointTree, start: int, first: int) -> list[ChainPoint]:
    """The longest chain from ``start`` through ``first``, zero-length bones
    collapsed into runs."""
    joints = [start] + t.longest_path(first)
    tol = 1e-4 * max(t.reach[start], 1e-9)
    pts: list[ChainPoint] = []
    at = 0.0
    for j in joints:
        step = t.bone[j] if pts else 0.0
        if pts and step <= tol:
            pts[-1].run.append(j)
            continue
        at += step
        pts.append(ChainPoint("joint", j, [j], at))
    last = joints[-1]
    if t.m.joints[last].end_site is not None and t.end[last] > tol:
        pts.append(ChainPoint("end", last, [last], at + t.end[last]))
    return pts


def role_score(t: JointTree, role: str, pt: ChainPoint, nxt: ChainPoint | None) -> float:
    yes, no = ROLE_WORDS[role]
    names = [role_name(t.m.joints[j].name) for j in pt.run] if pt.kind == "joint" else []
    score = 0.0
    if any(re.search(yes, n) for n in names):
        score += 0.25
    if any(re.search(no, n) for n in names):
        score -= 0.25
    # 'shoulder' is the upper arm when an elbow follows, the clavicle when an arm does
    if role == "shoulder" and nxt is not None and any(n == "shoulder" for n in names):
        after = [role_name(t.m.joints[j].name) for j in nxt.run]
        if any(re.search(ROLE_WORDS["elbow"][0], n) for n in after):
            score += 0.25
        elif any(re.search(r"^arm$|upperarm|uparm", n) for n in after):
            score -= 0.25
    return score


def hand_hub(t: JointTree, pt: ChainPoint, pts: list[ChainPoint]) -> bool:
    """Where a hand branches into fingers, or the chain's last joint."""
    if pt is pts[-1] or (pts[-1].kind == "end" and pt is pts[-2]):
        return True
    grown = [k for j in pt.run for k in t.kids[j] if k not in pt.run
             and t.bone[k] + t.reach[k] > 0]
    return len(grown) >= 2


def limb_points(t: JointTree, pts: list[ChainPoint], limb: str):
    """(upper, middle, lower, end) points of a chain."""
    roles = LIMB[limb][:3]
    total = max(pts[-1].at, 1e-9)
    best, best_score = None, -np.inf
    for i in range(len(pts) - 3):   # a wrist and an ankle need a point after them
        a, b, c = pts[i], pts[i + 1], pts[i + 2]
        if "end" in (a.kind, b.kind, c.kind):
            continue
        b1, b2 = b.at - a.at, c.at - b.at
        if min(b1, b2) < 0.08 * total:
            continue
        s = (b1 + b2) / total
        s += sum(role_score(t, r, p, q) for r, p, q in zip(roles, (a, b, c), (b, c, None)))
        if limb == "arm" and hand_hub(t, c, pts):
            s += 0.3
        if s > best_score:
            best, best_score = i, s
    if best is None:
        return None
    a, b, c = pts[best], pts[best + 1], pts[best + 2]
    after = pts[best + 3:]
    if limb == "arm":
        limit = c.at + HAND_REACH * (c.at - b.at)
        within = [p for p in after if p.at <= limit]
        end = within[-1] if within else after[0]
    else:
        end = after[-1]
    return a, b, c, end
