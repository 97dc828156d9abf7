"""One undo order over keys and session settings (Qt-free)."""

from exertion.annotation import Annotation
from exertion.editor import Editor
from exertion.session_undo import SessionUndo


def _undo():
    ed = Editor(Annotation("a", frame_rate=30.0))
    applied = []
    return ed, SessionUndo(ed, lambda name, v: applied.append((name, v))), applied


def test_undo_takes_back_the_newest_step_of_either_kind():
    ed, u, applied = _undo()
    ed.set_key("brows", 1.0, 0.5)
    u.record_setting("sync", 3.0, 3.01, "sync nudge", now=10.0)
    assert u.undo_label() == "sync nudge"
    assert u.undo() == "sync nudge" and applied == [("sync", 3.0)]
    assert len(ed.annotation.track("brows")) == 1          # the key stays
    assert u.undo() == "Brows key at 00:01.000" and len(ed.annotation.track("brows")) == 0
    assert u.undo() is None
    assert u.redo() == "Brows key at 00:01.000" and u.redo() == "sync nudge"     # in the order made
    assert applied[-1] == ("sync", 3.01) and u.redo() is None


def test_nudges_in_a_row_are_one_step_and_a_new_step_drops_the_redo():
    ed, u, applied = _undo()
    for i in range(5):
        u.record_setting("sync", 3.0 + i * 0.01, 3.01 + i * 0.01, "sync nudge", now=i * 0.2)
    assert u.undo() == "sync nudge" and applied == [("sync", 3.0)]
    assert u.undo() is None
    ed.set_key("brows", 1.0, 0.5)                            # new work: no redo of the nudge
    assert u.redo_label() is None
    u.undo()
    u.record_setting("sync", 3.0, 2.9, "sync nudge", now=50.0)
    assert u.redo_label() is None                            # nor of the key
