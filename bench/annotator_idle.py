"""The annotator paused and idle: CPU use of the whole process (and its
avatar renderer's process) over 10 s,
offscreen and, where Xvfb is installed, in a real X window (Qt's xcb
platform). Baseline in the same run: the same window ticking every 15 ms
as it did whether or not anything moved.

Goal (issue 18): paused and idle <= 2 % of one core.

    python bench/annotator_idle.py
"""

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from xvfb import displays  # noqa: E402


def cpu_s(pid: int | None) -> float:
    """CPU seconds a process has used so far (Linux /proc; 0 elsewhere)."""
    if pid is None:
        return 0.0
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def child(folder: str, mode: str, seconds: float) -> None:
    from PySide6.QtCore import QTimer
    from PySide6.QtWidgets import QApplication

    from exertion.annotator import window as win
    from exertion.annotator.app import build_window

    if mode == "baseline":
        win.IDLE_TICK_MS = win.TICK_MS
    app = QApplication.instance() or QApplication(sys.argv[:1])
    w, _ = build_window(folder, "idle", avatar_size=384)
    w.resize(1280, 800)
    w.show()
    end = time.time() + 4                 # the first pictures, then nothing moves
    while time.time() < end:
        app.processEvents()
        time.sleep(0.005)
    renderer = getattr(w.avatar.renderer, "pid", None)       # its own process

    def used():
        return time.process_time() + cpu_s(renderer), time.time()
    start, end = used(), []
    QTimer.singleShot(int(seconds * 1000), lambda: (end.extend(used()), app.quit()))
    app.exec()                          # (quitting stops the renderer: measured before)
    print(100 * (end[0] - start[0]) / (end[1] - start[1]))
    w.shutdown()


def measure(folder, mode, env, seconds=10.0) -> float:
    out = subprocess.run([sys.executable, __file__, "--child", str(folder), mode, str(seconds)],
                         env=env, capture_output=True, text=True, timeout=120)
    lines = [x for x in out.stdout.splitlines() if x.strip()]
    if out.returncode != 0 or not lines:
        raise RuntimeError(out.stderr[-500:])
    return float(lines[-1])


def main():
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    tmp = Path(tempfile.mkdtemp(prefix="exertion-idle-"))
    shutil.copytree(ROOT / "sample_sessions" / "cardio", tmp / "s",
                    ignore=shutil.ignore_patterns("annotations"))
    env = dict(os.environ, XDG_CONFIG_HOME=str(tmp / "cfg"))
    worst = 0.0
    try:
        with displays(env) as shown_on:
            for name, e in shown_on:
                now = measure(tmp / "s", "now", e)
                base = measure(tmp / "s", "baseline", e)
                worst = max(worst, now)
                print(f"{name:12s} paused and idle: {now:4.1f} % of one core; ticking every 15 "
                      f"ms: {base:4.1f} % ({base / max(now, 0.01):.1f}x)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"goal <= 2 %: {'met' if worst <= 2 else 'MISSED'} (worst {worst:.1f} %)")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        child(sys.argv[2], sys.argv[3], float(sys.argv[4]))
    else:
        main()
