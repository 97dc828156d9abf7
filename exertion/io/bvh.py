"""BVH motion capture files, read by the project's own parser.

(bvhio was considered; it builds per-joint Python objects per frame, which
is slow for 10-minute takes, and its errors do not name the line; this
reader keeps every frame in one numpy array.)

What exporters write and this reader takes: any channel order per joint,
CRLF, End Sites, ``*_End`` joints that carry channels, a leading T-pose
frame (a first frame with the joint rotations at zero, as CMU files have:
left out and reported), a root whose OFFSET and absolute position channels
both hold the hip height (counted once), a ``Frames:`` count that disagrees
with the rows (warned; the rows are read). Bad input -> ``MotionError``
naming the file and the line.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exertion.errors import InputError

CHANNEL_NAMES = {f"{a}{kind}" for a in "xyz" for kind in ("position", "rotation")}
MIN_FRAME_TIME, MAX_FRAME_TIME = 1e-4, 10.0     # 10 kHz to 0.1 Hz
MAX_VALUE = 1e6                                  # file units or degrees
MAX_CHANNELS = 6


class MotionError(InputError):
    pass


@dataclass
class Joint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str]
    end_site: np.ndarray | None = None   # offset of the End Site, if any
    first_channel: int = 0


@dataclass
class Motion:
    source: str
    joints: list[Joint]
    frame_time: float
    frames: np.ndarray          # (n, channels) as in the file (degrees, file units)
    tpose_frame: bool = False   # frame 0 is a T-pose (kept out of ``frames``)
    notes: list[str] = field(default_factory=list)
    root_offset_in_position: bool = False   # the root's position channels include its OFFSET

    @property
    def rate(self) -> float:
        return 1.0 / self.frame_time

    @property
    def duration_s(self) -> float:
        return len(self.frames) * self.frame_time

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(name)


def _tpose_first(rot: np.ndarray) -> bool:
    """Frame 0 is a T-pose: most of its rotations are exactly zero and it
    jumps to frame 1 far more than the motion moves from frame to frame."""
    mostly_zero = np.mean(rot[0] == 0.0) >= 0.8
    jump = np.abs(rot[1] - rot[0]).max()
    steps = np.abs(np.diff(rot[1:min(len(rot), 200)], axis=0)).max(axis=1)
    return bool(mostly_zero and jump > 10 * max(np.median(steps), 0.5))


def _root_offset_in_position(root: Joint, frames: np.ndarray) -> bool:
    """The root's position channels hold its OFFSET too (MotionBuilder writes
    the hip height in both): on every axis where the offset is large, the
    channels' median lies near it."""
    off = np.asarray(root.offset, float)
    size = float(np.linalg.norm(off))
    if size == 0 or not len(frames):
        return False
    seen = False
    for k, ch in enumerate(root.channels):
        c = ch.lower()
        if not c.endswith("position"):
            continue
        a = "xyz".index(c[0])
        if abs(off[a]) < 0.1 * size:
            continue
        seen = True
        med = float(np.median(frames[:, root.first_channel + k]))
        if abs(med - off[a]) > 0.25 * abs(off[a]):
            return False
    return seen


