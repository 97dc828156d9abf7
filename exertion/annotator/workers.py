"""Background workers: video frames and avatar images, off the UI thread.

Each worker owns its resource on its own thread (a HeadRenderer's GL
context belongs to the thread that made it) and serves the latest request
only: while it is busy, newer requests replace older ones, so a burst of
fader moves or seeks never queues up. Results come back as Qt signals,
queued to the UI thread, with the time the request was made.

The avatar is drawn from its lighter mesh while poses come in quick
succession (faders moving, playback) and at full detail once the pose has
held still for ``SETTLE_S``.
"""

from __future__ import annotations

import threading
import time

from PySide6.QtCore import QObject, Signal

from exertion.annotator.images import fit, to_qimage
from exertion.latest import IDLE, Latest
from exertion.priority import background_thread
from exertion.viewer.render import HeadRenderer


class _LatestWorker(QObject):
    """Runs ``self.work(request)`` on a thread for the newest request."""

    failed = Signal(str)
    idle_after: float | None = None     # call ``idle()`` after this long with nothing asked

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
        background_thread()         # before the GL context and decoder start their threads
        try:
            self.setup()
        except Exception as e:  # reported, never a silent dead thread
            self.failed.emit(f"{type(e).__name__}: {e}")
            return
        try:
            while (req := self._box.take(self.idle_after)) is not None:
                try:
                    self.idle() if req is IDLE else self.work(req)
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

    def idle(self):
        pass


class FrameWorker(_LatestWorker):
    """Decodes the requested video frame; prefetches in the playing direction."""

    ready = Signal(int, object, float)  # frame index, RGB image, request time

    def __init__(self, source, size_of=None):
        super().__init__("frame-worker")
        self.source = source
        self.size_of = size_of  # () -> (w, h) the image is shown at

    def work(self, req):
        index, direction, asked, *which = req
        source = which[0] if which else self.source     # another camera of the session
        img = source.frame(index)
        if self.size_of is not None:
            img = to_qimage(fit(img, self.size_of()))
        self.ready.emit(index, img, asked)
        source.hint(index, direction)


SETTLE_S = 0.15      # a pose held this long is drawn at full detail
LIGHT_SCALE = 0.75   # while the pose moves: 0.56x the pixels of what is shown, scaled up


class AvatarWorker(_LatestWorker):
    """Renders the avatar for the requested channel values."""

    ready = Signal(object, float)  # RGB image, request time (NaN: a settled pose redrawn)

    def __init__(self, head, size: int = 512, size_of=None):
        super().__init__("avatar-worker")
        self.head = head
        self.size = size
        self.size_of = size_of
        self.renderer = None
        self._last_asked = float("-inf")
        self._next_head = None
        self._head_lock = threading.Lock()

    def _renderer(self, head) -> HeadRenderer:
        return HeadRenderer(head, self.size, self.size, samples=0, light_scale=LIGHT_SCALE)

    def setup(self):
        self.renderer = self._renderer(self.head)

    def set_head(self, head) -> None:
        """Draw ``head`` from the next request on (its renderer is made on
        this worker's thread, which owns the GL context)."""
        with self._head_lock:
            self._next_head = head

    def _swap_head(self) -> None:
        with self._head_lock:
            head, self._next_head = self._next_head, None
        if head is None:
            return
        renderer = self._renderer(head)
        self.renderer.close()
        self.renderer, self.head = renderer, head

    def teardown(self):
        if self.renderer is not None:
            self.renderer.close()

    def request(self, req) -> None:
        """``req`` is (channel values, when they changed). A change soon after
        the one before is quick, by when the changes were made, not when this
        thread gets to them: on a loaded machine that draws slowly, a burst
        of changes must not pass for stillness."""
        values, asked = req
        quick = asked - self._last_asked < SETTLE_S
        self._last_asked = asked
        super().request((values, asked, quick))

    def work(self, req):
        values, asked, quick = req
        self._swap_head()
        if quick:
            self.renderer.set_light_scale(self._light_scale())
        self.renderer.set_detail("light" if quick else "full")
        self.idle_after = SETTLE_S if quick else None
        self._show(self.renderer.render(values), asked)

    def _light_scale(self) -> float:
        """LIGHT_SCALE of what the view shows: a view smaller than the
        image (the full detail is drawn larger and shrunk, which smooths its
        edges) gets a light image 0.75 of its own size, not the image's."""
        if self.size_of is None:
            return LIGHT_SCALE
        shown = min(self.size_of())
        return LIGHT_SCALE * min(1.0, shown / self.size)

    def idle(self):
        """The pose held still: draw it again at full detail."""
        self.idle_after = None
        self.renderer.set_detail("full")
        self._show(self.renderer.render(), float("nan"))   # not an answer to a change

    def _show(self, img, asked):
        if self.size_of is not None:
            img = to_qimage(fit(img, self.size_of()))
        self.ready.emit(img, asked)


def now() -> float:
    return time.perf_counter()
