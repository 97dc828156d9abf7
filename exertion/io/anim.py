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


MAX_FPS = 1000.0           # rows closer than a millisecond are no animation
MAX_TAKE_S = 24 * 3600.0   # a take of at most a day (a frame per row of it must fit in memory)


def curve_channels() -> set[str]:
    """The channel names a curves file may hold: exertion's channels and the
    variation's (blink, breath)."""
    from exertion.arkit import CHANNELS
    from exertion.channels import KNOWN_LABELS

    return set(KNOWN_LABELS) | set(CHANNELS) | {"swallow"}


def read_curve_file(path, not_channels=(), notes: list | None = None) \
        -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``exertion predict``'s curves.csv or curves.json: (time per frame,
    channel -> values); columns in ``not_channels`` (heart rate, rcn ...)
    and time_s/frame are not channels. Every number is checked: a channel
    value that is not in 0-1 (NaN included) or a time that is negative, not
    increasing, too close to the last or too late is refused, naming its
    column and row; a column that is no channel exertion knows is left out,
    with a line in ``notes``."""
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
    except RecursionError:
        raise InputError(f"{path}: not a curves file of exertion predict (nested too deeply)") \
            from None
    except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError, OverflowError,
            pd.errors.ParserError) as e:
        raise InputError(f"{path}: not a curves file of exertion predict ({str(e)[:80]})") \
            from None
    if "time_s" not in table.columns:
        raise InputError(f"{path}: no time_s column (is it exertion predict's output?)")
    row = 2 if path.suffix.lower() == ".csv" else 0      # CSV: the line; JSON: the index

    def where(i):
        return f"line {i + row}" if row else f"frame {i}"

    def shown(x):
        try:
            return f"{float(x):.10g}"
        except (TypeError, ValueError):
            return repr(str(x))[:40]
    t = pd.to_numeric(table["time_s"], errors="coerce").to_numpy(float)
    if len(t) == 0:
        raise InputError(f"{path}: no rows")
    bad = np.flatnonzero(~np.isfinite(t) | (t < 0) | (t > MAX_TAKE_S))
    if len(bad):
        i = int(bad[0])
        raise InputError(f"{path}: time_s, {where(i)}: {shown(table['time_s'].iloc[i])} is not a "
                         f"time from 0 to {MAX_TAKE_S:.0f} s")
    steps = np.diff(t)
    close = np.flatnonzero(steps < 1.0 / MAX_FPS)
    if len(close):
        i = int(close[0]) + 1
        what = "not after the one before" if steps[i - 1] <= 0 else \
            f"{steps[i - 1]:.3g} s after the one before (at most {MAX_FPS:g} rows a second)"
        raise InputError(f"{path}: time_s, {where(i)}: {shown(t[i])} is {what}")
    known = curve_channels()
    channels, unknown = {}, []
    for c in table.columns:
        if c in skip:
            continue
        if str(c) not in known:
            unknown.append(str(c))
            continue
        v = pd.to_numeric(table[c], errors="coerce").to_numpy(float)
        out = np.flatnonzero(~np.isfinite(v) | (v < 0) | (v > 1))
        if len(out):
            i = int(out[0])
            raise InputError(f"{path}: {c}, {where(i)}: {shown(table[c].iloc[i])} is not a weight "
                             f"from 0 to 1 ({len(out)} such value{'s' if len(out) != 1 else ''})")
        channels[str(c)] = v
    if unknown and notes is not None:
        notes.append(f"{path.name}: column{'s' if len(unknown) > 1 else ''} "
                     f"{', '.join(unknown[:6])}{' ...' if len(unknown) > 6 else ''} "
                     "left out: not a channel exertion knows")
    if not channels:
        raise InputError(f"{path}: no channel columns (known channels: "
                         f"{', '.join(sorted(known))})")
    return t, channels


def timecode(t: float) -> str:
    """The Live Link Face app's timecode, hours:minutes:seconds:frame.fraction,
    with the frame field in sixtieths of a second whatever the row rate (as the
    app's own recordings count it, 0-59): Unreal's importers (the current one
    infers 60 from a field above 30, older ones assume 60) and Maya's Live Link
    plug-in then place every row at its time, at 24, 25, 29.97, 30 or 60 fps."""
    ticks = int(round(t * 60_000))                 # thousandths of a sixtieth
    whole_s, sub = divmod(ticks, 60_000)
    frame, frac = divmod(sub, 1000)
    m, s = divmod(whole_s, 60)
    h, m = divmod(m, 60)
    return f"{h:02d}:{m:02d}:{s:02d}:{frame:02d}.{frac:03d}"


def write_livelink_csv(times: np.ndarray, channels: dict[str, np.ndarray], path) -> Path:
    """One row per frame time, its timecode that time (see timecode); ARKit
    shapes the channels drive, the rest 0."""
    rows = shape_array(channels)
    lines = ["Timecode,BlendShapeCount," + ",".join(ALL)]
    for t, row in zip(times, rows):
        lines.append(f"{timecode(float(t))},{len(ALL)}," +
                     ",".join(f"{v:.6g}" for v in row))
    atomic_write_text(path, "\n".join(lines) + "\n")
    return Path(path)


_TANGENT = {"LINEAR": "linear", "STEP": "step", "CUBICSPLINE": "auto"}


def write_maya_anim(keysets: dict[str, KeySet], path, fps: float,
                    node: str = "blendShape1") -> Path:
    """A Maya animImportExport file animating ``node``'s weights, one per
    KeySet name. Time 0 is frame 0, as in the FBX export (both land on the
    same frames in Maya). Each curve names its weight by its alias, as Maya's
    animExport names an aliased attribute: ``anim jawOpen jawOpen blendShape1``
    (attribute, leaf, node; a blend shape's target weights are aliased to the
    target names)."""
    unit = MAYA_UNITS.get(float(fps))
    if unit is None:
        rates = ", ".join(f"{k:g}" for k in sorted(MAYA_UNITS))
        raise InputError(f"--fps {fps:g}: Maya's .anim takes {rates} frames per second")
    starts = [ks.times[0] for ks in keysets.values()]
    ends = [ks.times[-1] for ks in keysets.values()]
    out = ["animVersion 1.1;", "mayaVersion 2024;", f"timeUnit {unit};", "linearUnit cm;",
           "angularUnit deg;", f"startTime {min(starts) * fps:.6g};",
           f"endTime {max(ends) * fps:.6g};"]
    for i, (name, ks) in enumerate(keysets.items()):
        values = ks.values[name]
        tangent = _TANGENT[ks.interpolation]
        out.append(f"anim {name} {name} {node} 0 0 {i};")
        out += ["animData {", "  input time;", "  output unitless;", "  weighted 0;",
                "  preInfinity constant;", "  postInfinity constant;", "  keys {"]
        for t, v in zip(ks.times, values):
            out.append(f"    {t * fps:.6g} {v:.6g} {tangent} {tangent} 1 1 0;")
        out += ["  }", "}"]
    atomic_write_text(path, "\n".join(out) + "\n")
    return Path(path)
