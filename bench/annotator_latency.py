"""Annotator responsiveness, measured on the real window offscreen.

1. A channel control changes at 60 Hz for 10 s: time from the change to the
   avatar image for it on screen (p50/p95), images shown per second, and the
   longest the UI thread went without its 15 ms tick (freezes).
2. Random seeks, with the cache warm (the same seeks made once before):
   time from the seek to the frame on screen; and cold, for comparison.

Goals (issue 4): <= 33 ms to the avatar, <= 16 ms to the frame (warm), no
freeze over 50 ms.

    python bench/annotator_latency.py
"""

import os
import random
import shutil
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main():
    from PySide6.QtWidgets import QApplication

    from exertion.annotator.app import build_window

    app = QApplication.instance() or QApplication(sys.argv[:1])
    tmp = Path(tempfile.mkdtemp(prefix="exertion-latency-"))
    shutil.copytree(ROOT / "sample_sessions" / "cardio", tmp / "cardio",
                    ignore=shutil.ignore_patterns("annotations"))
    w, _ = build_window(tmp / "cardio", "bench")
    w.show()
    ticks = []
    original_tick = w._tick

    def timed_tick():
        ticks.append(time.perf_counter())
        original_tick()
    w.timer.timeout.disconnect()
    w.timer.timeout.connect(timed_tick)

    def pump(seconds):
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            app.processEvents()
            time.sleep(0.001)

    pump(1.5)
    w.latencies["avatar"].clear()
    shown0 = w.avatar_view.shown
    ticks.clear()
    rng = np.random.default_rng(1)
    slider = w.panel.sliders["mouth_open"].slider
    w.seek(30.0)
    start = time.perf_counter()
    n = 0
    while time.perf_counter() - start < 10.0:
        due = start + n / 60.0
        while time.perf_counter() < due:
            app.processEvents()
            time.sleep(0.0005)
        slider.setValue(int(rng.integers(0, 1000)))
        n += 1
    pump(0.3)
    elapsed = time.perf_counter() - start
    lat = np.asarray(w.latencies["avatar"]) * 1000
    gaps = np.diff(ticks) * 1000 if len(ticks) > 1 else np.array([0.0])
    fps = (w.avatar_view.shown - shown0) / elapsed
    print(f"control changes at 60 Hz for 10 s ({n} changes): change -> avatar on screen "
          f"p50 {np.percentile(lat, 50):.1f} ms, p95 {np.percentile(lat, 95):.1f} ms; "
          f"{fps:.0f} avatar images/s; longest UI tick gap {gaps.max():.0f} ms")
    print(f"  goal <= 33 ms (p95): {'met' if np.percentile(lat, 95) <= 33 else 'MISSED'}; "
          f"no freeze > 50 ms: {'met' if gaps.max() <= 50 else 'MISSED'}")

    frames = random.Random(3).sample(range(w.video.frame_count), 40)

    def seek_to(f):
        w.latencies["frame"].clear()
        w.seek(f / w.video.fps)
        t0 = time.perf_counter()
        while w._shown_frame != f and time.perf_counter() - t0 < 5:
            app.processEvents()
            time.sleep(0.0005)
        ms = w.latencies["frame"][-1] * 1000 if w.latencies["frame"] else 5000
        pump(0.03)
        return ms

    # each frame: a cold seek to it, a seek elsewhere, then back to it (warm)
    cold, warm = [], []
    for a, b in zip(frames, frames[1:] + frames[:1]):
        cold.append(seek_to(a))
        seek_to(b)
        warm.append(seek_to(a))
    cold, warm = np.asarray(cold), np.asarray(warm)
    print(f"random seeks ({len(frames)}): seek -> frame on screen, cold p50 "
          f"{np.percentile(cold, 50):.1f} / p95 {np.percentile(cold, 95):.1f} ms; warm p50 "
          f"{np.percentile(warm, 50):.1f} / p95 {np.percentile(warm, 95):.1f} ms "
          f"(cold/warm p95 {np.percentile(cold, 95) / np.percentile(warm, 95):.1f}x)")
    print(f"  goal <= 16 ms warm (p95): {'met' if np.percentile(warm, 95) <= 16 else 'MISSED'}")
    w.shutdown()
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
