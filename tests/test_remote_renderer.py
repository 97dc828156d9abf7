"""The avatar's renderer in a child process (viewer/remote.py): the same
pictures as in this process, errors as one line, and a child that never
outlives its parent or loses the avatar for good."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from exertion.viewer.procedural import build_head
from exertion.viewer.remote import RemoteRenderer
from exertion.viewer.render import HeadRenderer, RenderError


@pytest.fixture(scope="module")
def head():
    return build_head()


def _gone(pid: int, within: float = 10.0) -> bool:
    end = time.monotonic() + within
    while time.monotonic() < end:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        try:                             # a child of ours: reap it
            if os.waitpid(pid, os.WNOHANG)[0] == pid:
                return True
        except ChildProcessError:
            pass
        time.sleep(0.05)
    return False


def test_the_child_draws_what_this_process_draws_full_light_and_another_head(head):
    from exertion.viewer.load import default_head

    pose = {"mouth_open": 0.7, "brows": 0.4}
    with RemoteRenderer(head, 96, 96, samples=0, light_scale=0.5) as remote, \
            HeadRenderer(head, 96, 96, samples=0, light_scale=0.5) as local:
        assert remote.pid != os.getpid() and remote.alive
        assert np.array_equal(remote.render(pose), local.render(pose))
        remote.set_detail("light")
        local.set_detail("light")
        light = remote.render({"mouth_open": 0.2})
        assert light.shape == (48, 48, 3)
        assert np.array_equal(light, local.render({"mouth_open": 0.2}))
        remote.set_detail("full")
        again = remote.render()                      # no values: the pose it has
        assert again.shape == (96, 96, 3)
        other = default_head()
        remote.set_head(other)
        assert remote.head is other
        with HeadRenderer(other, 96, 96, samples=0) as o:
            assert np.array_equal(remote.render(pose), o.render(pose))
        with pytest.raises(ValueError, match="'full' or 'light'"):
            remote.set_detail("medium")
        pid = remote.pid
    assert not remote.alive and _gone(pid)


def test_an_error_in_the_child_is_one_line_and_it_serves_on(head):
    with pytest.raises(RenderError, match=r"^TypeError: .*bogus"):
        RemoteRenderer(head, 64, 64, bogus=1)               # made in the child: fails there
    with RemoteRenderer(head, 64, 64, samples=0) as r:
        with pytest.raises(RenderError, match=r"^ValueError"):
            r._ask("render", {"mouth_open": 0.5}, "medium", 1.0)   # refused in the child
        assert r.render({"mouth_open": 0.5}).shape == (64, 64, 3)  # and it still draws


def test_a_killed_child_is_reported_and_the_avatar_comes_back(qtbot, head):
    from exertion.annotator.workers import AvatarWorker

    w = AvatarWorker(head, 64)
    shown, failed = [], []
    w.ready.connect(lambda img, asked: shown.append(img))
    w.failed.connect(failed.append)
    w.start()
    try:
        w.request(({"mouth_open": 0.1}, time.perf_counter()))
        qtbot.waitUntil(lambda: len(shown) == 1, timeout=30000)
        first = w.renderer.pid
        os.kill(first, signal.SIGKILL)
        w.request(({"mouth_open": 0.5}, time.perf_counter() + 1))
        qtbot.waitUntil(lambda: bool(failed), timeout=30000)
        assert failed == ["the avatar's renderer stopped (exit code -9); it is started "
                          "again for the next pose"]
        w.request(({"mouth_open": 0.9}, time.perf_counter() + 2))
        qtbot.waitUntil(lambda: len(shown) >= 2, timeout=30000)
        assert w.renderer.pid != first and w.renderer.alive
    finally:
        w.stop()
    assert not w.renderer.alive


def test_the_child_ends_with_its_parent_even_when_the_parent_is_killed(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(textwrap.dedent("""
        import os, sys, time
        from exertion.viewer.procedural import build_head
        from exertion.viewer.remote import RemoteRenderer

        if __name__ == "__main__":
            r = RemoteRenderer(build_head(), 32, 32, samples=0)
            print(r.pid, flush=True)
            time.sleep(60)
    """))
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
        assert not _gone(child, within=0.2)
        os.kill(child, signal.SIGINT)                  # Ctrl+C reaches the whole group:
        time.sleep(0.5)
        assert not _gone(child, within=0.2)            # the child leaves it to the parent
        parent.kill()
        parent.wait(10)
        assert _gone(child)                            # its pipe closed: it ends
    finally:
        parent.kill()
        parent.wait(10)


def test_closing_the_window_ends_a_renderer_that_hangs(qtbot, head):
    """A child that stops answering (a GL driver that hangs) does not hold
    the window's shutdown: the worker ends it."""
    from exertion.annotator.workers import AvatarWorker

    w = AvatarWorker(head, 64)
    shown = []
    w.ready.connect(lambda img, asked: shown.append(img))
    w.start()
    w.request(({"mouth_open": 0.1}, time.perf_counter()))
    qtbot.waitUntil(lambda: len(shown) == 1, timeout=30000)
    pid = w.renderer.pid
    os.kill(pid, signal.SIGSTOP)                   # hangs: never answers
    w.request(({"mouth_open": 0.5}, time.perf_counter() + 1))
    time.sleep(0.3)
    t = time.monotonic()
    w.stop()
    assert time.monotonic() - t < 15
    assert not w._thread.is_alive() and not w.renderer.alive and _gone(pid)
