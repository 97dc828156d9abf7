"""Live motion in: the skeleton a VMC performer streams, as a Motion.

A VMC performer (a body-tracking app: VSeeFace, Webcam Motion Capture,
XR Animator, a Kinect bridge) sends per frame ``/VMC/Ext/Root/Pos ,sfffffff``
(name, position, rotation quaternion x y z w) and ``/VMC/Ext/Bone/Pos`` per
bone of Unity's humanoid (local to its parent), then ``/VMC/Ext/OK`` or
``/VMC/Ext/T``. The bones become joints of a BVH-like Motion (their local
positions the offsets, their rotations ZXY Euler channels), so the same
skeleton mapping and biomechanics read it as they read a file. Unity's
axes are left-handed; energies do not care (a mirror keeps every height,
speed and spin).
"""

from __future__ import annotations

import socket
import time

import numpy as np

from exertion.io import osc
from exertion.io.bvh import Joint, Motion

# Unity's HumanBodyBones: bone -> parent (the body; fingers are left out)
UNITY_PARENT = {
    "Hips": None, "Spine": "Hips", "Chest": "Spine", "UpperChest": "Chest",
    "Neck": "UpperChest", "Head": "Neck",
    "LeftShoulder": "UpperChest", "LeftUpperArm": "LeftShoulder",
    "LeftLowerArm": "LeftUpperArm", "LeftHand": "LeftLowerArm",
    "RightShoulder": "UpperChest", "RightUpperArm": "RightShoulder",
    "RightLowerArm": "RightUpperArm", "RightHand": "RightLowerArm",
    "LeftUpperLeg": "Hips", "LeftLowerLeg": "LeftUpperLeg", "LeftFoot": "LeftLowerLeg",
    "LeftToes": "LeftFoot", "RightUpperLeg": "Hips", "RightLowerLeg": "RightUpperLeg",
    "RightFoot": "RightLowerLeg", "RightToes": "RightFoot",
}
# where a leaf's End Site sits, in its own frame (m): the skeleton mapping
# wants the head's top, the hands' and the feet's ends
END_SITES = {"Head": (0.0, 0.20, 0.0), "LeftHand": (0.08, 0.0, 0.0),
             "RightHand": (-0.08, 0.0, 0.0), "LeftToes": (0.0, 0.0, 0.05),
             "RightToes": (0.0, 0.0, 0.05), "LeftFoot": (0.0, -0.05, 0.12),
             "RightFoot": (0.0, -0.05, 0.12)}


class Pose:
    """One frame: root position, and each bone's local position and rotation."""

    def __init__(self):
        self.root = np.zeros(3)
        self.root_q = np.array([0.0, 0.0, 0.0, 1.0])
        self.bones: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.time: float | None = None


MAX_POSITION_M = 1000.0     # a bone or root farther than this from the origin is no body


def _pose_values(args):
    """(position, unit quaternion) of a Bone/Root message, or None when its
    numbers are not a pose: not finite, too far, or a quaternion of zero
    length."""
    try:
        p = np.array(args[1:4], float)
        q = np.array(args[4:8], float)
    except (TypeError, ValueError):
        return None
    if p.shape != (3,) or q.shape != (4,) or not (np.all(np.isfinite(p)) and
                                                   np.all(np.isfinite(q))):
        return None
    n = float(np.linalg.norm(q))
    if not (1e-6 < n < 1e6) or np.any(np.abs(p) > MAX_POSITION_M):
        return None
    return p, q / n


