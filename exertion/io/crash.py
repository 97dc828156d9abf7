"""Crash reports: what an unforeseen failure leaves for the user to send.

The command line and the annotator print one line naming the report; the
report holds the version, the command line and the traceback.
"""

from __future__ import annotations

import os
import platform
import shlex
import sys
import time
import traceback
from pathlib import Path

import platformdirs

from exertion._version import __version__
from exertion.io.atomic import atomic_write_text


def crash_folder() -> Path:
    return Path(platformdirs.user_state_dir("exertion")) / "crashes"


def write_crash_report(exc: BaseException, argv: list[str]) -> Path:
    """Write a report of ``exc`` in the user's state folder; its path."""
    folder = crash_folder()
    folder.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = folder / f"crash-{stamp}-{os.getpid()}.txt"
    text = (f"exertion {__version__}\n"
            f"python {sys.version.split()[0]} on {platform.platform()}\n"
            f"time {time.strftime('%Y-%m-%d %H:%M:%S %z')}\n"
            f"command: {shlex.join(['exertion', *argv])}\n\n"
            + "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))
    atomic_write_text(path, text)
    return path


def one_line(exc: BaseException) -> str:
    """``Type: first line of the message``."""
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0]}" if msg else type(exc).__name__