class _Parser:
    """The HIERARCHY section, line by line."""

    def __init__(self, path: Path):
        self.path = path
        self.joints: list[Joint] = []
        self.stack: list[int] = []       # joint index, or -2 for an End Site block
        self.in_end = False
        self.n_channels = 0

    def fail(self, line_no: int, what: str):
        raise MotionError(f"{self.path}: line {line_no}: {what}")

    def line(self, line_no: int, parts: list[str]) -> None:
        key = parts[0].upper()
        if key == "HIERARCHY":
            return
        if key in ("ROOT", "JOINT"):
            self._joint(line_no, key, parts)
        elif key == "END":
            if not self.joints:
                self.fail(line_no, "'End Site' before any ROOT (not a BVH hierarchy)")
            self.in_end = True
        elif key == "{":
            self.stack.append(-2 if self.in_end else len(self.joints) - 1)
        elif key == "}":
            if not self.stack:
                self.fail(line_no, "'}' without its '{'")
            if self.stack.pop() == -2:
                self.in_end = False
        elif key == "OFFSET":
            self._offset(line_no, parts)
        elif key == "CHANNELS":
            self._channels(line_no, parts)
        else:
            self.fail(line_no, f"unexpected {parts[0][:40]!r} in HIERARCHY")

    def _joint(self, line_no, key, parts):
        if len(parts) < 2:
            self.fail(line_no, f"{parts[0]} without a name")
        if key == "ROOT" and self.joints:
            self.fail(line_no, "a second ROOT (one skeleton per file)")
        if key == "JOINT" and not self.stack:
            self.fail(line_no, "JOINT outside the ROOT's braces" if self.joints
                      else "JOINT before any ROOT (not a BVH hierarchy)")
        if self.in_end:
            self.fail(line_no, "a JOINT inside an End Site")
        parent = self.stack[-1] if self.stack else -1
        self.joints.append(Joint(" ".join(parts[1:]), parent, np.zeros(3), []))

    def _offset(self, line_no, parts):
        if not self.joints:
            self.fail(line_no, "OFFSET before any ROOT (not a BVH hierarchy)")
        try:
            off = np.array([float(x) for x in parts[1:4]])
        except ValueError:
            self.fail(line_no, f"OFFSET needs three numbers, got {' '.join(parts[1:])[:60]!r}")
        if len(off) != 3 or not np.all(np.isfinite(off)) or np.abs(off).max() > MAX_VALUE:
            self.fail(line_no, f"OFFSET needs three finite numbers (|x| <= {MAX_VALUE:g})")
        if self.in_end:
            owner = self.stack[-2] if len(self.stack) >= 2 and self.stack[-1] == -2 \
                else self.stack[-1] if self.stack else -1
            if owner < 0:
                self.fail(line_no, "an End Site OFFSET outside any joint")
            self.joints[owner].end_site = off
        else:
            self.joints[-1].offset = off

    def _channels(self, line_no, parts):
        if not self.joints:
            self.fail(line_no, "CHANNELS before any ROOT (not a BVH hierarchy)")
        if self.in_end:
            self.fail(line_no, "CHANNELS inside an End Site")
        try:
            n = int(parts[1])
        except (IndexError, ValueError):
            self.fail(line_no, "CHANNELS needs a count")
        if not 0 <= n <= MAX_CHANNELS:
            self.fail(line_no, f"CHANNELS {n}: a joint has 0 to {MAX_CHANNELS} channels")
        names = parts[2:2 + n]
        if len(names) != n or len(parts) > 2 + n:
            self.fail(line_no, f"CHANNELS says {n}, lists {len(parts) - 2}")
        bad = [c for c in names if c.lower() not in CHANNEL_NAMES]
        if bad:
            self.fail(line_no, f"unknown channel {bad[0][:40]!r} (known: Xposition ... "
                      "Zrotation)")
        if len({c.lower() for c in names}) != len(names):
            self.fail(line_no, "a channel named twice")
        j = self.joints[-1]
        if j.channels:
            self.fail(line_no, f"a second CHANNELS line for {j.name}")
        j.channels = names
        j.first_channel = self.n_channels
        self.n_channels += n


def _header_number(line: tuple[int, str], label: str, path: Path, cast):
    n, text = line
    head, _, value = text.strip().partition(":")
    if head.strip().lower() != label.lower():
        raise MotionError(f"{path}: line {n}: expected '{label}: ...' after MOTION")
    try:
        return cast(value.strip())
    except ValueError:
        raise MotionError(f"{path}: line {n}: {label}: {value.strip()[:40]!r} is not a "
                          f"{'whole ' if cast is int else ''}number") from None


