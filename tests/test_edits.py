import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from exertion import Annotation, Channel, Interpolation, Track
from exertion.editor import Editor
from exertion.edits import change_from_json


def state(a: Annotation):
    return {k: (tr.times.tolist(), tr.values.tolist(), tr.interpolation.value)
            for k, tr in a.tracks.items()}


def test_track_snaps_to_frames_and_keeps_one_key_per_time():
    tr = Track([0.0, 0.034, 0.033, 1.0], [0.1, 0.2, 0.3, 0.4], frame_rate=30)
    assert tr.times.tolist() == [0.0, 1 / 30, 1.0]
    assert tr.values.tolist() == [0.1, 0.3, 0.4]  # the last one given wins
    assert tr.has_key(0.0333) and not tr.has_key(0.5)


def test_track_sampling_is_vectorised():
    tr = Track([0, 1, 2], [0, 1, 0])
    out = tr.sample(np.linspace(0, 2, 5))
    assert out.shape == (5,) and np.allclose(out, [0, 0.5, 1, 0.5, 0])


def test_set_key_replaces_and_clips():
    a = Annotation("x", frame_rate=25)
    e = Editor(a)
    e.set_key("mouth_open", 1.0, 0.4)
    e.set_key("mouth_open", 1.01, 1.7)  # same frame, out of range
    tr = a.tracks["mouth_open"]
    assert tr.times.tolist() == [1.0] and tr.values.tolist() == [1.0]
    assert not e.set_key("mouth_open", 1.0, 1.0)  # no change, no step
    assert len(e.history.undo_steps) == 2


def test_write_run_replaces_the_span_it_covers():
    a = Annotation("x", frame_rate=10)
    e = Editor(a)
    for t in (0.0, 0.55, 0.9, 2.0):
        e.set_key("brows", t, 0.9)
    e.write_run("brows", [0.5, 0.6, 0.7, 1.0], [0.1, 0.2, 0.3, 0.4])
    assert a.tracks["brows"].times.tolist() == [0.0, 0.5, 0.6, 0.7, 1.0, 2.0]


def test_delete_range_move_and_interpolation():
    a = Annotation("x", frame_rate=10)
    e = Editor(a)
    e.write_run("eye_squint", np.arange(10) / 10, np.linspace(0, 0.9, 10))
    e.delete_keys(0.25, 0.55, ["eye_squint"])
    assert a.tracks["eye_squint"].times.tolist() == pytest.approx([0, .1, .2, .6, .7, .8, .9])
    e.move_keys("eye_squint", [0.6, 0.7], dt=0.1, dv=0.05)
    tr = a.tracks["eye_squint"]
    # 0.7 -> 0.8 replaced the unmoved key at 0.8
    assert tr.times.tolist() == pytest.approx([0, .1, .2, .7, .8, .9])
    assert tr.values[3] == pytest.approx(0.6 + 0.05)
    e.set_interpolation("eye_squint", "step")
    assert tr.interpolation is Interpolation.STEP
    assert not e.move_keys("eye_squint", [0.7, 0.8], dt=0.0, dv=0.0)  # no-op, no step


def test_undo_redo_and_gesture_coalescing():
    a = Annotation("x", frame_rate=30)
    e = Editor(a)
    e.set_key("brows", 0.0, 0.1)
    before = state(a)
    for i in range(20):  # one fader gesture: many edits, one step
        e.set_key("brows", 1.0, i / 20, gesture="fader-1")
    e.end_gesture()
    assert len(e.history.undo_steps) == 2
    after = state(a)
    assert e.undo() and state(a) == before
    assert e.redo() and state(a) == after
    e.undo()
    e.set_key("mouth_open", 2.0, 0.5)  # a new edit clears redo
    assert not e.redo()


def test_changes_round_trip_through_json():
    a = Annotation("x", frame_rate=30)
    e = Editor(a)
    log = []
    e.before_apply = lambda op, changes, g: log.extend(changes)
    e.write_run("brows", [0.1, 0.2], [0.3, 0.4])
    e.set_interpolation("brows", "monotone")
    b = Annotation("x", frame_rate=30)
    for c in log:
        change_from_json(json.loads(json.dumps(c.to_json()))).apply(b)
    assert state(a) == state(b)


def test_unknown_channel_is_named():
    a = Annotation("x")
    with pytest.raises(KeyError, match="no channel 'nose'"):
        Editor(a).set_key("nose", 0, 0)


def test_session_can_declare_more_channels():
    chans = (Channel("mouth_open", "Mouth open"), Channel("mouth_expiration", "Exhale"))
    a = Annotation("x", channels=chans)
    Editor(a).set_key("mouth_expiration", 1, 0.5)
    assert a.key_counts() == {"mouth_open": 0, "mouth_expiration": 1}


ops = st.lists(st.tuples(st.sampled_from(["set", "run", "del", "move", "interp", "undo", "redo"]),
                         st.sampled_from(["brows", "mouth_open"]),
                         st.integers(0, 60), st.integers(0, 60), st.floats(0, 1)),
               max_size=40)


@settings(max_examples=150, deadline=None)
@given(ops)
def test_any_edit_sequence_undoes_back_to_the_start(seq):
    a = Annotation("x", frame_rate=10)
    e = Editor(a)
    e.write_run("brows", np.arange(0, 3, 0.3), np.linspace(0, 1, 10))
    e.end_gesture()
    e.history.undo_steps.clear()
    start = state(a)
    for op, ch, i, j, v in seq:
        t0, t1 = sorted((i / 10, j / 10))
        try:
            if op == "set":
                e.set_key(ch, t0, v)
            elif op == "run":
                e.write_run(ch, np.arange(i, i + 5) / 10, np.full(5, v))
            elif op == "del":
                e.delete_keys(t0, t1, [ch])
            elif op == "move":
                e.move_keys(ch, a.tracks[ch].times[:2].copy(), dt=(j - i) / 10, dv=v - 0.5)
            elif op == "interp":
                e.set_interpolation(ch, ["linear", "step", "monotone"][i % 3])
            elif op == "undo":
                e.undo()
            else:
                e.redo()
        except ValueError:
            pass  # a refused move changes nothing
    while e.undo():
        pass
    assert state(a) == start


def test_the_editors_documented_example_runs():
    import doctest

    import exertion.editor

    r = doctest.testmod(exertion.editor)
    assert r.attempted >= 3 and r.failed == 0


def test_values_are_stored_rounded_to_a_millionth():
    """Steps of 0.05 add float noise; the key stored (and saved) has none."""
    import json

    from exertion.io.annotation_file import annotation_to_json, record_text

    a = Annotation("t", frame_rate=30.0)
    e = Editor(a)
    v = 0.0
    for _ in range(11):
        v += 0.05
    assert v != 0.55
    e.set_key("brows", 1.0, v)
    assert a.track("brows").values[0] == 0.55
    text = record_text(annotation_to_json(a))
    assert "0.5499999" not in text and 0.55 in json.loads(text)["channels"][3]["values"]
