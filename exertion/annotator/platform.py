"""Can Qt open a window on this display? Asked before Qt is, because Qt's
answer to a missing xcb library is an abort with a page of text.

On Linux with a display, Qt's xcb platform plugin needs X libraries that
minimal systems lack (``libxcb-cursor0`` is loaded at run time, so ``ldd``
does not show it). Each missing library is named with the Debian/Ubuntu
package that holds it.
"""

from __future__ import annotations

import ctypes
import os
import re
import subprocess
import sys
from pathlib import Path

from exertion.errors import ExertionError

RUNTIME_LIBS = ("libxcb-cursor.so.0",)   # dlopened by Qt 6.5+, invisible to ldd


class DisplayError(ExertionError):
    """Qt cannot open a window on the display it was given."""


def debian_package(soname: str) -> str:
    """``libxcb-icccm.so.4`` -> ``libxcb-icccm4``; ``libxkbcommon-x11.so.0``
    -> ``libxkbcommon-x11-0`` (Debian's naming of shared-library packages)."""
    m = re.match(r"^(.*?)\.so\.(\d+)", soname)
    if not m:
        return soname
    base, ver = m.group(1).lower(), m.group(2)
    return f"{base}{'-' if base[-1].isdigit() else ''}{ver}"


def xcb_plugin() -> Path | None:
    try:
        import PySide6
    except ImportError:
        return None
    p = Path(PySide6.__file__).parent / "Qt" / "plugins" / "platforms" / "libqxcb.so"
    return p if p.is_file() else None


def missing_xcb_libraries(plugin: Path | None = None) -> list[str]:
    """The shared libraries Qt's xcb plugin needs and cannot find."""
    plugin = plugin or xcb_plugin()
    if plugin is None:
        return []
    missing: list[str] = []
    try:
        out = subprocess.run(["ldd", str(plugin)], capture_output=True, text=True,
                             timeout=20).stdout
    except (OSError, subprocess.SubprocessError):
        out = ""
    for line in out.splitlines():
        m = re.match(r"\s*(\S+)\s*=>\s*not found", line)
        if m and m.group(1) not in missing:
            missing.append(m.group(1))
    for lib in RUNTIME_LIBS:
        try:
            ctypes.CDLL(lib)
        except OSError:
            if lib not in missing:
                missing.append(lib)
    return missing


def can_connect(display: str) -> bool:
    """Whether an X server answers on ``display`` (libxcb's own connect)."""
    try:
        xcb = ctypes.CDLL("libxcb.so.1")
    except OSError:
        return True   # no libxcb: the missing-library check names it
    xcb.xcb_connect.restype = ctypes.c_void_p
    xcb.xcb_connect.argtypes = [ctypes.c_char_p, ctypes.POINTER(ctypes.c_int)]
    xcb.xcb_connection_has_error.argtypes = [ctypes.c_void_p]
    xcb.xcb_disconnect.argtypes = [ctypes.c_void_p]
    conn = xcb.xcb_connect(display.encode(), None)
    try:
        return conn is not None and xcb.xcb_connection_has_error(conn) == 0
    finally:
        if conn:
            xcb.xcb_disconnect(conn)


def check_display() -> None:
    """Raise DisplayError, in one line, when Qt's xcb platform would abort."""
    if not sys.platform.startswith("linux"):
        return
    wanted = os.environ.get("QT_QPA_PLATFORM", "")
    display = os.environ.get("DISPLAY", "")
    if (wanted and not wanted.startswith("xcb")) or not display:
        return
    if not wanted and os.environ.get("WAYLAND_DISPLAY"):
        return
    missing = missing_xcb_libraries()
    if missing:
        pkgs = " ".join(dict.fromkeys(debian_package(m) for m in missing))
        raise DisplayError(f"Qt cannot open a window on display {display}: missing "
                           f"{', '.join(missing)} (Debian/Ubuntu: sudo apt-get install {pkgs})")
    if not can_connect(display):
        raise DisplayError(f"Qt cannot open a window on display {display}: no X server "
                           "answers there (unset DISPLAY to run offscreen)")
