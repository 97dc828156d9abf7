"""Natural variation: no two frames of a face alike, deterministic for a seed.

The thesis names identical faces for identical input as a limit of its
synthesis. Three things vary here, all drawn from one seeded generator:

- **Noise**: a slow random wobble on each channel (white noise through two
  first-order lags, time constant ``NOISE_TAU_S`` in all), half of it shared by all
  channels (a face moves together), scaled by the channel's own level so a
  face at rest stays still. At ``amount`` 1 its standard deviation is
  ``NOISE_SD`` x (0.3 + level).
- **Blinks** on a ``blink`` curve (0 open - 1 closed), a Poisson process.
  The spontaneous rate at rest is 17 blinks/min and 26/min in conversation
  (Bentivoglio et al. 1997, Mov Disord 12:1028); with no published figure
  for exercise, the rate is taken to rise from the first to the second
  with rcn (an assumption, said here so it can be replaced). A blink
  closes in 60 ms, holds 20 ms and opens in 120 ms (about the 0.1-0.3 s
  blink durations of Caffier et al. 2003, Eur J Appl Physiol 89:319).
- **Breath events**, from the model's respiration rate (breaths/min) and
  fatigue (rcn), as the thesis observed them (their frequency follows
  respiration rate and fatigue): deep, forceful expirations on a
  ``mouth_expiration`` curve, each over one breath, on a share of breaths
  that grows from 3 % at rest to 28 % at exhaustion; and swallows, about
  0.4 a minute awake at rest (Lear et al. 1965, about 580 a day) and twice
  that at exhaustion, on a ``swallow`` curve (throat targets where a head
  has them). The shares and the doubling are assumptions.

``amount`` 0 leaves the prediction exactly as it was.
"""

from __future__ import annotations

import numpy as np

NOISE_TAU_S = 1.5
NOISE_SD = 0.05
BLINK_REST_PER_MIN, BLINK_TALK_PER_MIN = 17.0, 26.0
BLINK_CLOSE_S, BLINK_HOLD_S, BLINK_OPEN_S = 0.06, 0.02, 0.12
DEEP_SHARE_REST, DEEP_SHARE_EXHAUSTED = 0.03, 0.28
SWALLOW_REST_PER_MIN = 0.4
SWALLOW_S = 0.8


def _ou(rng, n: int, dt: np.ndarray, tau: float) -> np.ndarray:
    """Smooth unit-variance noise, frames dt apart (their median step: frames
    are evenly spaced): white noise through two first-order lags of tau / 2
    (one lag alone leaves a frame-to-frame roughness a face does not have),
    started 5 tau early so it begins in its steady state."""
    from scipy.signal import lfilter

    if n < 2:
        return rng.standard_normal(n)
    step = float(np.median(dt))
    a = float(np.exp(-step / (tau / 2)))
    burn = int(np.ceil(5 * tau / step))
    e = rng.standard_normal(n + burn)
    g = np.sqrt(1 - a * a)
    y = lfilter([g], [1, -a], lfilter([g], [1, -a], e))[burn:]
    return y / np.sqrt((1 + a * a) / (1 - a * a))


def _events(rng, t: np.ndarray, rate_per_s: np.ndarray) -> np.ndarray:
    """Event times of a Poisson process whose rate changes with time
    (thinning: candidates at the top rate, kept by the rate then)."""
    if len(t) < 2:
        return np.zeros(0)
    top = float(rate_per_s.max())
    if top <= 0:
        return np.zeros(0)
    span = t[-1] - t[0]
    n = rng.poisson(top * span)
    cand = np.sort(t[0] + rng.random(n) * span)
    keep = rng.random(n) < np.interp(cand, t, rate_per_s) / top
    return cand[keep]


def _pulses(t: np.ndarray, starts, rise, hold, fall, peaks) -> np.ndarray:
    """A curve of trapezoid-like pulses (smooth edges) starting at ``starts``."""
    out = np.zeros(len(t))
    for s, r, h, f, p in zip(starts, rise, hold, fall, peaks):
        lo, hi = np.searchsorted(t, [s, s + r + h + f])
        if lo >= hi:
            continue
        x = t[lo:hi] - s
        up = np.clip(x / r, 0, 1)
        down = np.clip((r + h + f - x) / f, 0, 1)
        shape = np.minimum(up, down)
        shape = shape * shape * (3 - 2 * shape)          # ease in and out
        out[lo:hi] = np.maximum(out[lo:hi], p * shape)
    return out


def vary(time_s, curves: dict, rcn, respiration, amount: float, seed: int = 0):
    """(curves with noise, added curves: blink, mouth_expiration, swallow,
    events [(time_s, kind)]). ``amount`` 0 gives the curves back as they are
    and no added ones."""
    t = np.asarray(time_s, float)
    if amount <= 0 or len(t) == 0:
        return dict(curves), {}, []
    rng = np.random.default_rng(seed)
    dt = np.diff(t) if len(t) > 1 else np.zeros(0)
    shared = _ou(rng, len(t), dt, NOISE_TAU_S)
    out = {}
    for ch, v in curves.items():
        own = _ou(rng, len(t), dt, NOISE_TAU_S)
        noise = np.sqrt(0.5) * (shared + own)
        v = np.asarray(v, float)
        out[ch] = np.clip(v + amount * NOISE_SD * noise * (0.3 + v), 0.0, 1.0)
    rcn = np.clip(np.asarray(rcn, float), 0, 1)
    resp = np.asarray(respiration, float)
    events = []
    # blinks
    rate = (BLINK_REST_PER_MIN + (BLINK_TALK_PER_MIN - BLINK_REST_PER_MIN) * rcn) / 60.0
    blinks = _events(rng, t, rate)
    k = len(blinks)
    blink = _pulses(t, blinks, np.full(k, BLINK_CLOSE_S), np.full(k, BLINK_HOLD_S),
                    np.full(k, BLINK_OPEN_S), np.ones(k))
    events += [(float(b), "blink") for b in blinks]
    # deep expirations: a share of breaths, each over one breath
    share = DEEP_SHARE_REST + (DEEP_SHARE_EXHAUSTED - DEEP_SHARE_REST) * rcn
    deep = _events(rng, t, resp / 60.0 * share)
    period = 60.0 / np.maximum(np.interp(deep, t, resp), 1.0)
    expiration = _pulses(t, deep, 0.35 * period, 0.1 * period, 0.55 * period,
                         0.6 + 0.4 * rng.random(len(deep)))
    events += [(float(d), "deep expiration") for d in deep]
    # swallows
    swallows = _events(rng, t, SWALLOW_REST_PER_MIN * (1 + rcn) / 60.0)
    n = len(swallows)
    swallow = _pulses(t, swallows, np.full(n, 0.25 * SWALLOW_S), np.full(n, 0.2 * SWALLOW_S),
                      np.full(n, 0.55 * SWALLOW_S), np.ones(n))
    events += [(float(s), "swallow") for s in swallows]
    events.sort()
    added = {"blink": blink, "mouth_expiration": expiration, "swallow": swallow}
    for name, curve in added.items():
        if name in out:                     # a model that has the channel: events on top
            out[name] = np.maximum(out[name], curve)
    return out, {k: v for k, v in added.items() if k not in curves}, events
