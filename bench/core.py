"""Core speed: sampling keyed tracks and thinning written keys.

Goal (issue 2): each under 0.2 s on this machine. Baselines in the same
run: np.interp for linear sampling and scipy's PchipInterpolator for the
monotone cubic; a pure-Python Douglas-Peucker for thinning.

    python bench/core.py
"""

import time

import numpy as np

from exertion.interpolation import Interpolation
from exertion.thinning import thin
from exertion.track import Track


def best(f, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def rdp_python(t, v, tol):
    """Baseline: recursive Douglas-Peucker with vertical error, in Python."""
    keep = [False] * len(t)
    keep[0] = keep[-1] = True
    stack = [(0, len(t) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        seg = np.interp(t[a + 1:b], [t[a], t[b]], [v[a], v[b]])
        err = np.abs(seg - v[a + 1:b])
        i = int(np.argmax(err))
        if err[i] > tol:
            m = a + 1 + i
            keep[m] = True
            stack += [(a, m), (m, b)]
    return np.asarray(keep)


def main():
    rng = np.random.default_rng(0)
    duration = 45 * 60
    q = np.arange(0, duration, 1 / 60)  # 162,000 sample times
    tracks = []
    for _ in range(4):
        kt = np.sort(rng.uniform(0, duration, 10_000))
        tracks.append((kt, rng.uniform(0, 1, 10_000)))
    print(f"sampling 4 tracks x 10,000 keys at {len(q):,} times")
    for mode in Interpolation:
        trs = [Track(kt, kv, mode, frame_rate=60) for kt, kv in tracks]
        s = best(lambda: [tr.sample(q) for tr in trs])
        line = f"  {mode.value:9s} {s * 1000:7.1f} ms"
        if mode is Interpolation.LINEAR:
            base = best(lambda: [np.interp(q, tr.times, tr.values) for tr in trs])
            line += f"   (np.interp alone {base * 1000:.1f} ms, ratio {s / base:.2f})"
        if mode is Interpolation.MONOTONE:
            from scipy.interpolate import PchipInterpolator

            base = best(lambda: [PchipInterpolator(tr.times, tr.values)(q) for tr in trs])
            line += f"   (scipy PchipInterpolator {base * 1000:.1f} ms, ratio {s / base:.2f})"
        line += "   goal < 200 ms: " + ("met" if s < 0.2 else "MISSED")
        print(line)

    n = 100_000
    t = np.arange(n) / 60
    walk = np.cumsum(rng.normal(0, 0.01, n))
    v = np.round(np.clip((walk - walk.min()) / (np.ptp(walk) + 1e-9), 0, 1) * 127) / 127
    print(f"thinning {n:,} written keys (fader random walk, tolerance 0.01)")
    base = best(lambda: rdp_python(t, v, 0.01), repeat=2)
    for mode in Interpolation:
        s = best(lambda: thin(t, v, 0.01, mode), repeat=3)
        kept = len(thin(t, v, 0.01, mode)[0])
        print(f"  {mode.value:9s} {s * 1000:7.1f} ms, kept {kept:,} keys"
              f"   (Python Douglas-Peucker {base * 1000:.0f} ms, speed-up {base / s:.1f}x)"
              f"   goal < 200 ms: " + ("met" if s < 0.2 else "MISSED"))


if __name__ == "__main__":
    main()
