"""Sampling keyed curves: linear, step, and monotone cubic (PCHIP).

Everything is vectorised: an array of query times in, an array of values
out. Before the first key and after the last one the end values hold (no
extrapolation), so a curve never leaves the range its keys span.

The monotone cubic is Fritsch-Carlson PCHIP with the same derivative rule
as ``scipy.interpolate.PchipInterpolator`` (the tests compare against it);
it is written here because the core may import numpy only. Within every
interval it stays between the two neighbouring keys: it never overshoots.
"""

from __future__ import annotations

from enum import Enum

import numpy as np


class Interpolation(str, Enum):
    LINEAR = "linear"
    STEP = "step"
    MONOTONE = "monotone"

    @classmethod
    def parse(cls, value) -> "Interpolation":
        try:
            return cls(value)
        except ValueError:
            names = ", ".join(m.value for m in cls)
            raise ValueError(f"unknown interpolation {value!r} (use one of: {names})") from None


def sample(key_t: np.ndarray, key_v: np.ndarray, t, mode: Interpolation = Interpolation.LINEAR,
           empty: float = np.nan) -> np.ndarray:
    """Values of the curve through keys (key_t sorted, unique) at times t."""
    t = np.asarray(t, dtype=np.float64)
    n = len(key_t)
    if n == 0:
        return np.full(t.shape, empty, dtype=np.float64)
    if n == 1:
        return np.full(t.shape, float(key_v[0]), dtype=np.float64)
    mode = Interpolation(mode)
    if mode is Interpolation.LINEAR:
        return np.interp(t, key_t, key_v)
    if mode is Interpolation.STEP:
        i = np.searchsorted(key_t, t, side="right") - 1
        return key_v[np.clip(i, 0, n - 1)].astype(np.float64, copy=False)
    return _pchip(key_t, key_v, t)


def pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Derivatives at the keys that keep the cubic shape-preserving."""
    h = np.diff(x)
    m = np.diff(y) / h
    n = len(x)
    d = np.zeros(n)
    if n == 2:
        d[:] = m[0]
        return d
    w1 = 2 * h[1:] + h[:-1]
    w2 = h[1:] + 2 * h[:-1]
    m0, m1 = m[:-1], m[1:]
    same = (np.sign(m0) * np.sign(m1)) > 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        whmean = (w1 / m0 + w2 / m1) / (w1 + w2)
        d[1:-1] = np.where(same, 1.0 / whmean, 0.0)
    d[0] = _edge(h[0], h[1], m[0], m[1])
    d[-1] = _edge(h[-1], h[-2], m[-1], m[-2])
    return d


def _edge(h0, h1, m0, m1):
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    if np.sign(d) != np.sign(m0):
        return 0.0
    if np.sign(m0) != np.sign(m1) and abs(d) > 3 * abs(m0):
        return 3 * m0
    return d


def _pchip(x, y, t):
    d = pchip_slopes(x, y)
    h = np.diff(x)
    m = np.diff(y) / h
    # per-interval polynomial in dx = t - x[i]: c0 + dx (c1 + dx (c2 + dx c3))
    c2 = (3 * m - 2 * d[:-1] - d[1:]) / h
    c3 = (d[:-1] + d[1:] - 2 * m) / (h * h)
    tc = np.clip(t, x[0], x[-1])
    i = np.searchsorted(x, tc, side="right") - 1
    np.clip(i, 0, len(x) - 2, out=i)
    dx = tc - x[i]
    out = c3[i]
    out *= dx
    out += c2[i]
    out *= dx
    out += d[i]
    out *= dx
    out += y[i]
    out[tc >= x[-1]] = y[-1]  # exact end value (the cubic at dx = h rounds)
    return out
