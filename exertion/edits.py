"""Edits on an Annotation, as reversible changes.

Every edit is computed against the current state into a list of
``Change`` values: a ``KeyChange`` (keys removed, keys added, one channel)
or an ``InterpolationChange``. A change is plain data: it applies, inverts
exactly, and serialises to JSON, which is what the undo stack and the
write-ahead journal store.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exertion.annotation import Annotation
from exertion.interpolation import Interpolation
from exertion.thinning import thin_mask


def _empty() -> np.ndarray:
    return np.zeros(0)


@dataclass(frozen=True)
class KeyChange:
    channel: str
    removed_t: np.ndarray = field(default_factory=_empty)
    removed_v: np.ndarray = field(default_factory=_empty)
    added_t: np.ndarray = field(default_factory=_empty)
    added_v: np.ndarray = field(default_factory=_empty)

    def apply(self, annotation: Annotation) -> None:
        track = annotation.track(self.channel)
        track._remove(self.removed_t)
        track._insert(self.added_t, self.added_v)

    def inverse(self) -> "KeyChange":
        return KeyChange(self.channel, self.added_t, self.added_v, self.removed_t, self.removed_v)

    @property
    def empty(self) -> bool:
        return len(self.removed_t) == 0 and len(self.added_t) == 0

    def to_json(self) -> dict:
        return {"kind": "keys", "channel": self.channel,
                "removed": [self.removed_t.tolist(), self.removed_v.tolist()],
                "added": [self.added_t.tolist(), self.added_v.tolist()]}


@dataclass(frozen=True)
class InterpolationChange:
    channel: str
    before: Interpolation
    after: Interpolation

    def apply(self, annotation: Annotation) -> None:
        annotation.track(self.channel).interpolation = self.after

    def inverse(self) -> "InterpolationChange":
        return InterpolationChange(self.channel, self.after, self.before)

    @property
    def empty(self) -> bool:
        return self.before == self.after

    def to_json(self) -> dict:
        return {"kind": "interpolation", "channel": self.channel,
                "before": self.before.value, "after": self.after.value}


Change = KeyChange | InterpolationChange


def change_from_json(data: dict) -> Change:
    kind = data["kind"]
    if kind == "keys":
        (rt, rv), (at, av) = data["removed"], data["added"]
        return KeyChange(data["channel"], _arr(rt), _arr(rv), _arr(at), _arr(av))
    if kind == "interpolation":
        return InterpolationChange(data["channel"], Interpolation(data["before"]),
                                   Interpolation(data["after"]))
    raise ValueError(f"unknown change kind {kind!r}")


def _arr(x) -> np.ndarray:
    return np.asarray(x, dtype=np.float64).reshape(-1)


def check_changes(annotation: Annotation, changes: list[Change]) -> str | None:
    """Why ``changes`` cannot apply to the annotation as it is now (None when
    they can): an unknown channel, a time or value that is not finite, a key
    before 0 s or outside the channel's range, a removed key that is not
    there, an added key where one already is. Replayed journals use it so a
    bad entry is skipped, never applied half-way."""
    ids = {c.id for c in annotation.channels}
    scratch: dict = {}
    for c in changes:
        if c.channel not in ids:
            return f"unknown channel {c.channel!r}"
        if isinstance(c, InterpolationChange):
            continue
        if len(c.removed_t) != len(c.removed_v) or len(c.added_t) != len(c.added_v):
            return "key times and values differ in number"
        if not all(np.all(np.isfinite(a)) for a in (c.removed_t, c.removed_v, c.added_t,
                                                     c.added_v)):
            return "a key time or value is not a finite number"
        ch = annotation.channel(c.channel)
        if len(c.added_t) and c.added_t.min() < 0:
            return f"a key at {c.added_t.min():.3f} s, before the video's start"
        if len(c.added_v) and (c.added_v.min() < ch.minimum - 1e-9
                               or c.added_v.max() > ch.maximum + 1e-9):
            return f"a {c.channel} value outside {ch.minimum:g}-{ch.maximum:g}"
        track = scratch.get(c.channel)
        if track is None:
            track = scratch[c.channel] = annotation.track(c.channel).copy()
        try:
            track._remove(c.removed_t)
            track._insert(c.added_t, c.added_v)
        except KeyError as e:
            return f"{c.channel}: {str(e).strip(chr(39))}"
    return None


# -- edits: each returns the changes that perform it ----------------------

def write_keys(annotation: Annotation, channel: str, times, values,
               replace_span: bool = False) -> list[Change]:
    """Set (or replace) keys at the given times.

    With ``replace_span`` every existing key between the first and the last
    written time goes too: a fader run written while playing replaces the
    curve over the span it covers, as a DAW's automation write does.
    """
    track = annotation.track(channel)
    ch = annotation.channel(channel)
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    v = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if t.shape != v.shape:
        raise ValueError("times and values differ in length")
    if not np.all(np.isfinite(t)) or not np.all(np.isfinite(v)):
        raise ValueError("key times and values must be finite numbers")
    # keys live at or after the video's start, inside the channel's range
    t = np.atleast_1d(track.snap(np.maximum(t, 0.0)))
    v = np.atleast_1d(ch.clip(v))
    # One key per time: the last written value for a time wins.
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    if len(t) > 1:
        last = np.append(np.diff(t) > 1e-6, True)
        t, v = t[last], v[last]
    if replace_span and len(t):
        idx = track.between(t[0], t[-1])
    else:
        idx = track.find(t)
        idx = idx[idx >= 0]
    old_t, old_v = track.times[idx].copy(), track.values[idx].copy()
    # Keys that already hold the value written need no change.
    same = np.zeros(len(t), bool)
    if len(old_t):
        j = track.find(t)
        hit = j >= 0
        same[hit] = track.values[j[hit]] == v[hit]
        keep_old = np.isin(old_t, t[same])
        old_t, old_v = old_t[~keep_old], old_v[~keep_old]
    change = KeyChange(channel, old_t, old_v, t[~same], v[~same])
    return [] if change.empty else [change]


def replace_span(annotation: Annotation, channel: str, t0: float, t1: float, times,
                 values) -> list[Change]:
    """Every key with t0 <= time <= t1 goes; the given keys inside the span
    come (accepting a proposal over a span: what was there is replaced)."""
    track = annotation.track(channel)
    ch = annotation.channel(channel)
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if t.shape != v.shape or not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise ValueError("times and values must be finite and of one length")
    lo, hi = min(t0, t1), max(t0, t1)
    inside = (t >= lo - 1e-9) & (t <= hi + 1e-9)
    t = np.atleast_1d(track.snap(np.maximum(t[inside], 0.0)))
    v = np.atleast_1d(ch.clip(v[inside]))
    if len(t) > 1:
        last = np.append(np.diff(t) > 1e-6, True)
        t, v = t[last], v[last]
    idx = track.between(lo, hi)
    old_t, old_v = track.times[idx].copy(), track.values[idx].copy()
    if np.array_equal(old_t, t) and np.array_equal(old_v, v):
        return []
    return [KeyChange(channel, old_t, old_v, t, v)]


def set_key(annotation: Annotation, channel: str, t: float, value: float) -> list[Change]:
    return write_keys(annotation, channel, [t], [value])


def delete_keys(annotation: Annotation, t0: float, t1: float,
                channels: list[str] | None = None) -> list[Change]:
    """Delete the keys with t0 <= time <= t1 on the given (default: all) channels."""
    out: list[Change] = []
    for ch in channels or [c.id for c in annotation.channels]:
        track = annotation.track(ch)
        idx = track.between(min(t0, t1), max(t0, t1))
        if len(idx):
            out.append(KeyChange(ch, track.times[idx].copy(), track.values[idx].copy()))
    return out


def delete_key_at(annotation: Annotation, channel: str, t: float) -> list[Change]:
    track = annotation.track(channel)
    i = track.find(t)[0]
    if i < 0:
        return []
    return [KeyChange(channel, track.times[[i]].copy(), track.values[[i]].copy())]


def move_keys(annotation: Annotation, channel: str, times, dt: float = 0.0,
              dv: float = 0.0) -> list[Change]:
    """Move the keys at ``times`` by dt seconds and dv in value.

    Moved keys are snapped to frames and clipped to the channel range; a
    move stops at 0 s (the keys keep their spacing); a moved key landing on a
    key that is not moved replaces it.
    """
    track = annotation.track(channel)
    idx = track.find(times)
    idx = np.unique(idx[idx >= 0])
    if len(idx) == 0:
        return []
    if not (np.isfinite(dt) and np.isfinite(dv)):
        raise ValueError("a move must be by finite numbers")
    src_t, src_v = track.times[idx].copy(), track.values[idx].copy()
    dt = max(float(dt), -float(src_t.min()))
    new_t = np.maximum(track.snap(src_t + dt), 0.0)
    new_v = annotation.channel(channel).clip(src_v + dv)
    if len(np.unique(new_t)) != len(new_t):
        raise ValueError("moving these keys would put two of them on one frame")
    hit = track.find(new_t)
    landing = np.setdiff1d(hit[hit >= 0], idx)
    rem_t = np.concatenate([src_t, track.times[landing]])
    rem_v = np.concatenate([src_v, track.values[landing]])
    change = KeyChange(channel, rem_t, rem_v, new_t, new_v)
    if np.array_equal(src_t, new_t) and np.array_equal(src_v, new_v):
        return []
    return [change]


def set_interpolation(annotation: Annotation, channel: str, mode) -> list[Change]:
    mode = Interpolation.parse(mode) if isinstance(mode, str) else Interpolation(mode)
    before = annotation.track(channel).interpolation
    change = InterpolationChange(channel, before, mode)
    return [] if change.empty else [change]


def thin_span(annotation: Annotation, channel: str, t0: float, t1: float,
              tolerance: float = 0.01) -> list[Change]:
    """Remove keys between t0 and t1 that the curve does not need.

    The thinned curve (in the track's own interpolation) stays within
    ``tolerance`` of the curve through all the keys that were there.
    """
    track = annotation.track(channel)
    idx = track.between(t0, t1)
    if len(idx) < 3:
        return []
    keep = thin_mask(track.times, track.values, tolerance, track.interpolation,
                     lo=int(idx[0]), hi=int(idx[-1]))
    drop = np.flatnonzero(~keep)
    if len(drop) == 0:
        return []
    return [KeyChange(channel, track.times[drop].copy(), track.values[drop].copy())]
