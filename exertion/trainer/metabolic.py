"""The thesis's metabolic formula: mechanical work drives the normalised
heart rate ``rcn`` up or down, with constants from the training level.

    s      = 71.134 - 0.42    TL
    c_up   = 0.0056 - 0.00043 TL
    c_down = 0.0009 + 0.00025 TL
    d_rcn  = c_up   (w - s) (1 - rcn)^2   if w >  s
    d_rcn  = c_down (w - s) rcn           if w <= s

One step is 1 s by default; ``w`` is in the formula's own units (J per
step, see the trainer's biomechanics for how it is measured).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MetabolicConstants:
    s: float
    c_up: float
    c_down: float

    @classmethod
    def published(cls, training_level: float) -> "MetabolicConstants":
        tl = float(training_level)
        return cls(71.134 - 0.42 * tl, 0.0056 - 0.00043 * tl, 0.0009 + 0.00025 * tl)


def step_rcn(rcn: float, w: float, k: MetabolicConstants) -> float:
    if w > k.s:
        d = k.c_up * (w - k.s) * (1.0 - rcn) ** 2
    else:
        d = k.c_down * (w - k.s) * rcn
    return float(np.clip(rcn + d, 0.0, 1.0))


def simulate_rcn(w, k: MetabolicConstants, rcn0: float = 0.0) -> np.ndarray:
    """rcn after each step of work ``w`` (kept in [0, 1]: the loop feeds its
    own output back, so it must not drift out of range)."""
    out = np.empty(len(w))
    r = rcn0
    for i, wi in enumerate(np.asarray(w, dtype=float)):
        r = step_rcn(r, wi, k)
        out[i] = r
    return out
