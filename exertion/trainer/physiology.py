"""Published physiology formulas (../shared/spec/physiology.md).

Each default is a choice the thesis did not make; every function names its
source so outputs can say which is in force.
"""

from __future__ import annotations

import numpy as np

VO2_REST = 3.5  # ml/kg/min


def hr_max_tanaka(age: float) -> float:
    """Tanaka 2001: 208 - 0.7 age (the default)."""
    return 208.0 - 0.7 * age


def hr_max_fox(age: float) -> float:
    """Fox 1971: 220 - age."""
    return 220.0 - age


def hr_max_gellish(age: float) -> float:
    """Gellish 2007: 207 - 0.7 age."""
    return 207.0 - 0.7 * age


def vo2max_jackson(age: float, bmi: float, male: bool, training_level: float) -> float:
    """Jackson 1990 non-exercise VO2max, with PA-R = 0.7 x activity class
    (scalars, or arrays of characters)."""
    par = 0.7 * training_level
    sex = np.asarray(male, dtype=float) if np.ndim(male) else (1.0 if male else 0.0)
    return 56.363 + 1.921 * par - 0.381 * age - 0.754 * bmi + 10.987 * sex


def hr_rest_uth(hr_max: float, vo2max: float) -> float:
    """Uth 2004: VO2max ~ 15.3 HR_max / HR_rest, so HR_rest ~ 15.3 HR_max / VO2max."""
    return 15.3 * hr_max / vo2max


def hr_rest_default(age: float, bmi: float, male: bool, training_level: float) -> float:
    """Default HR_rest from training level: Jackson VO2max -> Uth."""
    return hr_rest_uth(hr_max_tanaka(age), vo2max_jackson(age, bmi, male, training_level))


def rcn_from_hr(hr, hr_rest: float, hr_max: float):
    """Karvonen fraction of the heart-rate reserve."""
    return (np.asarray(hr, dtype=float) - hr_rest) / (hr_max - hr_rest)


def vo2_from_rcn(rcn, vo2max: float):
    """Swain & Leutholtz 1997: %HRR ~ %VO2R."""
    return VO2_REST + np.asarray(rcn, dtype=float) * (vo2max - VO2_REST)


def respiration_from_rcn(rcn, rest: float = 14.0, peak: float = 45.0):
    """Breaths/min normalised between rest and exhaustion in proportion to rcn
    (the thesis's approach; bounds after Nicolo 2017)."""
    return rest + np.clip(rcn, 0, 1) * (peak - rest)


# EPOC, a first-order (Firstbeat-style) accumulation: it grows with the square
# of rcn above a floor and decays with a 10 min time constant,
#   dE/dt = 0.9 max(rcn - 0.35, 0)^2 - E / 600 s,   E >= 0
EPOC_RISE, EPOC_FLOOR, EPOC_TAU = 0.9, 0.35, 600.0


def epoc_step(e, rcn, dt):
    """EPOC after ``dt`` seconds at ``rcn`` (scalars, or arrays of characters)."""
    if isinstance(e, float) and isinstance(rcn, float):   # the per-row loop: plain floats
        x = max(rcn - EPOC_FLOOR, 0.0)
        return max(e + dt * (EPOC_RISE * x ** 2 - e / EPOC_TAU), 0.0)
    x = np.maximum(rcn - EPOC_FLOOR, 0.0)
    return np.maximum(e + dt * (EPOC_RISE * x ** 2 - e / EPOC_TAU), 0.0)


def epoc_series(rcn, dt) -> np.ndarray:
    """EPOC along a series of rcn, from 0; ``dt`` the step(s) in s."""
    rcn = np.asarray(rcn, dtype=float)
    dt = np.broadcast_to(np.asarray(dt, dtype=float), rcn.shape)
    out = np.empty(len(rcn))
    e = 0.0
    for i, (r, d) in enumerate(zip(rcn.tolist(), dt.tolist())):
        e = epoc_step(e, r, d)
        out[i] = e
    return out


def energy_keytel(hr, weight_kg: float, age: float, male: bool):
    """Keytel 2005 energy expenditure in kcal/min (without VO2max)."""
    hr = np.asarray(hr, dtype=float)
    if male:
        kj = -55.0969 + 0.6309 * hr + 0.1988 * weight_kg + 0.2017 * age
    else:
        kj = -20.4022 + 0.4472 * hr - 0.1263 * weight_kg + 0.074 * age
    return np.maximum(kj, 0.0) / 4.184
