"""The annotator while it refits the proposals (Ctrl+R): how late a 10 ms
timer on the UI thread fires, idle against during a refit, in the same
run; then the same with a busy process on the machine.

Needs a session with a face track (``exertion assist SESSION`` once) and
the annotator's keys; by default a copy of the cardio sample, measured
here first (about 30 s).

    python bench/refit.py [SESSION ANNOTATOR]
"""

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _gaps(app, seconds, busy_until=None):
    from PySide6.QtCore import QTimer

    stamps = []
    t = QTimer()
    t.setInterval(10)
    t.timeout.connect(lambda: stamps.append(time.perf_counter()))
    t.start()
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds or (busy_until is not None and busy_until()):
        app.processEvents()
        time.sleep(0.001)
    t.stop()
    d = np.diff(stamps) * 1000
    return np.percentile(d, 50), np.percentile(d, 99), d.max(), time.perf_counter() - t0


def main():
    from PySide6.QtWidgets import QApplication

    from exertion.annotator.app import build_window, configure_process

    tmp = None
    if len(sys.argv) >= 3:
        session, annotator = Path(sys.argv[1]), sys.argv[2]
    else:
        tmp = tempfile.mkdtemp()
        session, annotator = Path(tmp) / "cardio", "keyer"
        shutil.copytree(ROOT / "sample_sessions" / "cardio", session)
        subprocess.run([sys.executable, "-m", "exertion", "assist", str(session)], check=True,
                       capture_output=True)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    configure_process()
    app = QApplication.instance() or QApplication([])
    w, _ = build_window(session, annotator, avatar_size=128)
    w.show()
    try:
        for busy in (False, True):
            hog = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if busy else None
            try:
                time.sleep(0.5)
                idle = _gaps(app, 3.0)
                w.refit_proposals()
                during = _gaps(app, 0.5, lambda: w.refit.worker.busy)
            finally:
                if hog is not None:
                    hog.kill()
            where = "with a busy process" if busy else "otherwise idle"
            for label, (p50, p99, mx, el) in (("idle", idle), ("during a refit", during)):
                print(f"   {where:19s} {label:15s} 10 ms timer: p50 {p50:5.1f} ms, p99 "
                      f"{p99:5.1f} ms, max {mx:5.1f} ms over {el:4.1f} s")
            print(f"   {where}: p99 during a refit / idle = {during[1] / idle[1]:.2f} "
                  f"(load {os.getloadavg()[0]:.2f})")
    finally:
        w.shutdown()
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":      # the refit's child process imports this file: not again
    main()
