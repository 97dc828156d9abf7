"""Beep sync on a 45 min, 48 kHz track: run time and error.

The track: gym-like noise with clanks and a beep (3.3 kHz, 120 ms) at a
random time at 0 dB SNR; frequency unknown (searched). Baseline in the same
run: the same detection at the full sample rate (no 12 kHz coarse stage).
Also AAC decoding speed, measured on the bundled sample's track.

Goal (issue 6): <= 5 s.

    python bench/sync.py
"""

import time
from pathlib import Path

import numpy as np

from exertion.io.audio import Audio, read_audio
from exertion.io.sync import COARSE_SMOOTH_S, _candidates, detect_beep, envelope

RATE = 48000
ROOT = Path(__file__).resolve().parents[1]


def track(minutes=45, seed=0):
    rng = np.random.default_rng(seed)
    n = minutes * 60 * RATE
    from scipy.signal import lfilter

    white = rng.normal(0, 1, n).astype(np.float32)
    x = (lfilter([1.0], [1.0, -0.9], white) + 0.3 * white).astype(np.float32)  # room rumble
    for t0 in rng.uniform(0, minutes * 60 - 1, 400):
        i = int(t0 * RATE)
        t = np.arange(int(0.3 * RATE)) / RATE
        x[i:i + len(t)] += (2 * np.sin(2 * np.pi * rng.uniform(400, 3000) * t)
                            * np.exp(-t * 15)).astype(np.float32)
    x /= np.sqrt(np.mean(x ** 2))
    beep_t = float(rng.uniform(60, minutes * 60 - 60))
    m = int(0.12 * RATE)
    env = np.minimum(1, np.minimum(np.arange(m), m - np.arange(m)) / (0.005 * RATE))
    b = env * np.sin(2 * np.pi * 3300 * np.arange(m) / RATE)
    b /= np.sqrt(np.mean(b ** 2))
    i = int(round(beep_t * RATE))
    x[i:i + m] += b.astype(np.float32)
    return Audio(0.05 * x, RATE, 0.0), beep_t


def main():
    t0 = time.perf_counter()
    audio, truth = track()
    print(f"made a {audio.duration_s / 60:.0f} min track at {RATE} Hz in "
          f"{time.perf_counter() - t0:.1f} s; beep at {truth:.4f} s, 0 dB SNR")
    t0 = time.perf_counter()
    r = detect_beep(audio)
    ours = time.perf_counter() - t0
    err = (r.onset_s - truth) * 1000
    t0 = time.perf_counter()
    env = envelope(audio.samples, RATE, r.frequency_hz, COARSE_SMOOTH_S)
    _candidates(env, RATE, float(np.median(env)))
    base = time.perf_counter() - t0
    print(f"detection (frequency searched): {ours:.2f} s, error {err:+.3f} ms, "
          f"{r.frequency_hz:.0f} Hz, confidence {r.confidence:.2f}")
    print(f"baseline, envelope at the full rate only (no coarse stage): {base:.2f} s "
          f"({base / ours:.1f}x our whole detection)")
    sample = ROOT / "sample_sessions" / "cardio" / "video.mp4"
    if sample.exists():
        t0 = time.perf_counter()
        a = read_audio(sample)
        dec = time.perf_counter() - t0
        print(f"AAC decoding: {a.duration_s:.0f} s of sound in {dec:.2f} s "
              f"({a.duration_s / dec:.0f}x real time; 45 min would take "
              f"{45 * 60 / (a.duration_s / dec):.1f} s)")
    print(f"goal <= 5 s for the detection: {'met' if ours <= 5 else 'MISSED'}")


if __name__ == "__main__":
    main()
