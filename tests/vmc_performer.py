"""A VMC performer for the tests: Unity humanoid bones in a T-pose-like
rest, walking in place (legs and arms swinging, hips bobbing) with a
``vigour`` from 0 (standing still) to 1."""

import numpy as np
from scipy.spatial.transform import Rotation

REST = {  # bone: (parent, local position in m)
    "Hips": (None, (0, 0.95, 0)), "Spine": ("Hips", (0, 0.1, 0)),
    "Chest": ("Spine", (0, 0.15, 0)), "UpperChest": ("Chest", (0, 0.15, 0)),
    "Neck": ("UpperChest", (0, 0.12, 0)), "Head": ("Neck", (0, 0.1, 0)),
    "LeftShoulder": ("UpperChest", (0.05, 0.08, 0)), "LeftUpperArm": ("LeftShoulder", (0.12, 0, 0)),
    "LeftLowerArm": ("LeftUpperArm", (0.28, 0, 0)), "LeftHand": ("LeftLowerArm", (0.26, 0, 0)),
    "RightShoulder": ("UpperChest", (-0.05, 0.08, 0)),
    "RightUpperArm": ("RightShoulder", (-0.12, 0, 0)),
    "RightLowerArm": ("RightUpperArm", (-0.28, 0, 0)), "RightHand": ("RightLowerArm", (-0.26, 0, 0)),
    "LeftUpperLeg": ("Hips", (0.09, -0.05, 0)), "LeftLowerLeg": ("LeftUpperLeg", (0, -0.42, 0)),
    "LeftFoot": ("LeftLowerLeg", (0, -0.42, 0)), "LeftToes": ("LeftFoot", (0, -0.05, 0.13)),
    "RightUpperLeg": ("Hips", (-0.09, -0.05, 0)), "RightLowerLeg": ("RightUpperLeg", (0, -0.42, 0)),
    "RightFoot": ("RightLowerLeg", (0, -0.42, 0)), "RightToes": ("RightFoot", (0, -0.05, 0.13)),
}


def pose(t: float, vigour: float):
    """{bone: (local position, quaternion x y z w)} at time t."""
    ph = 2 * np.pi * 1.6 * t
    swing = np.radians(45) * vigour
    rots = {
        "LeftUpperLeg": ("x", -swing * np.sin(ph)), "RightUpperLeg": ("x", swing * np.sin(ph)),
        "LeftLowerLeg": ("x", swing * max(np.sin(ph), 0)),
        "RightLowerLeg": ("x", swing * max(-np.sin(ph), 0)),
        "LeftUpperArm": ("x", swing * np.sin(ph)), "RightUpperArm": ("x", -swing * np.sin(ph)),
        "LeftLowerArm": ("y", -0.5 * swing), "RightLowerArm": ("y", 0.5 * swing),
        "Spine": ("y", 0.2 * swing * np.sin(ph)),
    }
    out = {}
    for bone, (_, p) in REST.items():
        p = np.array(p, float)
        if bone == "Hips":
            p = p + [0, 0.05 * vigour * abs(np.sin(ph)), 0]
        axis, ang = rots.get(bone, ("x", 0.0))
        q = Rotation.from_euler(axis, ang).as_quat()
        out[bone] = (p, q)
    return out


def bundles(t: float, vigour: float) -> bytes:
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    b = OscBundleBuilder(IMMEDIATELY)
    m = OscMessageBuilder("/VMC/Ext/Root/Pos")
    for a in ["root", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]:
        m.add_arg(a) if isinstance(a, str) else m.add_arg(float(a), "f")
    b.add_content(m.build())
    for bone, (p, q) in pose(t, vigour).items():
        m = OscMessageBuilder("/VMC/Ext/Bone/Pos")
        m.add_arg(bone)
        for v in (*p, *q):
            m.add_arg(float(v), "f")
        b.add_content(m.build())
    m = OscMessageBuilder("/VMC/Ext/T")
    m.add_arg(float(t), "f")
    b.add_content(m.build())
    m = OscMessageBuilder("/VMC/Ext/OK")
    m.add_arg(1)
    b.add_content(m.build())
    return b.build().dgram
