"""Background workers: video frames and avatar images, off the UI thread.

While any worker runs, Python's cyclic garbage collector runs on the UI
thread only (pyqtgraph's GarbageCollector: automatic collection off, a
timer collecting): a collection that starts on a worker thread and frees
widgets of the UI thread deadlocked with the UI thread's own deletions
(seen in the test suite: ~QObject waiting on a Qt mutex on one thread,
on the interpreter lock on the other).

Each worker owns its resource on its own thread (a HeadRenderer's GL
context belongs to the thread that made it) and serves the latest request
only: while it is busy, newer requests replace older ones, so a burst of
fader moves or seeks never queues up. Results come back as Qt signals,
queued to the UI thread, with the time the request was made.

The avatar is drawn from its lighter mesh while poses come in quick
succession (faders moving, playback) and at full detail once the pose has
held still for ``SETTLE_S``. Its renderer runs in a child process
(``viewer.remote``): in this one, its Python held the interpreter lock the
UI thread needs between its Qt calls.
"""

from __future__ import annotations

import gc
import threading
import time

from PySide6.QtCore import QObject, Signal

from exertion.annotator.images import fit, to_qimage
from exertion.errors import ExertionError
from exertion.latest import IDLE, Latest
from exertion.priority import NICE, background_thread
from exertion.viewer.remote import RemoteRenderer
from exertion.viewer.render import HeadRenderer, RenderError


def _say(e: Exception) -> str:
    """One line: the project's errors are written for the user as they are."""
    return str(e) if isinstance(e, ExertionError) else f"{type(e).__name__}: {e}"


class _UiThreadGC:
    """Collection on the UI thread while any worker thread is alive."""

    users = 0
    collector = None

    @classmethod
    def hold(cls) -> None:
        if cls.users == 0:
            from pyqtgraph.util.garbage_collector import GarbageCollector

            cls.collector = GarbageCollector(interval=1.0)      # disables automatic gc
        cls.users += 1

    @classmethod
    def release(cls) -> None:
        cls.users = max(cls.users - 1, 0)
        if cls.users == 0 and cls.collector is not None:
            cls.collector.timer.stop()
            cls.collector = None
            gc.enable()
            gc.collect()


class _LatestWorker(QObject):
    """Runs ``self.work(request)`` on a thread for the newest request."""

    failed = Signal(str)
    idle_after: float | None = None     # call ``idle()`` after this long with nothing asked
    nice = 0                            # feedback runs at the window's priority (priority.py)

    def __init__(self, name: str):
        super().__init__()
        self._box = Latest()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._held = False                  # holding collection on the UI thread

    def start(self):
        _UiThreadGC.hold()
        self._held = True
        self._thread.start()

    def request(self, req) -> None:
        self._box.put(req)

    def stop(self) -> None:
        self._box.stop()
        self._thread.join(timeout=5)
        if self._held:
            self._held = False
            _UiThreadGC.release()

    def _run(self):
        if self.nice:
            background_thread(self.nice)    # before the GL context, decoder start threads
        try:
            self.setup()
        except Exception as e:  # reported, never a silent dead thread
            self.failed.emit(_say(e))
            return
        try:
            while (req := self._box.take(self.idle_after)) is not None:
                try:
                    self.idle() if req is IDLE else self.work(req)
                except Exception as e:
                    self.failed.emit(_say(e))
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
RESTARTS = 3         # a renderer process that stopped is started again this often


