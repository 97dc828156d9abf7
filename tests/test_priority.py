import os
import sys
import threading

import pytest

from exertion.priority import NICE, background_thread


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="per-thread nice is Linux's")
def test_a_worker_lowers_its_own_priority_and_its_childrens_not_the_ui_threads():
    main = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    seen = {}

    def child():
        seen["child"] = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())

    def worker():
        seen["ok"] = background_thread()
        seen["worker"] = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
        t = threading.Thread(target=child)       # as Mesa's and FFmpeg's threads are made
        t.start()
        t.join()

    t = threading.Thread(target=worker)
    t.start()
    t.join()
    assert seen["ok"]
    assert seen["worker"] == min(main + NICE, 19)
    assert seen["child"] == seen["worker"]
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == main


def _thread_nices(pid: int, named: str = "") -> list[int]:
    """The nice value of every thread of process ``pid`` that renders (its
    own and Mesa's llvmpipe threads; not Mesa's shader-cache writer, which
    Mesa itself runs at the lowest priority)."""
    out = []
    for tid in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{tid}/comm") as f:
            comm = f.read()
            if "disk$" in comm or named not in comm:
                continue
        out.append(os.getpriority(os.PRIO_PROCESS, int(tid)))
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="per-thread nice is Linux's")
def test_the_avatar_renderer_runs_at_the_windows_priority_and_a_baseline_can_lower_it():
    """The renderer is the feedback the annotator waits for: a program busy
    at normal priority must not starve it (exertion/priority.py)."""
    from exertion.viewer.procedural import build_head
    from exertion.viewer.remote import RemoteRenderer

    ours = os.getpriority(os.PRIO_PROCESS, 0)
    head = build_head()
    r = RemoteRenderer(head, 64, 64, samples=0)
    try:
        assert r.render({}).shape == (64, 64, 3)        # its GL threads have started
        assert set(_thread_nices(r.pid)) == {ours}
        assert _thread_nices(r.pid, "llvmpipe")          # Mesa's raster threads among them
    finally:
        r.close()
    low = RemoteRenderer(head, 64, 64, nice=NICE, samples=0)
    try:
        low.render({})
        assert set(_thread_nices(low.pid, "llvmpipe")) == {min(ours + NICE, 19)}
    finally:
        low.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="per-thread nice is Linux's")
def test_autosave_runs_below_the_window(tmp_path, monkeypatch):
    """Nobody waits for the autosave: it takes what the window leaves."""
    import shutil

    from conftest import SAMPLES
    from exertion.io import store as store_mod
    from exertion.io.store import AnnotationStore
    from exertion.io.session_file import load_session

    seen = []
    real = store_mod.atomic_write_text

    def spy(path, text):
        seen.append(os.getpriority(os.PRIO_PROCESS, threading.get_native_id()))
        return real(path, text)

    monkeypatch.setattr(store_mod, "atomic_write_text", spy)
    d = tmp_path / "s"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    s = AnnotationStore.open(load_session(d), "alice")
    try:
        s.editor.set_key("mouth_stretch", 1.0, 0.5)
        s.save_in_background()
        s.wait_for_save()
    finally:
        s.close()
    ours = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    assert seen and all(n == min(ours + NICE, 19) for n in seen)
