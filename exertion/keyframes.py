"""Keyed channel curves as animation files store them: shared key times,
one interpolation, and tangents where it is cubic.

A file's curve (a morph target, an ARKit shape) is a weighted sum of
channels. Summing curves keyed at different times keeps them exact when
the keys are the union of theirs: linear stays linear between them, a step
stays a step, and a monotone cubic (PCHIP) is a cubic Hermite whose value
and slope are known anywhere, so glTF's CUBICSPLINE reproduces it. Only a
step curve mixed with smooth ones has no exact common form; it is sampled
on every frame instead (exact at frames, linear between).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exertion.interpolation import Interpolation, pchip_slopes, sample


@dataclass
class KeySet:
    times: np.ndarray                      # (k,) seconds, increasing
    values: dict[str, np.ndarray]          # name -> (k,)
    interpolation: str                     # "LINEAR", "STEP" or "CUBICSPLINE" (glTF's words)
    in_tangents: dict[str, np.ndarray] | None = None    # d/dt arriving at each key
    out_tangents: dict[str, np.ndarray] | None = None   # d/dt leaving each key
    note: str = ""


def frame_times(lo: float, hi: float, fps: float, end: bool = True) -> np.ndarray:
    """Every frame from lo to hi at fps (and hi itself with ``end``)."""
    n = int(np.floor((hi - lo) * fps + 1e-9)) + 1
    times = lo + np.arange(n) / fps
    return np.unique(np.concatenate([times, [hi]])) if end else times


def _slopes(track, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) derivatives of a track's curve at times t (0 where the
    end values hold)."""
    x = np.asarray(track.times, float)
    y = np.asarray(track.values, float)
    left = np.zeros(len(t))
    right = np.zeros(len(t))
    if len(x) < 2:
        return left, right
    h = np.diff(x)
    m = np.diff(y) / h
    # the segment each time leaves into (right) and arrives from (left)
    seg_r = np.searchsorted(x, t, side="right") - 1
    seg_l = np.searchsorted(x, t, side="left") - 1
    ok_r = (seg_r >= 0) & (seg_r < len(h))
    ok_l = (seg_l >= 0) & (seg_l < len(h))
    if Interpolation(track.interpolation) is Interpolation.LINEAR:
        right[ok_r] = m[seg_r[ok_r]]
        left[ok_l] = m[seg_l[ok_l]]
        return left, right
    d = pchip_slopes(x, y)
    c2 = (3 * m - 2 * d[:-1] - d[1:]) / h
    c3 = (d[:-1] + d[1:] - 2 * m) / (h * h)

    def deriv(seg, ok):
        out = np.zeros(len(t))
        i = seg[ok]
        dx = t[ok] - x[i]
        out[ok] = d[i] + 2 * c2[i] * dx + 3 * c3[i] * dx * dx
        return out
    return deriv(seg_l, ok_l), deriv(seg_r, ok_r)


def combine(tracks: dict, weights: dict[str, list[tuple[str, float]]],
            fps: float = 30.0) -> KeySet:
    """Keys of each named sum of channels (``weights``: name -> [(channel,
    weight)]) from the channels' Tracks, in the one form that keeps them all
    exact."""
    used = {c for entries in weights.values() for c, _ in entries
            if c in tracks and len(tracks[c].times)}
    modes = {Interpolation(tracks[c].interpolation) for c in used}
    keyed = [np.asarray(tracks[c].times, float) for c in used]
    times = np.unique(np.concatenate(keyed)) if keyed else np.zeros(1)
    note = ""
    if Interpolation.STEP in modes and len(modes) > 1:
        times = frame_times(times[0], times[-1], fps)
        kind = "LINEAR"
        note = "step and smooth channels together: sampled on every frame"
    elif modes == {Interpolation.STEP}:
        kind = "STEP"
    elif Interpolation.MONOTONE in modes:
        kind = "CUBICSPLINE"
    else:
        kind = "LINEAR"

    def value(c):
        tr = tracks[c]
        return sample(np.asarray(tr.times, float), np.asarray(tr.values, float), times,
                      tr.interpolation, empty=0.0)
    values, ins, outs = {}, {}, {}
    for name, entries in weights.items():
        v = np.zeros(len(times))
        a = np.zeros(len(times))
        b = np.zeros(len(times))
        for c, w in entries:
            if c not in used:
                continue
            v += w * value(c)
            if kind == "CUBICSPLINE":
                left, right = _slopes(tracks[c], times)
                a += w * left
                b += w * right
        values[name] = v
        ins[name], outs[name] = a, b
    if kind != "CUBICSPLINE":
        ins = outs = None
    return KeySet(times, values, kind, ins, outs, note)


def hermite(ks: KeySet, name: str, t) -> np.ndarray:
    """A KeySet's curve at times t, as a glTF player evaluates it (to check
    files against the curves they came from)."""
    t = np.asarray(t, float)
    x, v = ks.times, ks.values[name]
    if len(x) == 1:
        return np.full(t.shape, v[0])
    if ks.interpolation == "LINEAR":
        return np.interp(t, x, v)
    tc = np.clip(t, x[0], x[-1])
    i = np.clip(np.searchsorted(x, tc, side="right") - 1, 0, len(x) - 2)
    if ks.interpolation == "STEP":
        return np.where(tc >= x[-1], v[-1], v[i])
    h = x[i + 1] - x[i]
    s = (tc - x[i]) / h
    a, b = ks.in_tangents[name], ks.out_tangents[name]
    out = ((2 * s ** 3 - 3 * s ** 2 + 1) * v[i] + (s ** 3 - 2 * s ** 2 + s) * h * b[i] +
           (-2 * s ** 3 + 3 * s ** 2) * v[i + 1] + (s ** 3 - s ** 2) * h * a[i + 1])
    return np.where(tc >= x[-1], v[-1], out)


def every_frame(ks: KeySet, fps: float) -> KeySet:
    """The same curves keyed on every frame (LINEAR): exact at frames in a
    client that ignores cubic tangents (Blender's glTF importer gives
    CUBICSPLINE weights automatic handles), and what FBX bakes anyway."""
    times = frame_times(ks.times[0], ks.times[-1], fps)
    return KeySet(times, {k: hermite(ks, k, times) for k in ks.values}, "LINEAR",
                  note=ks.note)
