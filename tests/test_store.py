import json
import os
import socket
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from exertion.errors import LockedError
from exertion.io.journal import read_journal
from exertion.io.session_file import load_session
from exertion.io.store import AnnotationStore
from helpers import make_session


@pytest.fixture
def session(tmp_path):
    return load_session(make_session(tmp_path / "s"))


def _keys(store, ch="brows"):
    tr = store.annotation.tracks[ch]
    return list(zip(tr.times.tolist(), tr.values.tolist()))


def test_new_annotator_file_is_created_and_saved(session):
    with AnnotationStore.open(session, "alice", frame_rate=30) as store:
        assert session.annotation_path("alice").exists()
        store.editor.set_key("brows", 1.0, 0.5)
        assert store.dirty
    assert session.annotators() == ["alice"]
    with AnnotationStore.open(session, "alice", frame_rate=30) as store:
        assert _keys(store) == [(1.0, 0.5)]
        assert store.recovery.messages() == []


def test_edits_are_journaled_before_save_and_replayed_after_a_crash(session):
    store = AnnotationStore.open(session, "alice", frame_rate=30, autosave_s=1e9)
    store.editor.set_key("brows", 1.0, 0.5)
    store.editor.write_run("mouth_open", [2.0, 2.1, 2.2], [0.1, 0.2, 0.3])
    store.editor.undo()
    store.editor.set_key("brows", 1.5, 0.9)
    contents = read_journal(store.journal_path)
    assert [e.op for e in contents.entries] == ["do", "do", "undo", "do"]
    expected = _keys(store)
    # simulate a crash: nothing saved, lock and fd dropped without cleanup
    store.journal.close()
    store.lock._file.close()
    again = AnnotationStore.open(session, "alice", frame_rate=30)
    assert _keys(again) == expected == [(1.0, 0.5), (1.5, 0.9)]
    assert len(again.annotation.tracks["mouth_open"]) == 0
    assert again.recovery.messages()[0] == "recovered 4 unsaved edits from the journal"
    # the replay rebuilt the undo stack: the recovered edits can be undone
    assert again.editor.undo() and _keys(again) == [(1.0, 0.5)]
    again.close()


def test_torn_last_journal_line_is_ignored_and_reported(session):
    store = AnnotationStore.open(session, "alice", frame_rate=30, autosave_s=1e9)
    store.editor.set_key("brows", 1.0, 0.5)
    store.editor.set_key("brows", 2.0, 0.6)
    store.journal.close()
    store.lock._file.close()
    raw = store.journal_path.read_bytes()
    store.journal_path.write_bytes(raw[:-7])  # cut the last entry mid-way
    again = AnnotationStore.open(session, "alice", frame_rate=30)
    assert _keys(again) == [(1.0, 0.5)]
    assert "journal: line 3 is incomplete (cut off while writing)" in again.recovery.messages()
    again.close()


def test_a_journal_older_than_the_save_is_not_replayed_twice(session):
    store = AnnotationStore.open(session, "alice", frame_rate=30, autosave_s=1e9)
    store.editor.set_key("brows", 1.0, 0.5)
    stale = store.journal_path.read_bytes()
    store.save()
    store.journal.close()
    store.lock._file.close()
    # crash between writing the save and restarting the journal
    store.journal_path.write_bytes(stale)
    again = AnnotationStore.open(session, "alice", frame_rate=30)
    assert _keys(again) == [(1.0, 0.5)] and again.recovery.replayed == 0
    again.close()


def test_autosave_writes_the_file(session):
    store = AnnotationStore.open(session, "alice", frame_rate=30, autosave_s=0.0)
    store.editor.set_key("brows", 1.0, 0.5)
    store.wait_for_save()  # autosave writes on a worker thread
    data = json.loads(session.annotation_path("alice").read_text())
    assert data["channels"][3]["times"] == [1.0]
    assert not store.dirty
    store.close()


