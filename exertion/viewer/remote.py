"""A HeadRenderer in a process of its own, for the annotator's avatar.

pyrender and PyOpenGL run a lot of Python for each image, and in the
annotator's process that Python holds the interpreter lock the UI thread
needs: each of the hundreds of Qt calls a timeline repaint makes hands the
lock over, and winning it back from a busy renderer costs up to a switch
interval, so a 10 ms repaint took 35 ms while the avatar was drawn. In a
child process the renderer has its own interpreter; the parent's avatar
thread only sends channel values and waits (holding no lock) for the image,
which comes back through shared memory.

The child is ``python -m exertion.viewer.remote`` (not multiprocessing's
spawn, which would import the parent's main module in the child first: for
the ``exertion`` command, its whole command line, 3 s). Requests and
replies are framed pickles over the child's stdin and stdout, between this
process and its own child only (never a file). The child ends when its
parent does (its stdin closes, also when the parent is killed), ignores
Ctrl+C (the parent handles it) and runs at the window's priority: it is the
feedback the annotator waits for (exertion/priority.py). Its stray prints go
to stderr.
"""

from __future__ import annotations

import os
import pickle
import signal
import struct
import subprocess
import sys
import threading
from multiprocessing.shared_memory import SharedMemory
from pathlib import Path

import numpy as np

from exertion.priority import background_thread
from exertion.viewer.render import RenderError


def _describe(e: BaseException) -> str:
    return str(e) if isinstance(e, RenderError) else f"{type(e).__name__}: {e}"


def _attach(name: str) -> SharedMemory:
    """The parent's block, left to the parent to remove (before Python 3.13
    attaching registers it with this process's resource tracker, which
    would remove it when this process ends)."""
    try:
        return SharedMemory(name, track=False)
    except TypeError:                       # Python < 3.13
        from multiprocessing import resource_tracker

        shm = SharedMemory(name)
        resource_tracker.unregister(shm._name, "shared_memory")
        return shm


_HEADER = struct.Struct(">Q")


def _send(stream, message) -> None:
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _receive(stream):
    """The next message; EOFError when the other end has closed."""
    head = stream.read(_HEADER.size)
    if len(head) < _HEADER.size:
        raise EOFError
    n, = _HEADER.unpack(head)
    data = stream.read(n)
    if len(data) < n:
        raise EOFError
    return pickle.loads(data)


def _serve(inbox, outbox) -> None:
    """The child: make the renderer, then answer requests until told to
    stop or the parent goes."""
    from exertion.viewer.render import HeadRenderer

    head, width, height, options, shm_name = _receive(inbox)
    shm = _attach(shm_name)
    renderer = None
    try:
        try:
            renderer = HeadRenderer(head, width, height, **options)
        except Exception as e:
            _send(outbox, ("error", _describe(e)))
            return
        _send(outbox, ("ready",))
        while True:
            op, *args = _receive(inbox)
            if op == "stop":
                return
            try:
                if op == "head":
                    new = HeadRenderer(args[0], width, height, **options)
                    renderer.close()
                    renderer = new
                    _send(outbox, ("ready",))
                elif op == "render":
                    channels, detail, light_scale = args
                    renderer.set_light_scale(light_scale)
                    renderer.set_detail(detail)
                    img = renderer.render(channels)
                    np.ndarray(img.shape, np.uint8, shm.buf)[...] = img
                    _send(outbox, ("image", img.shape))
                else:
                    _send(outbox, ("error", f"unknown request {op!r}"))
            except Exception as e:          # reported; the renderer serves on
                _send(outbox, ("error", _describe(e)))
    except (EOFError, OSError):             # the parent has gone
        return
    finally:
        if renderer is not None:
            renderer.close()
        shm.close()


def main() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # the avatar is the feedback the annotator waits for: the renderer keeps
    # the window's priority (exertion/priority.py) unless told otherwise
    nice = int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1].isdigit() else 0
    if nice:
        background_thread(nice)     # before Mesa starts its threads: they inherit it
    inbox = os.fdopen(os.dup(sys.stdin.fileno()), "rb")
    outbox = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())   # stray prints: not into the replies
    _serve(inbox, outbox)


class RemoteRenderer:
    """The HeadRenderer calls the avatar makes (``render``, ``set_detail``,
    ``set_light_scale``, ``set_head``, ``close``), served by a child process.

    Raises RenderError when the child cannot render (no offscreen OpenGL,
    a bad head) or has stopped; a request that fails leaves it serving.
    Used by one thread at a time.
    """

    def __init__(self, head, width: int = 512, height: int = 512, nice: int = 0, **options):
        self.width, self.height = width, height
        self.head = head
        self.detail = "full"
        self.light_scale = float(options.get("light_scale", 1.0))
        self._shm = SharedMemory(create=True, size=max(width * height * 3, 1))
        root = str(Path(__file__).resolve().parents[2])   # this exertion, whatever sys.path says
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [root, *filter(None, [os.environ.get("PYTHONPATH")])]))
        try:
            self._proc = subprocess.Popen([sys.executable, "-m", "exertion.viewer.remote",
                                           str(int(nice))],
                                          stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                          env=env)
        except OSError as e:
            self._release()
            raise RenderError(f"cannot start the avatar's renderer process ({e})") from None
        self._lock = threading.Lock()
        try:
            self._ask(head, width, height, options, self._shm.name)
        except RenderError:
            self.close()
            raise

    @property
    def pid(self) -> int:
        return self._proc.pid

    def _stopped(self) -> RenderError:
        try:
            code = self._proc.wait(1.0)
        except subprocess.TimeoutExpired:
            code = None
        return RenderError(f"the avatar's renderer stopped (exit code {code})")

    def _ask(self, *request):
        """Send ``request``, return the child's reply; RenderError for its
        error or its end."""
        with self._lock:
            try:
                _send(self._proc.stdin, request)
                reply = _receive(self._proc.stdout)
            except (EOFError, OSError, ValueError):
                raise self._stopped() from None
        if reply[0] == "error":
            raise RenderError(reply[1])
        return reply

    @property
    def alive(self) -> bool:
        return self._proc.poll() is None

    def set_detail(self, detail: str) -> None:
        if detail not in ("full", "light"):
            raise ValueError(f"detail is 'full' or 'light', not {detail!r}")
        self.detail = detail

    def set_light_scale(self, scale: float) -> None:
        self.light_scale = float(scale)

    def set_head(self, head) -> None:
        """Draw ``head`` from now on (the child builds its renderer)."""
        self._ask("head", head)
        self.head = head

    def render(self, channels: dict[str, float] | None = None) -> np.ndarray:
        """The image (a copy: the next one is written over the shared block)."""
        _, shape = self._ask("render", channels, self.detail, self.light_scale)
        return np.ndarray(shape, np.uint8, self._shm.buf).copy()

    def close(self) -> None:
        if self.alive:
            try:
                _send(self._proc.stdin, ("stop",))
            except (OSError, ValueError):
                pass
            try:
                self._proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self.kill()
        self._release()

    def kill(self) -> None:
        """End the child now (a request waiting on it gets RenderError)."""
        self._proc.kill()
        try:
            self._proc.wait(2.0)
        except subprocess.TimeoutExpired:
            pass

    def _release(self) -> None:
        proc = getattr(self, "_proc", None)
        if proc is not None:
            for stream in (proc.stdin, proc.stdout):
                try:
                    stream.close()
                except OSError:
                    pass
        if self._shm is not None:
            self._shm.close()
            self._shm.unlink()
            self._shm = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


if __name__ == "__main__":
    main()
