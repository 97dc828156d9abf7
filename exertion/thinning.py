"""Key thinning: a densely written curve reduced to the keys it needs.

Keys written while the video plays land on every frame. Thinning keeps the
fewest keys (greedy, Douglas-Peucker style) such that the curve through the
kept keys, in the track's own interpolation, stays within a tolerance of
the curve through all of them. It works in rounds, splitting every segment
that is still out of tolerance at its worst key at once, so each round is
one vectorised pass over the run.

The error is measured at every written key and, for the monotone cubic
(which bends between keys), also halfway between written keys.
"""

from __future__ import annotations

import numpy as np

from exertion.interpolation import Interpolation, sample

DEFAULT_TOLERANCE = 0.01


def thin_mask(t: np.ndarray, v: np.ndarray, tolerance: float = DEFAULT_TOLERANCE,
              mode: Interpolation = Interpolation.LINEAR, lo: int = 0,
              hi: int | None = None) -> np.ndarray:
    """Boolean mask of the keys to keep.

    Only keys strictly inside [lo, hi] may go; keys outside and the two
    ends are always kept, so thinning a run never changes the rest of the
    track (beyond the monotone cubic's slope at the run's two ends).
    """
    t = np.asarray(t, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    n = len(t)
    if hi is None:
        hi = n - 1
    keep = np.ones(n, bool)
    if hi - lo < 2:
        return keep
    mode = Interpolation(mode)
    if mode is Interpolation.STEP:
        keep[lo + 1:hi] = _step_inner(v, lo, hi, tolerance)
        return keep
    keep[lo + 1:hi] = False
    if mode is Interpolation.MONOTONE:
        # The linear solution is close to the cubic one and far cheaper to
        # reach; the cubic rounds then only add what the cubic still needs.
        keep = _refine(t, v, keep, lo, hi, tolerance, Interpolation.LINEAR)
    return _refine(t, v, keep, lo, hi, tolerance, mode)


def _step_inner(v, lo, hi, tolerance):
    """Held values: keep a key whenever the value leaves the held one by
    more than the tolerance (one pass; the result is within tolerance by
    construction)."""
    vals = v[lo:hi].tolist()
    inner = [False] * (hi - lo - 1)
    held = vals[0]
    for j in range(1, hi - lo):
        x = vals[j]
        if abs(x - held) > tolerance:
            inner[j - 1] = True
            held = x
    return np.asarray(inner, dtype=bool)


def _refine(t, v, keep, lo, hi, tolerance, mode):
    q_t = t[lo:hi + 1]
    ref = v[lo:hi + 1]
    mids = None
    if mode is Interpolation.MONOTONE:
        mids = 0.5 * (q_t[1:] + q_t[:-1])
        ref_mid = sample(t, v, mids, mode)
    rel = np.arange(hi - lo + 1)
    while True:
        kt, kv = t[keep], v[keep]
        err = np.abs(sample(kt, kv, q_t, mode) - ref)
        if mids is not None:
            err_mid = np.abs(sample(kt, kv, mids, mode) - ref_mid)
            # charge a midpoint's error to the key on its right
            err[1:] = np.maximum(err[1:], err_mid)
        err[keep[lo:hi + 1]] = 0.0
        bad = err > tolerance
        if not bad.any():
            return keep
        kept_rel = np.flatnonzero(keep[lo:hi + 1])
        seg = np.searchsorted(kept_rel, rel, side="right") - 1
        seg_max = np.maximum.reduceat(err, kept_rel)
        worst = bad & (err == seg_max[seg])
        # one key per segment: the first of its worst keys
        cand = np.flatnonzero(worst)
        _, first = np.unique(seg[cand], return_index=True)
        keep[lo + cand[first]] = True


def thin(t, v, tolerance: float = DEFAULT_TOLERANCE,
         mode: Interpolation = Interpolation.LINEAR) -> tuple[np.ndarray, np.ndarray]:
    """The kept keys (times, values) of a whole written curve."""
    t = np.asarray(t, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    keep = thin_mask(t, v, tolerance, mode)
    return t[keep], v[keep]