class AvatarWorker(_LatestWorker):
    """Renders the avatar for the requested channel values: in a child
    process (``in_process=False``, the default) or on this worker's thread."""

    ready = Signal(object, float)  # RGB image, request time (NaN: a settled pose redrawn)
    options: dict = {}             # more HeadRenderer options (the bench's baseline)
    in_process = False             # the renderer on this thread (the bench's baseline)
    render_nice = 0                # the renderer process's nice (a bench's baseline lowers it)

    def __init__(self, head, size: int = 512, size_of=None, in_process: bool | None = None):
        super().__init__("avatar-worker")
        self.head = head
        self.size = size
        self.size_of = size_of
        if in_process is not None:
            self.in_process = in_process
        self.renderer = None
        self._last_asked = float("-inf")
        self._pose = None                      # the values last drawn
        self._restarts = RESTARTS
        self._next_head = None
        self._head_lock = threading.Lock()

    def _renderer(self, head):
        if self.in_process:
            return HeadRenderer(head, self.size, self.size, samples=0, light_scale=LIGHT_SCALE,
                                **self.options)
        return RemoteRenderer(head, self.size, self.size, nice=self.render_nice, samples=0,
                              light_scale=LIGHT_SCALE, **self.options)

    def setup(self):
        self.renderer = self._renderer(self.head)

    def set_head(self, head) -> None:
        """Draw ``head`` from the next request on (its renderer is made on
        this worker's thread, or in its process)."""
        with self._head_lock:
            self._next_head = head

    def _swap_head(self) -> None:
        with self._head_lock:
            head, self._next_head = self._next_head, None
        if head is None:
            return
        if isinstance(self.renderer, RemoteRenderer) and self.renderer.alive:
            self.renderer.set_head(head)            # the same process builds it
        else:
            renderer = self._renderer(head)
            self.renderer.close()
            self.renderer = renderer
        self.head = head

    def teardown(self):
        if self.renderer is not None:
            self.renderer.close()

    def stop(self) -> None:
        """As the other workers; a renderer process that hangs (the thread
        still waiting on it) is ended."""
        self._box.stop()
        self._thread.join(timeout=5)
        if self._thread.is_alive() and isinstance(self.renderer, RemoteRenderer):
            self.renderer.kill()
            self._thread.join(timeout=5)

    def request(self, req) -> None:
        """``req`` is (channel values, when they changed). A change soon after
        the one before is quick, by when the changes were made, not when this
        thread gets to them: on a loaded machine that draws slowly, a burst
        of changes must not pass for stillness."""
        values, asked = req
        quick = asked - self._last_asked < SETTLE_S
        self._last_asked = asked
        super().request((values, asked, quick))

    def _revive(self) -> None:
        """A renderer process that stopped (a crash in the GL driver, killed
        for memory) is started again: the failed image was reported once."""
        r = self.renderer
        if isinstance(r, RemoteRenderer) and not r.alive and self._restarts > 0:
            self._restarts -= 1
            r.close()
            self.renderer = self._renderer(self.head)

    def work(self, req):
        values, asked, quick = req
        self._revive()
        self._swap_head()
        if quick:
            self.renderer.set_light_scale(self._light_scale())
        self.renderer.set_detail("light" if quick else "full")
        self.idle_after = SETTLE_S if quick else None
        self._pose = values
        self._show(self._render(values), asked)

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
        self._revive()
        self.renderer.set_detail("full")
        self._show(self._render(self._pose), float("nan"))   # not an answer to a change

    def _render(self, values):
        try:
            return self.renderer.render(values)
        except RenderError as e:
            r = self.renderer
            if isinstance(r, RemoteRenderer) and not r.alive and self._restarts > 0:
                raise RenderError(f"{e}; it is started again for the next pose") from None
            raise

    def _show(self, img, asked):
        if self.size_of is not None:
            img = to_qimage(fit(img, self.size_of()))
        self.ready.emit(img, asked)


def now() -> float:
    return time.perf_counter()


class TaskWorker(_LatestWorker):
    """Runs a job given as a function off the UI thread (a refit of the
    proposals: seconds of numpy), at background priority; ``done`` brings
    its result back. Started on first use."""

    done = Signal(object)
    nice = NICE

    def __init__(self, name: str):
        super().__init__(name)
        self.busy = False
        self.started = False

    def run(self, fn) -> bool:
        """False while a job runs (one at a time)."""
        if self.busy:
            return False
        if not self.started:
            self.started = True
            self.start()
        self.busy = True
        self.request(fn)
        return True

    def work(self, fn):
        try:
            self.done.emit(fn())
        finally:
            self.busy = False

    def stop(self) -> None:
        if self.started:
            super().stop()
