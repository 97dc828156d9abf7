"""Background work yields the CPU to what the person is waiting for.

Two kinds of work run beside the UI thread. Feedback: the avatar's
renderer (a process of its own) and the video frame at the playhead; the
annotator watches them answer each fader move and key press, so they run
at the window's own priority. A renderer at a lower priority than the
window starves as soon as any ordinary program (a browser tab, a compile,
an export) keeps a core busy: the avatar then answers a key press in half
a second. Background: decoding ahead, proxies, autosave, the beep search,
face landmarks; nobody waits for them, so they take what is left.

On Linux a thread has its own nice value, and the threads it starts
(Mesa's, FFmpeg's) inherit it, so a worker that lowers its priority first
lowers theirs too. Elsewhere this does nothing.
"""

from __future__ import annotations

import os
import threading

NICE = 10   # background work: at 5, a seek's UI work still waited for a core


def background_thread(nice: int = NICE) -> bool:
    """Lower the calling thread's priority by ``nice`` (background work only,
    never the feedback the person waits for); False where the system has no
    per-thread priority."""
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + nice)
        return True
    except (AttributeError, OSError):
        return False
