"""Sync by the heart-rate monitor's beep.

The monitor beeps when its log starts; the beep's onset in the video's
sound is the offset between the clocks (``log time = video time -
offset``).

1. Frequency: when not given, the 1-5 kHz band is searched on a 12 kHz
   copy of the sound: per time-frequency cell, power over that frequency's
   median power across time (a tone stands out of the room's own noise).
2. Detection at that frequency: complex demodulation and a 2 ms zero-phase
   low-pass (8 ms to detect, 2 ms to time) give the tone's envelope;
   stretches 12 dB over the noise floor and 20-400 ms long are candidates,
   scored by their level over the floor.
3. Onset: a straight line fitted to the rising edge (25-75 % of the plateau)
   meets the noise floor: sub-millisecond on a clean edge.
4. Confidence from the score and from how far the runner-up trails; no
   candidate over the threshold -> ``NoBeep`` with the best one's score,
   never a confident wrong offset.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exertion.errors import InputError
from exertion.io.audio import Audio, read_audio
from exertion.io.session_file import save_sync
from exertion.session import Sync

BAND = (1000.0, 5000.0)
THRESHOLD_DB = 12.0
COARSE_SMOOTH_S = 0.008
MIN_S, MAX_S = 0.02, 0.4


class NoBeep(InputError):
    pass


@dataclass
class Candidate:
    onset_s: float
    frequency_hz: float
    score_db: float
    duration_s: float


@dataclass
class BeepResult:
    onset_s: float
    frequency_hz: float
    score_db: float
    confidence: float
    candidates: list[Candidate] = field(default_factory=list)
    chosen: int = 0

    @property
    def runner_up(self) -> Candidate | None:
        others = [c for i, c in enumerate(self.candidates) if i != self.chosen]
        return max(others, key=lambda c: c.score_db) if others else None


def _decimated(x: np.ndarray, rate: int) -> tuple[np.ndarray, float]:
    """A ~12 kHz copy (the band of interest survives; the work shrinks 4x)."""
    from scipy import signal

    q = max(1, int(rate // 12000))
    if q == 1:
        return x.astype(np.float32, copy=False), float(rate)
    return signal.resample_poly(x.astype(np.float32, copy=False), 1, q).astype(np.float32), \
        rate / q


def find_frequency(audio: Audio, window=None) -> tuple[float, float]:
    """(frequency, time) of the most tone-like event in the band."""
    x, t0 = _windowed(audio, window)
    y, fs = _decimated(x, audio.rate)
    return _find_frequency(y, fs, t0)


def _find_frequency(y, fs, t0):
    """The band's most beep-like tone: the strongest novelties in the
    time-frequency plane, each checked for a steady plateau."""
    from scipy import signal
    from scipy.ndimage import minimum_filter1d

    f, t, z = signal.stft(y, fs=fs, nperseg=512, noverlap=256, boundary=None, padded=False)
    band = (f >= BAND[0]) & (f <= min(BAND[1], fs / 2 * 0.9))
    p = (np.abs(z[band]) ** 2).astype(np.float32)
    med = np.median(p, axis=1, keepdims=True) + 1e-20
    # a beep holds its level for several frames, a clank or a click decays:
    # rank by the weakest of 4 consecutive frames (about 85 ms at 12 kHz)
    ratio = minimum_filter1d(p / med, 4, axis=1)
    fb = f[band]
    peak = ratio.max(axis=1)
    order = np.argsort(peak)[::-1]
    tried, best = [], None
    for i in order:
        if len(tried) >= 8:
            break
        if any(abs(fb[i] - fb[k]) < 150 for k in tried):
            continue
        tried.append(i)
        j = int(np.argmax(ratio[i]))
        freq = fb[i]
        if 0 < i < len(fb) - 1:  # parabolic refinement between bins
            a, b, c = (np.log(ratio[k, j] + 1e-12) for k in (i - 1, i, i + 1))
            d = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) != 0 else 0.0
            freq = fb[i] + float(np.clip(d, -0.5, 0.5)) * (fb[1] - fb[0])
        # is it a steady tone? look at its envelope around the peak
        c0 = int(max(0, (t[j] - 2.0) * fs))
        c1 = int(min(len(y), (t[j] + 2.0) * fs))
        env = envelope(y[c0:c1], fs, freq, COARSE_SMOOTH_S)
        floor = float(np.median(env)) + 1e-12
        cands = _candidates(env, fs, floor)
        if not cands:
            continue
        score = max(sc for _, _, sc in cands)
        if best is None or score > best[0]:
            best = (score, float(freq), float(t0 + t[j]))
    if best is None:
        i = int(order[0])
        return float(fb[i]), float(t0 + t[int(np.argmax(ratio[i]))])
    return best[1], best[2]


def _candidates(env, fs, floor):
    """(start, end, score dB) of steady stretches over the threshold: a beep
    holds its level (a clank or a vowel rises and decays)."""
    above = env > floor * 10 ** (THRESHOLD_DB / 20)
    out = []
    for s, e in _segments(above):
        if not MIN_S <= (e - s) / fs <= MAX_S:
            continue
        q = (e - s) // 4
        mid = env[s + q: e - q] if e - s > 8 else env[s:e]
        level = float(np.median(mid))
        first, last = env[s: s + q], env[e - q: e]
        steady = (np.std(mid) < 0.35 * level and len(first) and len(last)
                  and np.mean(last) > 0.75 * np.mean(first))
        if steady:
            out.append((s, e, float(20 * np.log10(level / floor))))
    return out


def _windowed(audio: Audio, window):
    x = audio.samples
    t0 = audio.start_s
    if window is not None:
        a = max(0, int((window[0] - audio.start_s) * audio.rate))
        b = min(len(x), int((window[1] - audio.start_s) * audio.rate))
        if b - a < audio.rate * 0.05:
            raise NoBeep(f"the search window {window[0]:g}-{window[1]:g} s holds no sound")
        x = x[a:b]
        t0 = audio.start_s + a / audio.rate
    return x, t0


def envelope(x: np.ndarray, rate: float, freq: float, smooth_s: float = 0.002) -> np.ndarray:
    """The tone's amplitude over time: demodulated to 0 Hz, zero-phase
    boxcar low-pass (a symmetric kernel: no delay)."""
    from scipy.ndimage import uniform_filter1d

    x = np.asarray(x, dtype=np.float32)
    n = len(x)
    block = 4096
    w = 2 * np.pi * freq / rate
    base = np.exp(-1j * w * np.arange(block)).astype(np.complex64)
    k = -(-n // block)
    steps = np.exp(-1j * w * block * np.arange(k)).astype(np.complex64)
    pad = np.zeros(k * block, np.float32)
    pad[:n] = x
    y = (pad.reshape(k, block) * base[None, :] * steps[:, None]).reshape(-1)[:n]
    m = max(3, int(smooth_s * rate) | 1)
    re = uniform_filter1d(y.real, m, mode="nearest")
    im = uniform_filter1d(y.imag, m, mode="nearest")
    return 2 * np.hypot(re, im)


def _segments(above: np.ndarray) -> list[tuple[int, int]]:
    d = np.diff(np.concatenate([[0], above.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def detect_beep(audio: Audio, frequency: float | None = None, window=None,
                pick: int | None = None) -> BeepResult:
    x, t0 = _windowed(audio, window)
    y, fs = _decimated(x, audio.rate)
    if frequency is None:
        frequency, _ = _find_frequency(y, fs, t0)
    env = envelope(y, fs, frequency, COARSE_SMOOTH_S)
    floor = float(np.median(env)) + 1e-12
    cands = _candidates(env, fs, floor)
    if not cands:
        best = float(20 * np.log10(env.max() / floor))
        where = t0 + int(np.argmax(env)) / fs
        raise NoBeep(f"no beep found at {frequency:.0f} Hz: the best candidate (at "
                     f"{where:.3f} s) is {best:.1f} dB over the noise floor, "
                     f"{THRESHOLD_DB:.1f} dB of steady tone are needed")
    found = [Candidate(t0 + s / fs, frequency, score, (e - s) / fs) for s, e, score in cands]
    chosen = 0 if pick is None else pick
    if not 0 <= chosen < len(found):
        raise NoBeep(f"beep {chosen + 1} asked for, {len(found)} found")
    best = found[chosen]
    best.onset_s = _fine_onset(audio, best.onset_s, frequency, best.duration_s)
    others = [c.score_db for i, c in enumerate(found) if i != chosen]
    conf = float(np.clip((best.score_db - THRESHOLD_DB) / 12.0, 0, 1))
    if others and max(others) > best.score_db - 3:
        conf *= 0.5  # a rival nearly as strong: say so
    return BeepResult(best.onset_s, frequency, best.score_db, conf, found, chosen)


def _fine_onset(audio: Audio, coarse_s: float, freq: float, duration: float) -> float:
    """The onset at the full sample rate, from the sound around the candidate."""
    rate = audio.rate
    a = max(0, int((coarse_s - 1.0 - audio.start_s) * rate))
    b = min(len(audio.samples), int((coarse_s + duration + 0.05 - audio.start_s) * rate))
    env = envelope(audio.samples[a:b], rate, freq)
    cut = int((coarse_s - audio.start_s) * rate) - a
    noise = env[:max(cut - int(0.05 * rate), 16)]
    floor = float(np.median(noise)) + 1e-12
    body = env[cut:cut + max(int(duration * rate), 8)]
    plateau = float(np.median(body[len(body) // 4: 3 * len(body) // 4])) if len(body) > 8 \
        else float(body.max())
    s = cut
    return audio.start_s + (a + _onset(env, s, plateau, floor, rate) * rate) / rate


def _onset(env: np.ndarray, s: int, plateau: float, floor: float, rate: int) -> float:
    """Sample position where the rising edge, extended, meets the floor."""
    lo_i = s
    while lo_i > 0 and env[lo_i] > floor + 0.25 * (plateau - floor):
        lo_i -= 1
    hi_i = s
    n = len(env)
    while hi_i < n - 1 and env[hi_i] < floor + 0.75 * (plateau - floor):
        hi_i += 1
    seg = np.arange(lo_i, hi_i + 1)
    y = env[seg]
    sel = (y >= floor + 0.2 * (plateau - floor)) & (y <= floor + 0.8 * (plateau - floor))
    if sel.sum() >= 2:
        a, b = np.polyfit(seg[sel], y[sel], 1)
        if a > 0:
            return float((floor - b) / a) / rate
    return float(s) / rate


def sync_session(session, frequency: float | None = None, window=None,
                 pick: int | None = None, audio: Audio | None = None) -> BeepResult:
    """Find the beep in a session's video and store the offset (method auto)."""
    if session.video is None:
        raise InputError(f"{session.folder}: session.toml has no [media] video")
    if audio is None:
        audio = read_audio(session.video, tuple(window) if window else None)
    r = detect_beep(audio, frequency, tuple(window) if window else None, pick)
    save_sync(session.folder, Sync(r.onset_s, "auto", r.confidence))
    return r
