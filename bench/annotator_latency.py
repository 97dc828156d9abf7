"""Annotator responsiveness, measured on the real window, offscreen and in a
real X window (Xvfb with Qt's xcb platform) where Xvfb is installed.

1. A channel slider changes at 60 Hz for 10 s: time from the change to the
   avatar image for it on screen (p50/p95), avatar images per second, and
   the longest the UI thread went without serving a 5 ms probe timer. For
   the built-in head and for the ICT head (26,719 vertices, the issue's
   reference size) when ../shared/data has it. Baseline in the same run:
   the renderer as it was (morph targets deformed in numpy and the vertex
   buffer uploaded per pose, one full-detail mesh).
2. A scripted keying session (--minutes, default 10) with the ICT head:
   playing with fader bursts, pausing, stepping frames back and forth,
   seeking, undoing, for the longest UI-thread gap and the number of gaps
   over 35 ms. Baseline in the same run (--baseline-minutes, default 3):
   the avatar rendered in the window's process, on its worker thread, as
   it was before its renderer got a process of its own.
3. Random seeks, warm (the same seeks made once before) and cold: seek ->
   frame on screen.
4. Outside in, in a real X window (Xvfb with openbox as the desktop's
   window manager): ``xdotool key Up`` / ``Down`` -> the avatar's new
   picture painted (the clock starts before xdotool is launched), idle and
   with one other process keeping a core busy at normal priority (a
   browser tab, a compile). Baseline in the same run: the renderer process
   and workers at nice 10, as they were.

Each starts once the window has opened as a user sees it (first frame and
avatar image shown, start-up objects frozen), then 2 s more.

Goals (issue 18): change -> avatar p95 <= 33 ms (aiming at 16.7 ms); the
longest UI-thread gap <= 50 ms; warm seeks <= 16 ms. Issue 32: press ->
avatar p95 <= 50 ms idle, <= 80 ms with a core busy.

    python bench/annotator_latency.py [--minutes 10]
"""

import argparse
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from xvfb import displays  # noqa: E402
ICT = ROOT.parent / "shared" / "data" / "head" / "ict-face-arkit.glb"


# -- the child: one window, one measurement ------------------------------------
def _open(folder, head_name, baseline):
    from PySide6.QtCore import QTimer
    from PySide6.QtWidgets import QApplication

    from exertion.annotator import workers
    from exertion.annotator.app import build_window, settle_when_ready
    if baseline:
        workers.AvatarWorker.options = {"gpu_morph": False, "light_triangles": None}
    head = None
    if head_name == "ict":
        from exertion.viewer.gltf import load_gltf

        head = load_gltf(ICT)
    app = QApplication.instance() or QApplication(sys.argv[:1])
    w, _ = build_window(folder, "bench", head=head)
    w.resize(1366, 740)
    w.show()
    settle_when_ready(w)                                   # as `exertion annotate` does
    probe = {"last": time.perf_counter(), "gap": 0.0, "over": 0}

    def beat():
        t = time.perf_counter()
        probe["gap"] = max(probe["gap"], t - probe["last"])
        probe["over"] += t - probe["last"] > 0.035
        probe["last"] = t
    timer = QTimer()
    timer.setInterval(5)
    timer.timeout.connect(beat)
    timer.start()
    w._bench_probe = (timer, probe)
    return app, w, probe


def _until_settled(app, timeout=30.0):
    """As a user would: start once the window has opened (its workers set up,
    the start-up's objects settled), then 2 s more."""
    import gc

    end = time.perf_counter() + timeout
    while gc.get_freeze_count() == 0 and time.perf_counter() < end:
        _pump(app, 0.05)
    _pump(app, 2.0)


def _pump(app, seconds):
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        app.processEvents()
        time.sleep(0.0005)


