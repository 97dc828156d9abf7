"""A real process keys continuously and is killed with SIGKILL at random
moments: reopening loses at most the last edit and never finds an
unreadable file."""

import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from exertion import Annotation
from exertion.editor import Editor
from exertion.io.annotation_file import read_annotation
from exertion.io.session_file import load_session
from exertion.io.store import AnnotationStore
from helpers import make_session
from keying_child import apply_edit

CHILD = Path(__file__).with_name("keying_child.py")


def _state(a):
    return {k: (tr.times.tolist(), tr.values.tolist()) for k, tr in a.tracks.items()}


def _expected(seed, count):
    e = Editor(Annotation("killer", frame_rate=30.0))
    states = [_state(e.annotation)]
    for n in range(count):
        apply_edit(e, seed, n)
        states.append(_state(e.annotation))
    return states


@pytest.mark.skipif(sys.platform == "win32", reason="SIGKILL is POSIX")
@pytest.mark.timeout(300)
def test_sigkill_loses_at_most_the_last_edit(tmp_path):
    rng = random.Random(20261212)
    trials = 24
    acked_total = 0
    for trial in range(trials):
        folder = make_session(tmp_path / f"s{trial}")
        child = subprocess.Popen([sys.executable, str(CHILD), str(folder), str(trial)],
                                 stdout=subprocess.PIPE, text=True, bufsize=1)
        first = child.stdout.readline()
        assert first.startswith("applied"), first
        time.sleep(rng.uniform(0.02, 0.5))
        child.send_signal(signal.SIGKILL)
        out = first + child.stdout.read()
        child.wait()
        acked = [int(line.split()[1]) for line in out.splitlines()
                 if line.startswith("applied ") and line.split()[1].isdigit()]
        applied = acked[-1] + 1  # edits 0..last acked are certainly applied
        acked_total += applied

        session = load_session(folder)
        # the saved file is never unreadable, whenever the kill came
        read_annotation(session.annotation_path("killer"), session.channels, 30.0)
        store = AnnotationStore.open(session, "killer", frame_rate=30.0)
        got = _state(store.annotation)
        store.close()
        states = _expected(trial, applied + 1)
        # all acknowledged edits are there; the one in flight may or may not be
        assert got in (states[applied], states[applied + 1]), (
            f"trial {trial}: state after reopening matches neither {applied} nor "
            f"{applied + 1} edits")
    assert acked_total > trials * 20  # the child really keyed between kills
