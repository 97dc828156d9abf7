"""ARKit's blend-shape names, and what exertion's channels are in them.

The order is ARKit's, as Unreal's Live Link Face packets and the Live Link
Face app's CSV files carry it (``../shared/spec/live.md``): 52 shapes, then
head and eye angles (61 values in all). "PerfectSync" VRM avatars and VMC
receivers take the same names.
"""

from __future__ import annotations

import numpy as np

SHAPES = (
    "EyeBlinkLeft", "EyeLookDownLeft", "EyeLookInLeft", "EyeLookOutLeft", "EyeLookUpLeft",
    "EyeSquintLeft", "EyeWideLeft", "EyeBlinkRight", "EyeLookDownRight", "EyeLookInRight",
    "EyeLookOutRight", "EyeLookUpRight", "EyeSquintRight", "EyeWideRight", "JawForward",
    "JawRight", "JawLeft", "JawOpen", "MouthClose", "MouthFunnel", "MouthPucker", "MouthRight",
    "MouthLeft", "MouthSmileLeft", "MouthSmileRight", "MouthFrownLeft", "MouthFrownRight",
    "MouthDimpleLeft", "MouthDimpleRight", "MouthStretchLeft", "MouthStretchRight",
    "MouthRollLower", "MouthRollUpper", "MouthShrugLower", "MouthShrugUpper", "MouthPressLeft",
    "MouthPressRight", "MouthLowerDownLeft", "MouthLowerDownRight", "MouthUpperUpLeft",
    "MouthUpperUpRight", "BrowDownLeft", "BrowDownRight", "BrowInnerUp", "BrowOuterUpLeft",
    "BrowOuterUpRight", "CheekPuff", "CheekSquintLeft", "CheekSquintRight", "NoseSneerLeft",
    "NoseSneerRight", "TongueOut")
ANGLES = ("HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
          "RightEyeYaw", "RightEyePitch", "RightEyeRoll")
ALL = SHAPES + ANGLES              # 61: what a Live Link Face packet and CSV row hold

# channel -> [(ARKit shape, weight)]: the default channels in ARKit terms
CHANNELS = {
    "mouth_open": [("JawOpen", 1.0)],
    "mouth_stretch": [("MouthStretchLeft", 1.0), ("MouthStretchRight", 1.0)],
    "eye_squint": [("EyeSquintLeft", 1.0), ("EyeSquintRight", 1.0),
                   ("CheekSquintLeft", 0.5), ("CheekSquintRight", 0.5)],
    "brows": [("BrowDownLeft", 1.0), ("BrowDownRight", 1.0)],
    # added by natural variation (trainer/variation.py)
    "blink": [("EyeBlinkLeft", 1.0), ("EyeBlinkRight", 1.0)],
    "mouth_expiration": [("MouthFunnel", 0.6), ("JawOpen", 0.25)],
}


def shape_weights(values: dict) -> dict:
    """ARKit shape -> weight (0-1) for channel values (numbers, or arrays
    per frame); channels ARKit has no shape for are left out."""
    out: dict = {}
    for channel, value in values.items():
        for shape, w in CHANNELS.get(channel, ()):
            out[shape] = out.get(shape, 0.0) + w * np.asarray(value, dtype=float)
    return {k: np.minimum(v, 1.0) if np.ndim(v) else float(min(v, 1.0))
            for k, v in out.items()}


def shape_array(values: dict) -> np.ndarray:
    """shape_weights in ALL's order: (..., 61) for channel values that are
    numbers (one row) or arrays (a row per frame or character); 0 where no
    channel drives a shape."""
    shapes = shape_weights(values)
    lead = np.broadcast_shapes(*(np.shape(v) for v in values.values())) if values else ()
    out = np.zeros(lead + (len(ALL),))
    for name, v in shapes.items():
        out[..., ALL.index(name)] = v
    return out