class VmcReceiver:
    """Poses from a performer's datagrams; a pose ends at /VMC/Ext/OK or
    /VMC/Ext/T (or at the end of a bundle holding bones)."""

    def __init__(self, host: str, port: int, clock=time.perf_counter):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # room for a few seconds of poses (a 55-bone pose is about 2 KB), so a
        # pause of the receiving loop delays faces rather than losing poses;
        # the system may grant less
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.clock = clock
        self._pose = Pose()
        self.dropped = 0            # malformed packets, dropped
        self.bad_values = 0         # messages whose numbers are no pose (NaN, zero quaternion)

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def poll(self) -> list[Pose]:
        done = []
        while True:
            try:
                data, _ = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError, OSError):
                return done
            bones = False
            try:
                msgs = osc.messages(data)
            except osc.OscError:
                self.dropped += 1            # malformed: dropped, counted, never fatal
                continue
            for a, args in msgs:
                if a in ("/VMC/Ext/Bone/Pos", "/VMC/Ext/Root/Pos") and len(args) >= 8:
                    got = _pose_values(args)
                    if got is None or not isinstance(args[0], str):
                        self.bad_values += 1
                        continue
                    p, q = got
                    if a == "/VMC/Ext/Root/Pos":
                        self._pose.root, self._pose.root_q = p, q
                    elif args[0] in UNITY_PARENT:
                        self._pose.bones[args[0]] = (p, q)
                        bones = True
                elif a == "/VMC/Ext/T" and args and isinstance(args[0], (int, float)) \
                        and not isinstance(args[0], bool):
                    t = float(args[0])
                    if np.isfinite(t) and abs(t) < 1e9:
                        self._pose.time = t
                    else:
                        self.bad_values += 1
                elif a == "/VMC/Ext/OK" and bones:
                    bones = False
                    done.append(self._finish())
            if bones:
                done.append(self._finish())

    def _finish(self) -> Pose:
        pose = self._pose
        if pose.time is None:
            pose.time = self.clock()
        nxt = Pose()
        nxt.root, nxt.root_q, nxt.bones = pose.root, pose.root_q, dict(pose.bones)
        self._pose = nxt
        return pose

    def close(self):
        self.sock.close()


def poses_to_motion(poses: list[Pose], frame_time: float, source: str = "vmc") -> Motion:
    """The poses as a Motion: bones present in the first pose (and their
    ancestors' chain), offsets from the first pose, rotations as ZXY Euler
    channels (degrees), the root's position as its position channels."""
    from scipy.spatial.transform import Rotation

    have = set(poses[0].bones)
    names = [b for b in UNITY_PARENT if b in have and
             (UNITY_PARENT[b] is None or UNITY_PARENT[b] in have or b == "Hips")]
    # a bone whose parent is missing hangs from its nearest present ancestor
    index = {}
    joints = []
    col = 0
    for b in names:
        parent = UNITY_PARENT[b]
        while parent is not None and parent not in index:
            parent = UNITY_PARENT[parent]
        offset = poses[0].bones[b][0] if parent is not None else np.zeros(3)
        chans = (["Xposition", "Yposition", "Zposition"] if parent is None else []) + \
            ["Zrotation", "Xrotation", "Yrotation"]
        end = END_SITES.get(b) if not any(UNITY_PARENT.get(c) == b and c in have
                                          for c in UNITY_PARENT) else None
        joints.append(Joint(b, index[parent] if parent is not None else -1,
                            np.asarray(offset, float), chans,
                            np.asarray(end, float) if end is not None else None, col))
        index[b] = len(joints) - 1
        col += len(chans)
    frames = np.zeros((len(poses), col))
    for j in joints:
        qs = np.array([p.bones.get(j.name, (None, np.array([0, 0, 0, 1.0])))[1]
                       for p in poses])
        if j.parent < 0:
            # the root: the performer's root transform, then the hips' own
            root = Rotation.from_quat(np.array([p.root_q for p in poses]))
            hips = Rotation.from_quat(qs)
            rot = root * hips
            first = poses[0].bones[j.name][0]
            pos = np.array([p.root for p in poses]) + root.apply(
                np.array([p.bones.get(j.name, (first, None))[0] for p in poses]))
            frames[:, j.first_channel:j.first_channel + 3] = pos
            frames[:, j.first_channel + 3:j.first_channel + 6] = rot.as_euler("ZXY", True)
        else:
            frames[:, j.first_channel:j.first_channel + 3] = \
                Rotation.from_quat(qs).as_euler("ZXY", degrees=True)
    return Motion(source, joints, frame_time, frames)