def test_second_instance_is_refused_with_the_holders_pid_and_host(session):
    first = AnnotationStore.open(session, "alice")
    with pytest.raises(LockedError) as e:
        AnnotationStore.open(session, "alice")
    msg = str(e.value)
    assert f"pid {os.getpid()} on host {socket.gethostname()}" in msg
    assert "annotations/alice.json is open in another exertion" in msg
    AnnotationStore.open(session, "bob").close()  # other annotators are free
    first.close()
    AnnotationStore.open(session, "alice").close()  # released on close


def test_a_stale_lock_from_a_killed_process_is_taken_over(session, tmp_path):
    code = textwrap.dedent(f"""
        import os, sys
        from exertion.io.session_file import load_session
        from exertion.io.store import AnnotationStore
        s = AnnotationStore.open(load_session({str(session.folder)!r}), "alice")
        print(os.getpid(), flush=True)
        sys.stdin.read()
    """)
    child = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    pid = int(child.stdout.readline())
    with pytest.raises(LockedError, match=f"pid {pid} on host"):
        AnnotationStore.open(session, "alice")
    child.kill()
    child.wait()
    store = AnnotationStore.open(session, "alice")
    assert store.recovery.stale_lock.startswith(f"pid {pid} on host {socket.gethostname()}")
    store.close()
    # a clean close leaves no stale record behind
    assert AnnotationStore.open(session, "alice").recovery.stale_lock is None


def test_edits_made_during_a_background_save_survive_a_crash_at_any_point(session):
    from exertion.io.journal import read_journal

    store = AnnotationStore.open(session, "alice", frame_rate=30, autosave_s=1e9)
    store.editor.set_key("brows", 1.0, 0.1)
    # a background save starts; two edits arrive before it is durable
    gen = store.generation + 1
    seq = store.journal.begin_rotation()
    from exertion.io.annotation_file import annotation_text

    text = annotation_text(store.annotation, gen, seq)
    store.editor.set_key("brows", 2.0, 0.2)
    store.editor.set_key("brows", 3.0, 0.3)
    want = [(1.0, 0.1), (2.0, 0.2), (3.0, 0.3)]
    # crash 1: the file is written, the journal not yet rotated
    session.annotation_path("alice").write_text(text)
    store.journal.close()
    store.lock._file.close()
    again = AnnotationStore.open(session, "alice", frame_rate=30, autosave_s=1e9)
    assert _keys(again) == want and again.recovery.replayed == 2
    # crash 2: file written and journal rotated (the edits moved to the new one)
    gen = again.generation + 1
    seq = again.journal.begin_rotation()
    text = annotation_text(again.annotation, gen, seq)
    again.editor.set_key("brows", 4.0, 0.4)
    session.annotation_path("alice").write_text(text)
    again.journal.rotate(gen, "alice")
    assert [e.seq for e in read_journal(again.journal_path).entries] == [seq + 1]
    again.journal.close()
    again.lock._file.close()
    third = AnnotationStore.open(session, "alice", frame_rate=30)
    assert _keys(third) == want + [(4.0, 0.4)]
    third.close()


def test_frame_rate_snaps_keys_through_the_store(session):
    with AnnotationStore.open(session, "alice", frame_rate=25) as store:
        store.editor.set_key("brows", 1.013, 0.5)
        assert store.annotation.tracks["brows"].times.tolist() == [1.0]
        assert np.isclose(store.annotation.tracks["brows"].value_at(0.5), 0.5)