def changes(folder, head_name, baseline, seconds=10.0):
    app, w, probe = _open(folder, head_name, baseline)
    _until_settled(app)
    w.seek(30.0)
    _pump(app, 0.5)
    w.latencies["avatar"].clear()
    shown0 = w.avatar_view.shown
    probe["gap"] = 0.0
    rng = np.random.default_rng(1)
    slider = w.panel.sliders["mouth_open"].slider
    start = time.perf_counter()
    n = 0
    while time.perf_counter() - start < seconds:
        due = start + n / 60.0
        while time.perf_counter() < due:
            app.processEvents()
            time.sleep(0.0005)
        slider.setValue(int(rng.integers(0, 1000)))
        n += 1
    _pump(app, 0.1)
    elapsed = time.perf_counter() - start
    lat = np.asarray(w.latencies["avatar"]) * 1000
    out = {"n": n, "p50": float(np.percentile(lat, 50)), "p95": float(np.percentile(lat, 95)),
           "fps": (w.avatar_view.shown - shown0) / elapsed, "gap": probe["gap"] * 1000}
    w.shutdown()
    return out


def session(folder, head_name, baseline, minutes=10.0):
    """A keying session by script: play with fader bursts, pause, step,
    seek, undo; the longest the UI thread was away, and where."""
    from exertion.annotator import workers

    workers.AvatarWorker.in_process = baseline
    app, w, probe = _open(folder, head_name, False)
    _until_settled(app)
    probe["over"] = 0
    rng = np.random.default_rng(7)
    sliders = [s.slider for s in w.panel.sliders.values()]
    worst = {}
    end = time.perf_counter() + minutes * 60

    def phase(name, fn):
        probe["gap"] = 0.0
        fn()
        worst[name] = max(worst.get(name, 0.0), probe["gap"] * 1000)

    def play_and_key():
        w.act("play_pause")
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 8:
            if int(time.perf_counter() - t0) % 3 == 0:        # a 1 s burst every 3 s
                rng.choice(sliders).setValue(int(rng.integers(0, 1000)))
            _pump(app, 1 / 30)
        w.act("play_pause")

    def step():
        for _ in range(12):
            w.act("frame_back" if rng.random() < 0.5 else "frame_forward")
            _pump(app, 1 / 8)

    def paused_faders():
        s = rng.choice(sliders)
        for _ in range(60):
            s.setValue(int(rng.integers(0, 1000)))
            _pump(app, 1 / 60)

    def seek():
        for _ in range(4):
            w.seek(float(rng.uniform(0, w.video.frame_count / w.video.fps - 1)))
            _pump(app, 0.4)

    def undo():
        for _ in range(3):
            w.act("undo")
            _pump(app, 0.15)

    while time.perf_counter() < end:
        for name, fn in (("play+faders", play_and_key), ("step", step),
                         ("faders paused", paused_faders), ("seek", seek), ("undo", undo)):
            phase(name, fn)
    out = {"minutes": minutes, "worst": worst, "gap": max(worst.values()),
           "over35": probe["over"],
           "keys": sum(len(t) for t in w.store.annotation.tracks.values())}
    w.shutdown()
    return out


def seeks(folder, head_name, baseline):
    app, w, _ = _open(folder, head_name, baseline)
    _until_settled(app)
    frames = random.Random(3).sample(range(w.video.frame_count), 40)

    def seek_to(f):
        w.latencies["frame"].clear()
        w.seek(f / w.video.fps)
        t0 = time.perf_counter()
        while w._shown_frame != f and time.perf_counter() - t0 < 5:
            app.processEvents()
            time.sleep(0.0005)
        ms = w.latencies["frame"][-1] * 1000 if w.latencies["frame"] else 5000
        _pump(app, 0.03)
        return ms

    cold, warm = [], []
    for a, b in zip(frames, frames[1:] + frames[:1]):
        cold.append(seek_to(a))
        seek_to(b)
        warm.append(seek_to(a))
    w.shutdown()
    return {"cold50": float(np.percentile(cold, 50)), "cold95": float(np.percentile(cold, 95)),
            "warm50": float(np.percentile(warm, 50)), "warm95": float(np.percentile(warm, 95))}


