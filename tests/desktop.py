"""A desktop for the tests that use exertion as a person does: Xvfb at a
laptop's size with openbox as its window manager, xdotool for the keyboard
and the mouse, screenshots of the whole screen (Qt's own grab, on that X
display), and the annotator in a process of its own (``desktop_child.py``),
which writes where its parts are on screen so the mouse can find them."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SIZE = (1366, 768)
NEEDS = ("Xvfb", "openbox", "xdotool")


def missing() -> list[str]:
    return [p for p in NEEDS if shutil.which(p) is None]


def _free_display() -> str:
    for n in range(80, 200):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            return f":{n}"
    raise RuntimeError("no free X display number")


def _stop(proc, wait=3.0):
    if proc is None or proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(wait)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


class Desktop:
    """One X display with a window manager, for a test module."""

    def __init__(self, config: Path):
        self.env_config = config
        self.display = _free_display()
        self.env = {k: v for k, v in os.environ.items() if k not in ("WAYLAND_DISPLAY",)}
        self.env.update(DISPLAY=self.display, QT_QPA_PLATFORM="xcb",
                        XDG_CONFIG_HOME=str(config), QT_LOGGING_RULES="qt.qpa.*=false")
        self.xvfb = subprocess.Popen(["Xvfb", self.display, "-screen", "0",
                                      f"{SIZE[0]}x{SIZE[1]}x24", "-nolisten", "tcp"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        end = time.monotonic() + 10
        while not Path(f"/tmp/.X11-unix/X{self.display[1:]}").exists():
            if time.monotonic() > end:
                raise RuntimeError("Xvfb did not start")
            time.sleep(0.05)
        self.wm = subprocess.Popen(["openbox"], env=self.env, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL)
        time.sleep(0.5)
        self.app = None

    def close(self):
        self.quit_app()
        _stop(self.wm)
        _stop(self.xvfb)

    # -- the annotator ---------------------------------------------------------------
    def open(self, session: Path, annotator: str, *extra: str, env: dict | None = None,
             timeout: float = 60.0) -> dict:
        """Start the annotator on ``session``; waits until it is on screen
        (its first video frame and avatar image shown) and returns where its
        parts are (global pixels)."""
        where = session.parent / f".where-{annotator}.json"
        where.unlink(missing_ok=True)
        self.log = session.parent / f".{annotator}.log"
        self.app = subprocess.Popen(
            [sys.executable, str(HERE / "desktop_child.py"), str(session), annotator,
             str(where), *extra], env=dict(self.env, **(env or {})),
            stdout=open(self.log, "w"), stderr=subprocess.STDOUT)
        end = time.monotonic() + timeout
        while not where.exists():
            if self.app.poll() is not None or time.monotonic() > end:
                raise RuntimeError(f"the annotator did not open: {self.log.read_text()[-2000:]}")
            time.sleep(0.1)
        self.where = json.loads(where.read_text())
        self.focus_app()
        return self.where

    def focus_app(self):
        wid = str(self.where["x_window"])
        self.xdo("windowactivate", "--sync", wid)
        time.sleep(0.2)

    def quit_app(self, keys=("ctrl+q",), timeout: float = 15.0) -> int | None:
        """Quit as a person does (Ctrl+Q); returns the exit code."""
        if self.app is None:
            return None
        if self.app.poll() is None and keys:
            self.key(*keys)
        try:
            code = self.app.wait(timeout)
        except subprocess.TimeoutExpired:
            self.app.kill()
            code = self.app.wait()
        self.app = None
        return code

    # -- keyboard and mouse ------------------------------------------------------------
    def xdo(self, *args: str):
        subprocess.run(["xdotool", *args], env=self.env, check=True, capture_output=True,
                       timeout=30)

    def key(self, *keys: str, gap: float = 0.12):
        for k in keys:
            self.xdo("key", "--clearmodifiers", k)
            time.sleep(gap)

    def type(self, text: str):
        self.xdo("type", "--delay", "60", text)
        time.sleep(0.15)

    def click(self, x: float, y: float, button: int = 1):
        self.xdo("mousemove", "--sync", str(int(x)), str(int(y)))
        time.sleep(0.1)
        self.xdo("click", str(button))
        time.sleep(0.25)

    def drag(self, start, end, steps: int = 12):
        self.xdo("mousemove", "--sync", str(int(start[0])), str(int(start[1])))
        time.sleep(0.1)
        self.xdo("mousedown", "1")
        for k in range(1, steps + 1):
            x = start[0] + (end[0] - start[0]) * k / steps
            y = start[1] + (end[1] - start[1]) * k / steps
            self.xdo("mousemove", str(int(x)), str(int(y)))
            time.sleep(0.03)
        self.xdo("mouseup", "1")
        time.sleep(0.3)

    # -- the screen ------------------------------------------------------------------
    def screenshot(self, path: Path):
        """The whole screen as a PNG at ``path``, and as an RGB array."""
        import cv2

        code = ("import sys\nfrom PySide6.QtGui import QGuiApplication\n"
                "app = QGuiApplication(sys.argv[:1])\n"
                "app.primaryScreen().grabWindow(0).save(sys.argv[1])\n")
        subprocess.run([sys.executable, "-c", code, str(path)], env=self.env, check=True,
                       timeout=60, capture_output=True)
        return cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)


def centre(rect) -> tuple[float, float]:
    x, y, w, h = rect
    return x + w / 2, y + h / 2