def test_a_background_save_writes_the_keys_as_they_were_and_builds_its_text_off_the_ui_thread(
        session, monkeypatch):
    """The UI thread only copies the arrays; the JSON is made on the saver's
    thread (for a long keying it took tens of milliseconds), and edits made
    while it runs are not in that file (they are journaled)."""
    import threading

    from exertion.io import store as store_module

    made_on = []
    started = threading.Event()
    go = threading.Event()
    real = store_module.record_text

    def slow_text(record):
        made_on.append(threading.current_thread().name)
        started.set()
        go.wait(5)
        return real(record)
    monkeypatch.setattr(store_module, "record_text", slow_text)
    with AnnotationStore.open(session, "alice", frame_rate=30, autosave_s=1e9) as store:
        store.editor.set_key("brows", 1.0, 0.1)
        store.save_in_background()
        assert started.wait(5)
        store.editor.set_key("brows", 1.0, 0.9)       # the same key, changed mid-save
        store.editor.set_key("brows", 2.0, 0.2)
        go.set()
        store.wait_for_save()
        written = json.loads(session.annotation_path("alice").read_text())
        brows = next(c for c in written["channels"] if c["id"] == "brows")
        assert (brows["times"], brows["values"]) == ([1.0], [0.1])
        assert made_on == ["autosave"]
        assert store.dirty                            # the later edits are still to save
    with AnnotationStore.open(session, "alice", frame_rate=30) as store:
        assert _keys(store) == [(1.0, 0.9), (2.0, 0.2)]


def test_the_journal_is_flushed_to_disk_off_the_editing_thread(session, monkeypatch):
    """An edit is written to the kernel at once; its fsync (tens of ms on a
    busy disk) runs on the journal's own thread, never the caller's."""
    import threading
    import time

    from exertion.io import journal

    synced = []
    real = os.fsync
    monkeypatch.setattr(journal.os, "fsync",
                        lambda fd: synced.append(threading.current_thread().name) or real(fd))
    store = AnnotationStore.open(session, "alice", frame_rate=30, autosave_s=1e9,
                                 fsync_interval_s=0.0)
    synced.clear()
    for i in range(5):
        store.editor.set_key("brows", 1.0 + i, 0.1)
    deadline = time.monotonic() + 5
    while not synced and time.monotonic() < deadline:
        time.sleep(0.01)
    assert synced and set(synced) == {"journal-fsync"}
    assert [e.seq for e in read_journal(store.journal_path).entries] == [1, 2, 3, 4, 5]
    syncer = store.journal._syncer
    store.close()
    assert not syncer.is_alive()                     # it ends with the store


def test_a_rotation_writes_its_journal_without_holding_edits_up(session, monkeypatch):
    """While the next journal is written and fsynced, edits go on; the ones
    made meanwhile are in it once it is in place."""
    import threading

    from exertion.io import journal

    store = AnnotationStore.open(session, "alice", frame_rate=30, autosave_s=1e9)
    store.editor.set_key("brows", 1.0, 0.1)
    gen, seq = store.generation + 1, store.journal.begin_rotation()
    store.editor.set_key("brows", 2.0, 0.2)
    real = journal.write_temporary
    done = []

    def slow_disk(path, data):
        edit = threading.Thread(target=lambda: (store.editor.set_key("brows", 3.0, 0.3),
                                                done.append(1)))
        edit.start()
        edit.join(timeout=5)                 # the edit does not wait for the disk
        return real(path, data)
    monkeypatch.setattr(journal, "write_temporary", slow_disk)
    store.journal.rotate(gen, "alice")
    assert done == [1]
    assert [e.seq for e in read_journal(store.journal_path).entries] == [seq + 1, seq + 2]
    assert read_journal(store.journal_path).generation == gen
    store.editor.set_key("brows", 4.0, 0.4)              # and on, in the new journal
    assert [e.seq for e in read_journal(store.journal_path).entries][-1] == seq + 3
    assert not list(store.journal_path.parent.glob(".*.tmp"))
    store.close()


def test_a_rotation_after_the_journal_closed_leaves_it_closed(session):
    store = AnnotationStore.open(session, "alice", frame_rate=30, autosave_s=1e9)
    store.editor.set_key("brows", 1.0, 0.1)
    gen, _ = store.generation + 1, store.journal.begin_rotation()
    store.journal.close()
    store.journal.rotate(gen, "alice")
    assert store.journal._fd is None
    assert not list(store.journal_path.parent.glob(".*.tmp"))
    store.lock.release()
