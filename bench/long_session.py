"""A 45-minute session keyed on every frame (30 fps: 81,000 keys a channel,
four channels): save, reopen, one key edit through the store (journaled),
and a timeline redraw at three zooms, offscreen.

Baselines in the same run: the edit as it was (arrays concatenated and
sorted on every insert), and the timeline drawing every key marker and a
curve through every key (as it did).

Goals (issue 18): reopen and the annotator's window open <= 3 s, one edit
<= 1 ms, a redraw <= 16 ms at any zoom; saves run on the autosave thread
(their time is shown, not felt).

    python bench/long_session.py
"""

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FPS, MINUTES = 30.0, 45


def _old_insert(track, times, values):
    t = np.concatenate([track._t, times])
    v = np.concatenate([track._v, values])
    order = np.argsort(t, kind="stable")
    track._t, track._v = t[order], v[order]


def main():
    from exertion.annotation import Annotation
    from exertion.io.annotation_file import read_annotation, write_annotation
    from exertion.io.session_file import load_session
    from exertion.io.store import AnnotationStore
    from exertion.track import Track

    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    n = int(MINUTES * 60 * FPS)
    t = np.arange(n) / FPS
    rng = np.random.default_rng(0)
    tmp = Path(tempfile.mkdtemp(prefix="exertion-long-"))
    shutil.copytree(ROOT / "sample_sessions" / "cardio", tmp / "s",
                    ignore=shutil.ignore_patterns("annotations"))
    s = load_session(tmp / "s")
    a = Annotation("long", s.channels, frame_rate=FPS)
    for c in s.channels:
        a.tracks[c.id] = Track(t, np.clip(np.cumsum(rng.normal(0, 0.01, n)) % 1, 0, 1),
                               frame_rate=FPS)
    (tmp / "s" / "annotations").mkdir()
    path = tmp / "s" / "annotations" / "long.json"
    t0 = time.perf_counter()
    write_annotation(path, a)
    save = time.perf_counter() - t0
    t0 = time.perf_counter()
    read_annotation(path, s.channels, FPS)
    reopen = time.perf_counter() - t0
    print(f"{n} keys x {len(s.channels)} channels, {path.stat().st_size / 1e6:.1f} MB: "
          f"save {save:.2f} s (on the autosave thread), reopen {reopen:.2f} s "
          f"(goal <= 3 s: {'met' if reopen <= 3 else 'MISSED'})")

    store = AnnotationStore.open(s, "long", frame_rate=FPS)
    ed = store.editor
    times = []
    for i in range(300):
        k = rng.integers(0, n) / FPS
        t0 = time.perf_counter()
        ed.set_key("brows", k, float(rng.random()))
        times.append(time.perf_counter() - t0)
    tr = store.annotation.tracks["brows"]
    old = []
    for i in range(300):
        k = float(n + i) / FPS
        t0 = time.perf_counter()
        _old_insert(tr, np.array([k]), np.array([0.5]))
        old.append(time.perf_counter() - t0)
    e = np.array(times) * 1000
    o = np.array(old) * 1000
    print(f"one key edit (journaled): p50 {np.median(e):.2f} ms, p95 {np.percentile(e, 95):.2f} ms;"
          f" the insert as it was alone: p50 {np.median(o):.2f} ms "
          f"(goal <= 1 ms: {'met' if np.percentile(e, 95) <= 1 else 'MISSED'})")
    store.close()

    from PySide6.QtWidgets import QApplication

    from exertion.annotator.timeline import Timeline

    app = QApplication.instance() or QApplication(sys.argv[:1])
    tl = Timeline(s.channels, n / FPS, FPS)
    tl.resize(1280, 300)
    tl.show()
    app.processEvents()
    tracks = {c.id: a.tracks[c.id] for c in s.channels}
    tl.set_tracks(tracks)
    worst = 0.0
    for span in (n / FPS, 600.0, 60.0, 5.0):
        tl.getPlotItem().setXRange(1000, 1000 + span, padding=0)
        app.processEvents()
        ms = []
        for _ in range(5):
            t0 = time.perf_counter()
            tl.set_tracks(tracks)
            tl.viewport().repaint()
            ms.append((time.perf_counter() - t0) * 1000)
        base = []
        for _ in range(2):
            t0 = time.perf_counter()
            for c in s.channels:       # as it was: every marker, a curve through every key
                tr = tracks[c.id]
                tl.keys[c.id].setData(tr.times, tr.values)
                tt = np.union1d(np.linspace(1000, 1000 + span, 1500), tr.times)
                tl.curves[c.id].setData(tt, tr.sample(tt))
            tl.viewport().repaint()
            base.append((time.perf_counter() - t0) * 1000)
        worst = max(worst, np.median(ms))
        print(f"timeline redraw over {span:>6.0f} s: {np.median(ms):6.1f} ms; every marker and "
              f"key drawn: {np.median(base):7.1f} ms ({np.median(base) / np.median(ms):.0f}x)")
    print(f"goal <= 16 ms at any zoom: {'met' if worst <= 16 else 'MISSED'} (worst {worst:.1f} ms)")

    # the annotator's window on it: from the command to the keys on screen
    from exertion.annotator.app import build_window

    tl.close()
    os.environ["XDG_CONFIG_HOME"] = str(tmp / "cfg")
    t0 = time.perf_counter()
    w, _ = build_window(tmp / "s", "long")
    w.show()
    app.processEvents()
    w.timeline.viewport().repaint()
    opened = time.perf_counter() - t0
    keys = sum(len(tr) for tr in w.store.annotation.tracks.values())
    w.shutdown()
    print(f"the annotator's window on it ({keys} keys): open and drawn in {opened:.2f} s "
          f"(goal <= 3 s: {'met' if opened <= 3 else 'MISSED'}; the keys run past the sample's "
          "video, whose length the timeline shows)")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