def presses(folder, head_name, baseline, count=60.0):
    """Key presses through the X server (xdotool, as a person's keyboard),
    each answered by the avatar's next picture painted: press -> paint."""
    import threading

    from PySide6.QtCore import QEvent, QObject

    from exertion.annotator import workers
    from exertion.priority import NICE
    if baseline:                          # as it was: the renderer and workers below the window
        workers.AvatarWorker.render_nice = NICE
        workers._LatestWorker.nice = NICE
    app, w, probe = _open(folder, head_name, False)
    _until_settled(app)
    w.seek(30.0)
    _pump(app, 1.0)
    painted = []                          # monotonic times of paints showing a new picture

    class Paints(QObject):
        seen = w.avatar_view.shown

        def eventFilter(self, obj, ev):
            if ev.type() == QEvent.Type.Paint and w.avatar_view.shown != self.seen:
                self.seen = w.avatar_view.shown
                painted.append(time.monotonic())
            return False
    paints = Paints()
    w.avatar_view.installEventFilter(paints)
    pressed = []

    def press():
        for i in range(int(count)):
            time.sleep(0.35 + 0.1 * random.random())
            pressed.append(time.monotonic())
            subprocess.run(["xdotool", "key", "Up" if i % 2 == 0 else "Down"], check=True)
    presser = threading.Thread(target=press, daemon=True)
    presser.start()
    while presser.is_alive():
        _pump(app, 0.05)
    _pump(app, 1.0)
    lat = []
    for t0 in pressed:
        after = [t for t in painted if t > t0]
        lat.append((after[0] - t0) * 1000 if after else 5000.0)
    keys = len(w.store.annotation.tracks["mouth_stretch"])
    w.shutdown()
    return {"n": len(lat), "p50": float(np.percentile(lat, 50)),
            "p95": float(np.percentile(lat, 95)), "keys": keys}


# -- the parent: every combination, in child processes -------------------------
def run(kind, head, baseline, env, tmp, *extra):
    """One measurement in a child process, on a fresh copy of the sample."""
    folder = Path(tempfile.mkdtemp(dir=tmp)) / "cardio"
    shutil.copytree(ROOT / "sample_sessions" / "cardio", folder,
                    ignore=shutil.ignore_patterns("annotations"))
    cmd = [sys.executable, __file__, "--child", kind, head, "1" if baseline else "0",
           str(folder), *map(str, extra)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=3600)
    lines = [x for x in out.stdout.splitlines() if x.startswith("{")]
    if out.returncode != 0 or not lines:
        raise RuntimeError(f"{' '.join(cmd[2:6])}: {out.stderr[-800:]}")
    return json.loads(lines[-1])


def verdict(ok):
    return "met" if ok else "MISSED"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=10.0, help="the scripted session's length")
    ap.add_argument("--baseline-minutes", type=float, default=3.0,
                    help="the session's length with the avatar rendered in the window's process")
    ap.add_argument("--sections", default="1234", help="which sections to run, e.g. 24")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    tmp = Path(tempfile.mkdtemp(prefix="exertion-latency-"))
    base_env = dict(os.environ, QT_QPA_PLATFORM="offscreen", XDG_CONFIG_HOME=str(tmp / "cfg"))
    heads = ["default"] + (["ict"] if ICT.exists() else [])
    with displays(base_env, ":78") as shown_on:
        measure_all(args, tmp, base_env, shown_on, heads)
    shutil.rmtree(tmp, ignore_errors=True)


def measure_all(args, tmp, base_env, displays, heads):
    if "1" in args.sections:
        slider_changes(tmp, displays, heads)
    if "2" in args.sections:
        keying_session(args, tmp, displays, heads)
    if "3" in args.sections:
        random_seeks(tmp, base_env)
    xs = [env for name, env in displays if name.startswith("Xvfb")]
    if "4" not in args.sections:
        pass
    elif not xs or not shutil.which("openbox") or not shutil.which("xdotool"):
        print("\n4. (press -> avatar needs Xvfb, openbox and xdotool: skipped)")
    else:
        press_to_avatar(xs[0], tmp, heads[-1])
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")


