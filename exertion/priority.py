"""Worker threads yield the CPU to the UI thread.

On two cores the avatar's software renderer (its own raster threads),
video decoding and prefetching can keep every core busy, and the UI thread
then waits its turn however little it has to do. On Linux a thread has
its own nice value, and the threads it starts (Mesa's, FFmpeg's) inherit
it, so a worker that lowers its priority first lowers theirs too.
Elsewhere this does nothing.
"""

from __future__ import annotations

import os
import threading

NICE = 10   # at 5, a seek's UI work under Xvfb still waited ~10-20 ms of its 50 for a core


def background_thread(nice: int = NICE) -> bool:
    """Lower the calling thread's priority by ``nice``; False where the
    system has no per-thread priority."""
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + nice)
        return True
    except (AttributeError, OSError):
        return False