def read_bvh(path: str | Path) -> Motion:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise MotionError(f"{path}: cannot read ({e.strerror or e})") from None
    lines = text.splitlines()
    p = _Parser(path)
    motion_at = None
    for line_no, raw in enumerate(lines, start=1):
        parts = raw.split()
        if not parts:
            continue
        if parts[0].upper() == "MOTION":
            motion_at = line_no
            break
        p.line(line_no, parts)
    joints = p.joints
    if not joints:
        raise MotionError(f"{path}: no HIERARCHY with joints (not a BVH file?)")
    if motion_at is None:
        raise MotionError(f"{path}: no MOTION section (truncated?)")
    if p.stack:
        raise MotionError(f"{path}: line {motion_at}: MOTION before the hierarchy's braces "
                          "are closed")
    if p.n_channels == 0:
        raise MotionError(f"{path}: no joint has CHANNELS: nothing moves")
    rest = [(n, ln) for n, ln in enumerate(lines[motion_at:], start=motion_at + 1)
            if ln.strip()]
    if len(rest) < 2:
        raise MotionError(f"{path}: line {motion_at + 1}: expected 'Frames: N' and "
                          "'Frame Time: s' after MOTION")
    count = _header_number(rest[0], "Frames", path, int)
    frame_time = _header_number(rest[1], "Frame Time", path, float)
    if count < 0:
        raise MotionError(f"{path}: line {rest[0][0]}: Frames: {count} is negative")
    if not (np.isfinite(frame_time) and MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME):
        raise MotionError(f"{path}: line {rest[1][0]}: Frame Time: {frame_time:g} s is not a "
                          f"frame time ({MIN_FRAME_TIME:g} to {MAX_FRAME_TIME:g} s)")
    data_lines = rest[2:]
    notes: list[str] = []
    if len(data_lines) != count:
        notes.append(f"'Frames: {count}' but {len(data_lines)} frame lines: read "
                     f"{len(data_lines)}" + (" (the file may be truncated)"
                                             if len(data_lines) < count else ""))
    if not data_lines:
        raise MotionError(f"{path}: no frames after 'Frame Time'")
    frames = np.empty((len(data_lines), p.n_channels))
    for k, (n, ln) in enumerate(data_lines):
        vals = ln.split()
        if len(vals) != p.n_channels:
            raise MotionError(f"{path}: line {n}: {len(vals)} values, the hierarchy has "
                              f"{p.n_channels} channels")
        try:
            frames[k] = [float(v) for v in vals]
        except ValueError:
            raise MotionError(f"{path}: line {n}: a value is not a number") from None
    if not np.all(np.isfinite(frames)):
        bad = int(np.argwhere(~np.isfinite(frames))[0][0])
        raise MotionError(f"{path}: line {data_lines[bad][0]}: NaN or infinite value")
    if np.abs(frames).max() > MAX_VALUE:
        bad = int(np.argwhere(np.abs(frames) > MAX_VALUE)[0][0])
        raise MotionError(f"{path}: line {data_lines[bad][0]}: a value beyond "
                          f"{MAX_VALUE:g} (not a motion)")
    m = Motion(str(path), joints, frame_time, frames, notes=notes)
    rot = np.array([c.lower().endswith("rotation") for j in joints for c in j.channels])
    if len(frames) > 5 and rot.any() and _tpose_first(frames[:, rot]):
        m.frames = frames[1:]
        m.tpose_frame = True
        m.notes.append("frame 0 is a T-pose: left out")
    if _root_offset_in_position(joints[0], m.frames):
        m.root_offset_in_position = True
        m.notes.append(f"the root's OFFSET and its position channels both hold its place "
                       f"({joints[0].name}): counted once")
    return m


def repeat(motion: Motion, times: int, horizontal: tuple[int, int] = (0, 2)) -> Motion:
    """The motion played ``times`` times back to back, the root's travel
    along the ``horizontal`` axes carried on (a character looping a clip)."""
    if times <= 1:
        return motion
    root = motion.joints[0]
    f = motion.frames
    delta = np.zeros(f.shape[1])
    for k, ch in enumerate(root.channels):
        if ch.lower().endswith("position") and "xyz".index(ch.lower()[0]) in horizontal:
            i = root.first_channel + k
            delta[i] = (f[-1, i] - f[0, i]) * len(f) / max(len(f) - 1, 1)
    frames = np.concatenate([f + n * delta for n in range(times)])
    return Motion(motion.source, motion.joints, motion.frame_time, frames, motion.tpose_frame,
                  motion.notes + [f"played {times} times back to back"],
                  motion.root_offset_in_position)
