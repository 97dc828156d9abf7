"""The annotator's actions on the core model, without Qt."""

import pytest

from exertion.annotation import Annotation
from exertion.channels import DEFAULT_CHANNELS
from exertion.controller import FINE_STEP, JUMP_FRAMES, KEY_STEP, Controller
from exertion.editor import Editor
from exertion.keying import Keying
from exertion.session_undo import SessionUndo
from exertion.transport import Transport


@pytest.fixture
def c():
    ed = Editor(Annotation("a", frame_rate=30.0))
    tr = Transport(fps=30.0, duration=60.0)
    k = Keying(ed, tr, [ch.id for ch in DEFAULT_CHANNELS])
    clock = iter(range(1000, 10**6, 1)).__next__          # seconds apart: separate gestures
    c = Controller(tr, k, ed, SessionUndo(ed, lambda *_: None), DEFAULT_CHANNELS,
                   clock=lambda: float(clock()))
    c.said = []
    c.on_say = lambda text, ms=0: c.said.append(text)
    return c


def keys(c, ch):
    return c.editor.annotation.track(ch).values.tolist()


def test_steps_move_the_playhead_by_their_named_amounts(c):
    tr = c.transport
    tr.seek(10.0)
    c.run("frame_forward")
    assert tr.frame == 301
    c.run("second_back")
    assert tr.frame == 271
    c.run("jump_forward")
    assert tr.frame == 271 + JUMP_FRAMES
    c.jump_frames = 3
    c.run("jump_back")
    assert tr.frame == 271 + JUMP_FRAMES - 3
    c.k_held = True                     # K held: J and L step single frames
    c.run("shuttle_back")
    assert tr.frame == 271 + JUMP_FRAMES - 4 and not tr.playing
    c.k_held = False
    c.run("shuttle_forward")
    assert tr.playing and tr.speed > 0
    c.run("end")
    assert not tr.playing and tr.time == tr.last_time


def test_keys_up_down_undo_and_redo_name_their_step(c):
    c.transport.seek(2.0)
    c.run("active_up")
    c.run("active_up_fine")
    assert keys(c, "mouth_stretch") == [pytest.approx(KEY_STEP + FINE_STEP)]
    c.run("ch2_up")                     # channel 2 by number
    assert keys(c, "mouth_open") == [pytest.approx(KEY_STEP)]
    c.run("undo")
    assert keys(c, "mouth_open") == [] and c.said[-1].startswith("undone")
    c.run("redo")
    assert keys(c, "mouth_open") == [pytest.approx(KEY_STEP)]
    c.run("delete_key")                 # the active channel's key at the playhead
    assert keys(c, "mouth_stretch") == []
    for _ in range(4):                  # delete, ch2_up, fine, up: each its own step
        c.run("undo")
    assert keys(c, "mouth_stretch") == [] and keys(c, "mouth_open") == []
    c.run("undo")
    assert c.said[-1] == "nothing to undo"


def test_key_jumps_loops_and_channel_selection(c):
    ed, tr = c.editor, c.transport
    for t in (1.0, 4.0, 9.0):
        ed.set_key("mouth_stretch", t, 0.5)
    ed.set_key("brows", 6.0, 0.5)
    tr.seek(5.0)
    c.run("next_key")
    assert tr.time == pytest.approx(9.0)
    c.run("prev_key_any")
    assert tr.time == pytest.approx(6.0)
    c.run("loop_in")
    tr.seek(8.0)
    c.run("loop_out")
    assert tr.loop == (pytest.approx(6.0), pytest.approx(8.0))
    c.run("loop_clear")
    assert tr.loop is None
    c.run("channel_4")
    assert c.keying.active_channel == "brows"
    assert c.run("no_such_action") is False


def test_pass_mode_refuses_other_channels_and_says_why(c):
    c.run("pass_mode")
    assert c.change("brows", 0.4, 1000.0) is False
    assert "pass mode" in c.said[-1] and keys(c, "brows") == []
    assert c.change(c.keying.active_channel, 0.4, 1001.0)


def test_a_view_adds_its_own_actions(c):
    hit = []
    c.add("zoom_in", lambda: hit.append("zoom"))
    assert c.run("zoom_in") and hit == ["zoom"]
