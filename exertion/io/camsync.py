"""Aligning another camera to the main video by their sound.

Generalised cross-correlation with the phase transform (GCC-PHAT, Knapp
and Carter 1976): the cross-spectrum of the two sound tracks is whitened
(only its phase kept), so the correlation peak is sharp however coloured
the room and microphones are; the peak is refined to a fraction of a
sample by a parabola through it and its neighbours.

``offset_s`` is where the camera's clock puts the main video's moments:
the camera's frame for video time t is at camera time t + offset_s.
"""

from __future__ import annotations

import numpy as np

from exertion.errors import InputError
from exertion.io.audio import read_audio

RATE = 16000            # both tracks are compared at this rate
WINDOW_S = 60.0         # of the main video's sound, from its start (or the span given)


def _at(audio, rate: int) -> np.ndarray:
    """Mono samples resampled to ``rate`` (polyphase: no phase shift)."""
    from fractions import Fraction

    from scipy.signal import resample_poly

    f = Fraction(rate, audio.rate).limit_denominator(1000)
    x = np.asarray(audio.samples, float)
    return resample_poly(x, f.numerator, f.denominator) if f != 1 else x


def gcc_phat(main: np.ndarray, other: np.ndarray, rate: float, max_lag_s: float):
    """(lag s, confidence 0-1): ``other`` is ``main`` delayed by lag."""
    n = len(main) + len(other)
    size = 1 << int(np.ceil(np.log2(n)))
    A = np.fft.rfft(main, size)
    B = np.fft.rfft(other, size)
    R = np.conj(A) * B
    R /= np.maximum(np.abs(R), 1e-12)
    cc = np.fft.irfft(R, size)
    m = int(min(max_lag_s * rate, size // 2 - 1))
    cc = np.concatenate([cc[-m:], cc[:m + 1]])          # lags -m .. m
    k = int(np.argmax(cc))
    peak = cc[k]
    frac = 0.0
    if 0 < k < len(cc) - 1:
        y0, y1, y2 = cc[k - 1], cc[k], cc[k + 1]
        d = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / d if d != 0 else 0.0
    lag = (k - m + frac) / rate
    # confidence: how far the peak stands above the best one 5 ms or more away
    guard = int(0.005 * rate)
    rest = np.concatenate([cc[:max(k - guard, 0)], cc[k + guard + 1:]])
    second = float(rest.max()) if len(rest) else 0.0
    confidence = float(np.clip(1.0 - max(second, 0.0) / peak, 0.0, 1.0)) if peak > 0 else 0.0
    return lag, confidence


def camera_offset(main_video, camera_file, window=None, max_lag_s: float = 30.0):
    """(offset_s, confidence) of a camera against the main video by sound."""
    lo, hi = window if window else (0.0, WINDOW_S)
    main = read_audio(main_video, (lo, hi))
    # the camera's sound around the same span, wide enough for the largest lag
    other = read_audio(camera_file, (max(0.0, lo - max_lag_s), hi + max_lag_s))
    a, b = _at(main, RATE), _at(other, RATE)
    if len(a) < RATE or len(b) < RATE:
        raise InputError(f"{camera_file}: under a second of sound to align by")
    if np.std(a) == 0 or np.std(b) == 0:
        raise InputError(f"{camera_file}: silent sound track: nothing to align by")
    lag, conf = gcc_phat(a, b, RATE, max_lag_s)
    # other[0] sits at camera time other.start_s, main[0] at video time main.start_s
    return other.start_s - main.start_s + lag, conf
