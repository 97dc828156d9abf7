"""Background workers: video frames and avatar images, off the UI thread.

Each worker owns its resource on its own thread (a HeadRenderer's GL
context belongs to the thread that made it) and serves the latest request
only: while it is busy, newer requests replace older ones, so a burst of
fader moves or seeks never queues up. Results come back as Qt signals,
queued to the UI thread, with the time the request was made.
"""

from __future__ import annotations

import threading
import time

from PySide6.QtCore import QObject, Signal

from exertion.annotator.images import fit, to_qimage
from exertion.latest import Latest
from exertion.viewer.render import HeadRenderer


class _LatestWorker(QObject):
    """Runs ``self.work(request)`` on a thread for the newest request."""

    failed = Signal(str)

    def __init__(self, name: str):
        super().__init__()
        self._box = Latest()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self):
        self._thread.start()

    def request(self, req) -> None:
        self._box.put(req)

    def stop(self) -> None:
        self._box.stop()
        self._thread.join(timeout=5)

    def _run(self):
        try:
            self.setup()
        except Exception as e:  # reported, never a silent dead thread
            self.failed.emit(f"{type(e).__name__}: {e}")
            return
        try:
            while (req := self._box.take()) is not None:
                try:
                    self.work(req)
                except Exception as e:
                    self.failed.emit(f"{type(e).__name__}: {e}")
        finally:
            self.teardown()

    def setup(self):
        pass

    def teardown(self):
        pass

    def work(self, req):
        raise NotImplementedError


class FrameWorker(_LatestWorker):
    """Decodes the requested video frame; prefetches in the playing direction."""

    ready = Signal(int, object, float)  # frame index, RGB image, request time

    def __init__(self, source, size_of=None):
        super().__init__("frame-worker")
        self.source = source
        self.size_of = size_of  # () -> (w, h) the image is shown at

    def work(self, req):
        index, direction, asked = req
        img = self.source.frame(index)
        if self.size_of is not None:
            img = to_qimage(fit(img, self.size_of()))
        self.ready.emit(index, img, asked)
        self.source.hint(index, direction)


class AvatarWorker(_LatestWorker):
    """Renders the avatar for the requested channel values."""

    ready = Signal(object, float)  # RGB image, request time

    def __init__(self, head, size: int = 512, size_of=None):
        super().__init__("avatar-worker")
        self.head = head
        self.size = size
        self.size_of = size_of
        self.renderer = None

    def setup(self):
        self.renderer = HeadRenderer(self.head, self.size, self.size, samples=0)

    def teardown(self):
        if self.renderer is not None:
            self.renderer.close()

    def work(self, req):
        values, asked = req
        img = self.renderer.render(values)
        if self.size_of is not None:
            img = to_qimage(fit(img, self.size_of()))
        self.ready.emit(img, asked)


def now() -> float:
    return time.perf_counter()
