"""Animation files animators' tools read, and predict's curves read back.

- Live Link Face CSV: the app's recording format (``Timecode,BlendShapeCount,``
  then ARKit's 61 names in order), one row per frame; Unreal imports it.
- Maya ``.anim`` (animImportExport, text): one ``anim`` block per
  blendShape weight, keys with their tangent type.
Facts: ``../shared/spec/live.md``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from exertion.arkit import ALL, shape_array
from exertion.errors import InputError
from exertion.io.atomic import atomic_write_text
from exertion.keyframes import KeySet

MAYA_UNITS = {24.0: "film", 25.0: "pal", 30.0: "ntsc", 48.0: "show", 50.0: "palf",
              60.0: "ntscf", 15.0: "game"}


def read_curve_file(path, not_channels=()) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``exertion predict``'s curves.csv or curves.json: (time per frame,
    channel -> values); columns in ``not_channels`` (heart rate, rcn ...)
    and time_s/frame are not channels."""
    import pandas as pd

    path = Path(path)
    skip = {"time_s", "frame", *not_channels}
    try:
        if path.suffix.lower() == ".json":
            doc = json.loads(path.read_text(encoding="utf-8"))
            frames = doc["frames"] if isinstance(doc, dict) else None
            if not isinstance(frames, dict):
                raise ValueError("no 'frames' table")
            table = pd.DataFrame({k: np.asarray(v, float) for k, v in frames.items()})
        else:
            table = pd.read_csv(path)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError,
            pd.errors.ParserError) as e:
        raise InputError(f"{path}: not a curves file of exertion predict ({str(e)[:80]})") \
            from None
    if "time_s" not in table.columns:
        raise InputError(f"{path}: no time_s column (is it exertion predict's output?)")
    t = pd.to_numeric(table["time_s"], errors="coerce").to_numpy(float)
    channels = {}
    for c in table.columns:
        if c in skip:
            continue
        v = pd.to_numeric(table[c], errors="coerce").to_numpy(float)
        if np.all(np.isfinite(v)) and len(v) and v.min() >= 0 and v.max() <= 1:
            channels[str(c)] = v
    if len(t) == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError(f"{path}: time_s is not a strictly increasing list of numbers")
    if not channels:
        raise InputError(f"{path}: no channel columns (values from 0 to 1)")
    return t, channels


def timecode(t: float, fps: float) -> str:
    """The Live Link Face app's timecode: hours:minutes:seconds:frame.fraction."""
    frames_total = t * fps
    whole = int(np.floor(frames_total + 1e-9))
    frac = frames_total - whole
    per_s = int(round(fps))
    s, f = divmod(whole, per_s)
    h, s = divmod(s, 3600)
    m, s = divmod(s, 60)
    return f"{h:02d}:{m:02d}:{s:02d}:{f:02d}.{int(round(frac * 1000)) % 1000:03d}"


def write_livelink_csv(times: np.ndarray, channels: dict[str, np.ndarray], path,
                       fps: float) -> Path:
    """One row per frame time; ARKit shapes the channels drive, the rest 0."""
    rows = shape_array(channels)
    lines = ["Timecode,BlendShapeCount," + ",".join(ALL)]
    for t, row in zip(times, rows):
        lines.append(f"{timecode(float(t), fps)},{len(ALL)}," +
                     ",".join(f"{v:.6g}" for v in row))
    atomic_write_text(path, "\n".join(lines) + "\n")
    return Path(path)


_TANGENT = {"LINEAR": "linear", "STEP": "step", "CUBICSPLINE": "auto"}


def write_maya_anim(keysets: dict[str, KeySet], path, fps: float,
                    node: str = "blendShape1") -> Path:
    """A Maya animImportExport file animating ``node``'s weights, one per
    KeySet name (frames counted from 1 at time 0)."""
    unit = MAYA_UNITS.get(float(fps))
    if unit is None:
        rates = ", ".join(f"{k:g}" for k in sorted(MAYA_UNITS))
        raise InputError(f"--fps {fps:g}: Maya's .anim takes {rates} frames per second")
    starts = [ks.times[0] for ks in keysets.values()]
    ends = [ks.times[-1] for ks in keysets.values()]
    out = ["animVersion 1.1;", "mayaVersion 2024;", f"timeUnit {unit};", "linearUnit cm;",
           "angularUnit deg;", f"startTime {1 + min(starts) * fps:.6g};",
           f"endTime {1 + max(ends) * fps:.6g};"]
    for i, (name, ks) in enumerate(keysets.items()):
        values = ks.values[name]
        tangent = _TANGENT[ks.interpolation]
        out.append(f"anim {node}.{name} {name} {node} 0 0 {i};")
        out += ["animData {", "  input time;", "  output unitless;", "  weighted 0;",
                "  preInfinity constant;", "  postInfinity constant;", "  keys {"]
        for t, v in zip(ks.times, values):
            out.append(f"    {1 + t * fps:.6g} {v:.6g} {tangent} {tangent} 1 1 0;")
        out += ["  }", "}"]
    atomic_write_text(path, "\n".join(out) + "\n")
    return Path(path)
