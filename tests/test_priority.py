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