def slider_changes(tmp, displays, heads):
    print("\n1. slider changes at 60 Hz for 10 s: change -> avatar on screen p50 / p95, "
          "avatar images/s, longest UI gap")
    for dname, env in displays:
        for head in heads:
            now = run("changes", head, False, env, tmp)
            was = run("changes", head, True, env, tmp)
            print(f"  {dname:11s} {head:8s} now {now['p50']:5.1f} / {now['p95']:5.1f} ms, "
                  f"{now['fps']:3.0f}/s, gap {now['gap']:3.0f} ms | before "
                  f"{was['p50']:5.1f} / {was['p95']:5.1f} ms, {was['fps']:3.0f}/s, gap "
                  f"{was['gap']:3.0f} ms | p95 {was['p95'] / now['p95']:.2f}x better; "
                  f"goal p95 <= 33 ms {verdict(now['p95'] <= 33)}, 16.7 ms "
                  f"{verdict(now['p95'] <= 16.7)}")


def keying_session(args, tmp, displays, heads):
    head = heads[-1]
    print(f"\n2. a scripted keying session of {args.minutes:g} min ({head} head): "
          "the longest UI-thread gap per activity")
    for dname, env in displays:
        s = run("session", head, False, env, tmp, args.minutes)
        parts = ", ".join(f"{k} {v:.0f}" for k, v in s["worst"].items())
        print(f"  {dname:11s} longest {s['gap']:.0f} ms ({parts} ms); "
              f"{s['over35'] / args.minutes:.1f} gaps over 35 ms a minute; {s['keys']} keys "
              f"written; goal <= 50 ms {verdict(s['gap'] <= 50)}")
        if args.baseline_minutes > 0:
            b = run("session", head, True, env, tmp, args.baseline_minutes)
            print(f"  {'':11s} before (avatar in the window's process), "
                  f"{args.baseline_minutes:g} min: longest {b['gap']:.0f} ms; "
                  f"{b['over35'] / args.baseline_minutes:.1f} gaps over 35 ms a minute")


def random_seeks(tmp, base_env):
    s = run("seeks", "default", False, base_env, tmp)
    print(f"\n3. random seeks (40), offscreen: cold p50 {s['cold50']:.1f} / p95 "
          f"{s['cold95']:.1f} ms; warm p50 {s['warm50']:.1f} / p95 {s['warm95']:.1f} ms "
          f"(cold/warm p95 {s['cold95'] / s['warm95']:.1f}x); goal <= 16 ms warm "
          f"{verdict(s['warm95'] <= 16)}")


def press_to_avatar(env, tmp, head):
    """Section 4: press -> avatar, idle and beside a busy process, now and
    as it was (renderer at nice 10)."""
    print(f"\n4. xdotool key press -> the avatar's new picture painted, Xvfb with openbox "
          f"({head} head), 60 presses")
    wm = subprocess.Popen(["openbox"], env=env, stdout=subprocess.DEVNULL,
                          stderr=subprocess.DEVNULL)
    time.sleep(1)
    try:
        got = {}
        for busy in (0, 1, 2):
            for baseline in (False, True):
                # ordinary programs at normal priority, each keeping a core busy
                hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
                        for _ in range(busy)]
                try:
                    got[busy, baseline] = run("presses", head, baseline, env, tmp, 60)
                finally:
                    for hog in hogs:
                        hog.kill()
                        hog.wait()
        for busy, goal in ((0, 50), (1, 80), (2, None)):
            now, was = got[busy, False], got[busy, True]
            what = ("idle", "one core busy", "both cores busy")[busy].ljust(15)
            print(f"  {what} now p50 {now['p50']:5.1f} / p95 {now['p95']:5.1f} ms "
                  f"({now['keys']} keys) | renderer at nice 10 (before) p50 {was['p50']:5.1f} / "
                  f"p95 {was['p95']:5.1f} ms | p95 {was['p95'] / now['p95']:.2f}x better; "
                  + (f"goal p95 <= {goal} ms {verdict(now['p95'] <= goal)}" if goal
                     else "(no goal: for comparison)"))
    finally:
        wm.terminate()
        wm.wait(timeout=5)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        kind, head, baseline, folder, *extra = sys.argv[2:]
        fn = {"changes": changes, "session": session, "seeks": seeks, "presses": presses}[kind]
        result = fn(folder, head, baseline == "1", *map(float, extra))
        print(json.dumps(result))
    else:
        main()
