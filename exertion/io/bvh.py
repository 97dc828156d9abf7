"""BVH motion capture files, read by the project's own parser.

(bvhio was considered; it builds per-joint Python objects per frame, which
is slow for 10-minute takes, and its errors do not name the line; this
reader keeps every frame in one numpy array.)

Handles any channel order, CRLF files, End Sites, and a leading T-pose
frame (a first frame with all joint rotations at zero, as CMU files have),
which is detected and reported. Bad input -> ``MotionError`` naming the
file and the line.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exertion.errors import InputError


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


def read_bvh(path: str | Path) -> Motion:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise MotionError(f"{path}: cannot read ({e.strerror})") from None
    lines = text.splitlines()
    tokens: list[tuple[int, str]] = []
    i = 0
    joints: list[Joint] = []
    stack: list[int] = []
    n_channels = 0
    pending: Joint | None = None
    in_end = False
    line_no = 0
    motion_at = None
    for line_no, raw in enumerate(lines, start=1):
        parts = raw.split()
        if not parts:
            continue
        key = parts[0].upper()
        if key == "HIERARCHY":
            continue
        if key == "MOTION":
            motion_at = line_no
            break
        if key in ("ROOT", "JOINT"):
            if len(parts) < 2:
                raise MotionError(f"{path}: line {line_no}: {parts[0]} without a name")
            parent = stack[-1] if stack else -1
            pending = Joint(parts[1], parent, np.zeros(3), [])
            joints.append(pending)
        elif key == "END":
            in_end = True
        elif key == "{":
            if in_end:
                stack.append(-2)
            else:
                stack.append(len(joints) - 1)
        elif key == "}":
            if not stack:
                raise MotionError(f"{path}: line {line_no}: '}}' without its '{{'")
            top = stack.pop()
            if top == -2:
                in_end = False
        elif key == "OFFSET":
            try:
                off = np.array([float(x) for x in parts[1:4]])
            except ValueError:
                raise MotionError(f"{path}: line {line_no}: OFFSET needs three numbers, got "
                                  f"{' '.join(parts[1:])!r}") from None
            if len(off) != 3:
                raise MotionError(f"{path}: line {line_no}: OFFSET needs three numbers")
            if in_end:
                joints[stack[-2] if stack[-1] == -2 else stack[-1]].end_site = off
            else:
                joints[-1].offset = off
        elif key == "CHANNELS":
            try:
                n = int(parts[1])
            except (IndexError, ValueError):
                raise MotionError(f"{path}: line {line_no}: CHANNELS needs a count") from None
            names = parts[2:2 + n]
            if len(names) != n:
                raise MotionError(f"{path}: line {line_no}: CHANNELS says {n}, lists "
                                  f"{len(names)}")
            joints[-1].channels = names
            joints[-1].first_channel = n_channels
            n_channels += n
        else:
            raise MotionError(f"{path}: line {line_no}: unexpected {parts[0]!r} in HIERARCHY")
    if not joints:
        raise MotionError(f"{path}: no HIERARCHY with joints (not a BVH file?)")
    if motion_at is None:
        raise MotionError(f"{path}: no MOTION section (truncated?)")
    rest = [(n, l) for n, l in enumerate(lines[motion_at:], start=motion_at + 1) if l.strip()]
    try:
        frames_line, time_line = rest[0], rest[1]
        if not (frames_line[1].strip().lower().startswith("frames:")
                and time_line[1].strip().lower().startswith("frame time:")):
            raise ValueError
        count = int(frames_line[1].split(":")[1])
        frame_time = float(time_line[1].split(":")[1])
    except (IndexError, ValueError):
        raise MotionError(f"{path}: line {motion_at + 1}: expected 'Frames: N' and "
                          "'Frame Time: s'") from None
    if frame_time <= 0:
        raise MotionError(f"{path}: line {time_line[0]}: frame time must be positive")
    data_lines = rest[2:]
    if len(data_lines) < count:
        raise MotionError(f"{path}: truncated: 'Frames: {count}' but {len(data_lines)} frame "
                          f"lines (the last at line {data_lines[-1][0] if data_lines else '-'})")
    frames = np.empty((count, n_channels))
    for k, (n, l) in enumerate(data_lines[:count]):
        vals = l.split()
        if len(vals) != n_channels:
            raise MotionError(f"{path}: line {n}: {len(vals)} values, the hierarchy has "
                              f"{n_channels} channels")
        try:
            frames[k] = [float(v) for v in vals]
        except ValueError:
            raise MotionError(f"{path}: line {n}: a value is not a number") from None
    if not np.all(np.isfinite(frames)):
        bad = int(np.argwhere(~np.isfinite(frames))[0][0])
        raise MotionError(f"{path}: line {data_lines[bad][0]}: NaN or infinite value")
    m = Motion(str(path), joints, frame_time, frames)
    rot = np.array([c.lower().endswith("rotation") for j in joints for c in j.channels])
    if count > 5 and _tpose_first(frames[:, rot]):
        m.frames = frames[1:]
        m.tpose_frame = True
        m.notes.append("frame 0 is a T-pose: left out")
    return m


def repeat(motion: Motion, times: int) -> Motion:
    """The motion played ``times`` times back to back, the root's
    horizontal travel carried on (a character looping a clip)."""
    if times <= 1:
        return motion
    root = motion.joints[0]
    f = motion.frames
    delta = np.zeros(f.shape[1])
    for k, ch in enumerate(root.channels):
        if ch.lower() in ("xposition", "zposition"):
            i = root.first_channel + k
            step = (f[-1, i] - f[0, i]) * len(f) / max(len(f) - 1, 1)
            delta[i] = step
    frames = np.concatenate([f + n * delta for n in range(times)])
    return Motion(motion.source, motion.joints, motion.frame_time, frames, motion.tpose_frame,
                  motion.notes + [f"played {times} times back to back"])
