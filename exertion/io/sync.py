"""Sync by the heart-rate monitor's beep.

The monitor beeps when its log starts; the beep's onset in the video's
sound is the offset between the clocks (``log time = video time -
offset``).

1. Frequency: when not given, the 1-5 kHz band is searched on a 12 kHz
   copy of the sound: per time-frequency cell, power over that frequency's
   median power across time (a tone stands out of the room's own noise).
2. Detection at that frequency: complex demodulation and an 8 ms zero-phase
   low-pass give the tone's envelope;
   stretches 12 dB over the noise floor and 20-400 ms long are candidates,
   scored by their level over the floor.
   Candidates must also be one steady pitch: over half of the sound within
   600 Hz of the tone lies in its spectral peak (``purity``); speech, whose
   harmonics and formants spread over the band, never is.
3. Onset at the full rate: the baseband signal fitted by a ramp from
   silence (start and length free, Huber weights against clicks): within
   0.2 ms for abrupt onsets in impulsive noise through AAC.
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
MIN_PURITY = 0.5          # a beep's share of the nearby sound in one pitch
FINE_PRE_S, FINE_POST_S = 0.03, 0.04     # the fine onset's window around the candidate
FINE_SEARCH_S = 0.012                     # how far from the coarse onset it may move
FINE_RAMPS_S = (0.0, 0.001, 0.002, 0.003, 0.005, 0.008, 0.012, 0.02)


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
        cands = _pure(_candidates(env, fs, floor), y[c0:c1], fs, freq)
        if not cands:
            continue
        score = max(sc for _, _, sc in cands)
        if best is None or score > best[0]:
            best = (score, float(freq), float(t0 + t[j]))
    if best is None:
        i = int(order[0])
        return float(fb[i]), float(t0 + t[int(np.argmax(ratio[i]))])
    return best[1], best[2]


def purity(y: np.ndarray, fs: float, s: int, e: int, freq: float) -> float:
    """The share of the sound near ``freq`` (within 600 Hz) that lies in one
    pitch during the middle of a stretch: a beep is one steady tone (about
    1.0); speech puts its energy in many harmonics and formants (0.1-0.3)."""
    q = (e - s) // 4
    seg = np.asarray(y[s + q: e - q], dtype=np.float64)
    if len(seg) < 16:
        seg = np.asarray(y[s:e], dtype=np.float64)
    n = len(seg)
    if n < 16:
        return 0.0
    nfft = max(4096, 1 << int(np.ceil(np.log2(4 * n))))
    spec = np.abs(np.fft.rfft(seg * np.hanning(n), nfft)) ** 2
    f = np.fft.rfftfreq(nfft, 1 / fs)
    near = np.abs(f - freq) <= max(60.0, 3.0 * fs / n)
    k = int(np.argmax(np.where(near, spec, 0.0)))
    half = max(40.0, 2.5 * fs / n)        # the window's main lobe
    narrow = spec[np.abs(f - f[k]) <= half].sum()
    wide = spec[np.abs(f - f[k]) <= max(600.0, 10 * half)].sum() + 1e-30
    return float(narrow / wide)


def _pure(cands, y, fs, freq):
    """The candidates that are one steady pitch (a voice's harmonics are not)."""
    return [c for c in cands if purity(y, fs, c[0], c[1], freq) >= MIN_PURITY]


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
    loud = _candidates(env, fs, floor)
    cands = _pure(loud, y, fs, frequency)
    if not cands:
        best = float(20 * np.log10(env.max() / floor))
        where = t0 + int(np.argmax(env)) / fs
        if loud:
            s, e, score = max(loud, key=lambda c: c[2])
            raise NoBeep(f"no beep found at {frequency:.0f} Hz: the best candidate (at "
                         f"{t0 + s / fs:.3f} s) is {score:.1f} dB over the noise floor but not "
                         f"one steady pitch (purity {purity(y, fs, s, e, frequency):.2f}, a "
                         f"beep has over {MIN_PURITY:.2f}: speech or noise?)")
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
    """The onset at the full sample rate: the tone's baseband signal around
    the candidate fitted by a ramp from silence to the plateau (start and
    ramp length free; a step is a ramp of length 0), least squares with
    clicks and bursts down-weighted (Huber). Unbiased for abrupt and for
    gradual onsets alike (a line through a smoothed edge is early by half
    the smoothing on an abrupt one)."""
    from scipy import signal

    rate = audio.rate
    pre, post = FINE_PRE_S, min(FINE_POST_S, 0.8 * duration)
    a = max(0, int((coarse_s - pre - audio.start_s) * rate))
    b = min(len(audio.samples), int((coarse_s + post - audio.start_s) * rate))
    x = audio.samples[a:b].astype(np.float64)
    n = len(x)
    if n < 64:
        return coarse_s
    z = x * np.exp(-2j * np.pi * freq * np.arange(n) / rate)
    fc = min(0.5 * freq, 2000.0, 0.45 * rate)
    sos = signal.butter(4, fc, fs=rate, output="sos")
    z = signal.sosfiltfilt(sos, z.real) + 1j * signal.sosfiltfilt(sos, z.imag)
    c = int((coarse_s - audio.start_s) * rate) - a
    span = int(FINE_SEARCH_S * rate)
    ks = np.arange(max(1, c - span), min(n - 2, c + span))
    idx = np.arange(n)
    # each ramp's filtered shape once, centred; a start k is that shape shifted
    templates = {}
    for ramp_s in FINE_RAMPS_S:
        L = max(1, int(round(ramp_s * rate)))
        h = signal.sosfiltfilt(sos, np.clip(np.arange(-n, 2 * n) / L, 0.0, 1.0))
        templates[ramp_s] = (L, h)

    def shapes(ramp_s, kk):
        _, h = templates[ramp_s]
        return h[(idx[None, :] - kk[:, None]) + n]

    w = np.ones(n)
    best = (c, 0.0)
    for _ in range(3):
        score_best = -np.inf
        wz = w * z
        for ramp_s in FINE_RAMPS_S:
            for kk in (ks[::4], None):
                if kk is None:  # refine around the best of the coarse grid
                    k0 = best[0] if best[1] == ramp_s else int(ks[0])
                    kk = np.arange(max(ks[0], k0 - 4), min(ks[-1], k0 + 5))
                g = shapes(ramp_s, kk)
                num = np.abs(g @ wz) ** 2
                den = (g * g) @ w + 1e-12
                sc = num / den
                j = int(np.argmax(sc))
                if sc[j] > score_best:
                    score_best, best = sc[j], (int(kk[j]), ramp_s)
        g = shapes(best[1], np.array([best[0]]))[0]
        mu = (g * wz).sum() / ((g * g * w).sum() + 1e-12)
        r = np.abs(z - mu * g)
        scale = np.median(r) / 0.8326 + 1e-12     # Rayleigh: median = 0.8326 sigma
        w = np.minimum(1.0, 2.5 * scale / (r + 1e-12))
    return audio.start_s + (a + best[0]) / rate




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
