"""A Track: one channel's keys (time on the video clock in s, value).

Keys are kept sorted with one key per time. When the session has a frame
rate, times are snapped to frame times, so "the key on this frame" is exact.
Tracks are mutated only through ``exertion.edits`` changes, which is what
makes every edit reversible and journalable.
"""

from __future__ import annotations

import numpy as np

from exertion.interpolation import Interpolation, sample

# Two times closer than this are the same key time (for sessions without a
# frame rate; snapped times compare exactly).
TIME_EPS = 1e-6


class Track:
    """One channel's keys: times (s, video clock) and values, one key per time.

    Parameters
    ----------
    times, values : array_like
        The keys; sorted on the way in, the last of equal times wins.
    interpolation : Interpolation
        How the curve runs between keys (linear, step, monotone cubic).
    frame_rate : float, optional
        The video's frame rate: times snap to frames, so "the key on this
        frame" is exact.

    Notes
    -----
    A Track is changed only through ``exertion.edits`` changes applied by an
    ``Editor`` (``_insert``/``_remove`` are theirs); that is what makes every
    edit reversible and journalable. ``times`` and ``values`` are read-only
    views.
    """

    def __init__(self, times=(), values=(), interpolation=Interpolation.LINEAR,
                 frame_rate: float | None = None):
        self.frame_rate = float(frame_rate) if frame_rate else None
        self.interpolation = Interpolation(interpolation)
        t = self.snap(np.asarray(times, dtype=np.float64))
        v = np.asarray(values, dtype=np.float64)
        if t.shape != v.shape or t.ndim != 1:
            raise ValueError("times and values must be 1-D arrays of one length")
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        # One key per time: the last one given wins.
        if len(t) > 1:
            last = np.append(np.diff(t) > TIME_EPS, True)
            t, v = t[last], v[last]
        self._t = t
        self._v = v
        self.revision = 0       # bumped by every change: views redraw only what changed

    # -- reading ---------------------------------------------------------
    @property
    def times(self) -> np.ndarray:
        view = self._t.view()
        view.flags.writeable = False
        return view

    @property
    def values(self) -> np.ndarray:
        view = self._v.view()
        view.flags.writeable = False
        return view

    def __len__(self) -> int:
        return len(self._t)

    def __repr__(self) -> str:
        return f"Track({len(self)} keys, {self.interpolation.value})"

    def sample(self, t, empty: float = np.nan) -> np.ndarray:
        """Curve values at times t (array in, array out)."""
        return sample(self._t, self._v, t, self.interpolation, empty)

    def value_at(self, t: float, empty: float = np.nan) -> float:
        return float(self.sample(np.array([t]), empty)[0])

    def snap(self, t):
        """Times moved to the nearest frame time (unchanged without a frame rate)."""
        if self.frame_rate is None:
            return t
        return np.round(np.asarray(t, dtype=np.float64) * self.frame_rate) / self.frame_rate

    def find(self, times) -> np.ndarray:
        """Index of the key at each (snapped) time, or -1 where there is none."""
        times = np.atleast_1d(self.snap(np.asarray(times, dtype=np.float64)))
        n = len(self._t)
        if n == 0:
            return np.full(times.shape, -1, dtype=np.int64)
        i = np.searchsorted(self._t, times - TIME_EPS, side="left")
        ic = np.clip(i, 0, n - 1)
        hit = (i < n) & (np.abs(self._t[ic] - times) <= TIME_EPS)
        return np.where(hit, ic, -1)

    def has_key(self, t: float) -> bool:
        return bool(self.find(t)[0] >= 0)

    def between(self, t0: float, t1: float) -> np.ndarray:
        """Indices of keys with t0 <= time <= t1."""
        lo = np.searchsorted(self._t, t0 - TIME_EPS, side="left")
        hi = np.searchsorted(self._t, t1 + TIME_EPS, side="right")
        return np.arange(lo, hi)

    def neighbour_key(self, t: float, direction: int) -> float | None:
        """Time of the next key after t (direction +1) or before it (-1)."""
        if direction > 0:
            i = np.searchsorted(self._t, t + TIME_EPS, side="left")
            return float(self._t[i]) if i < len(self._t) else None
        i = np.searchsorted(self._t, t - TIME_EPS, side="left") - 1
        return float(self._t[i]) if i >= 0 else None

    def copy(self) -> "Track":
        return Track(self._t.copy(), self._v.copy(), self.interpolation, self.frame_rate)

    # -- mutation (used by exertion.edits only) --------------------------
    def _remove(self, times: np.ndarray) -> None:
        if len(times) == 0:
            return
        idx = self.find(times)
        if np.any(idx < 0):
            missing = np.asarray(times)[idx < 0][0]
            raise KeyError(f"no key at {missing:.6f} s")
        self._t = np.delete(self._t, idx)
        self._v = np.delete(self._v, idx)
        self.revision += 1

    def _insert(self, times: np.ndarray, values: np.ndarray) -> None:
        if len(times) == 0:
            return
        times = np.asarray(times, dtype=np.float64)
        if np.any(self.find(times) >= 0):
            raise KeyError("a key already exists at an inserted time")
        values = np.asarray(values, dtype=np.float64)
        if len(times) > 1:
            order = np.argsort(times, kind="stable")
            times, values = times[order], values[order]
        # merge by position: one copy of the arrays, no sort of the whole track
        # (a 45-minute keying has 81,000 keys a channel)
        at = np.searchsorted(self._t, times)
        self._t = np.insert(self._t, at, times)
        self._v = np.insert(self._v, at, values)
        self.revision += 1
