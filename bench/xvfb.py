"""The displays a window bench measures on: offscreen, and a real X window
(Xvfb with Qt's xcb platform) where Xvfb is installed."""

import contextlib
import shutil
import subprocess
import time


@contextlib.contextmanager
def displays(env: dict, display: str = ":77"):
    """Yields [(name, env)]: offscreen, then Xvfb's; Xvfb is stopped after."""
    out = [("offscreen", dict(env, QT_QPA_PLATFORM="offscreen"))]
    xvfb = shutil.which("Xvfb")
    proc = None
    if xvfb:
        proc = subprocess.Popen([xvfb, display, "-screen", "0", "1366x768x24"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(1)
        out.append(("Xvfb (xcb)", dict(env, QT_QPA_PLATFORM="xcb", DISPLAY=display)))
    else:
        print("(Xvfb not installed: offscreen only)")
    try:
        yield out
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait(timeout=5)
