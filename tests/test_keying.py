import numpy as np
import pytest

from exertion import Annotation
from exertion.editor import Editor
from exertion.keying import Keying
from exertion.transport import Transport, format_time

CH = ["mouth_stretch", "mouth_open", "eye_squint", "brows"]


def make(**kw):
    tr = Transport(fps=30.0, duration=60.0)
    a = Annotation("t", frame_rate=30.0)
    e = Editor(a)
    return Keying(e, tr, CH, **kw), tr, a, e


def test_time_format_and_frames():
    assert format_time(0, 30) == "00:00.000  frame 0"
    assert format_time(61 + 15 / 30, 30) == "01:01.500  frame 1845"   # not "01:01.15"
    assert format_time(59.9996, 30) == "01:00.000  frame 1799"
    tr = Transport(fps=30.0, duration=10.0)
    tr.seek(1.017)
    assert tr.frame == 30 and tr.time == 1.0
    tr.step_frames(-1)
    assert tr.frame == 29
    tr.step_seconds(1)
    assert tr.frame == 59
    tr.end()
    assert tr.frame == 299
    tr.seek(1e9)
    assert tr.frame == 299


def test_jkl_speed_ladder_and_play():
    tr = Transport(fps=30.0, duration=100.0)
    tr.seek(50)
    tr.press_l()
    assert tr.playing and tr.speed == 1
    tr.press_l(); tr.press_l()
    assert tr.speed == 4
    tr.press_l(); tr.press_l()
    assert tr.speed == 8  # the top of the ladder
    tr.press_j()
    assert tr.speed == -1
    tr.press_j()
    assert tr.speed == -2
    tr.press_k()
    assert not tr.playing
    tr.play(2.0)
    tr.tick(10.0)
    tr.tick(10.5)
    assert tr.time == pytest.approx(51.0)
    tr.slower(); tr.slower(); tr.slower()
    assert tr.speed == 0.25


def test_loop_region_wraps():
    tr = Transport(fps=30.0, duration=100.0)
    tr.set_loop(10, 12)
    tr.seek(11.5)
    tr.play(1.0)
    tr.tick(0.0)
    tr.tick(1.0)
    assert tr.time == pytest.approx(10.5)


def test_paused_change_sets_a_key_and_a_gesture_is_one_step():
    k, tr, a, e = make()
    tr.seek(2.0)
    for i, now in enumerate(np.arange(0, 0.5, 0.05)):
        k.change("brows", i / 10, now)
    assert a.tracks["brows"].times.tolist() == [2.0]
    assert a.tracks["brows"].values.tolist() == [0.9]
    assert len(e.history.undo_steps) == 1
    k.change("brows", 0.2, 5.0)  # a later press: a new gesture
    assert len(e.history.undo_steps) == 2
    e.undo()
    assert a.tracks["brows"].values.tolist() == [0.9]


def test_playing_writes_keys_along_a_held_control_then_thins_them():
    k, tr, a, e = make()
    tr.seek(5.0)
    tr.play(1.0)
    now = 100.0
    tr.tick(now)
    for step in range(90):  # 3 s of a slider moving steadily, 60 Hz ticks... at 30 fps
        now += 1 / 30
        tr.tick(now)
        k.change("mouth_open", min(1.0, step / 60), now)
        k.tick(now)
    written_until = tr.time
    for _ in range(20):  # let go: 300 ms later the control is released
        now += 1 / 30
        tr.tick(now)
        k.tick(now)
    times = a.tracks["mouth_open"].times
    assert times[0] == pytest.approx(5.0 + 1 / 30, abs=1 / 30)
    # held for 300 ms after the last change, writing all the while
    assert times[-1] == pytest.approx(written_until + 0.3, abs=1.5 / 30)
    assert 2 <= len(times) < 10  # a ramp then a plateau thins to a few keys
    vals = a.tracks["mouth_open"].sample(np.arange(5.1, written_until, 0.1))
    assert np.all(np.diff(vals) >= -1e-9)  # the ramp survived thinning
    assert len(e.history.undo_steps) == 1
    e.undo()
    assert len(a.tracks["mouth_open"]) == 0


def test_reaction_delay_shifts_keys_written_while_playing():
    k, tr, a, e = make(reaction_delay_s=0.2)
    tr.seek(10.0)
    tr.play()
    tr.tick(0.0)
    tr.tick(0.5)
    k.change("brows", 0.7, 0.5)
    assert a.tracks["brows"].times.tolist() == [pytest.approx(10.3, abs=1e-9)]


def test_pass_mode_refuses_other_channels():
    k, tr, a, e = make(pass_mode=True)
    k.select("mouth_open")
    assert not k.change("brows", 0.5, 0.0)
    assert k.change("mouth_open", 0.5, 0.0)
    assert a.key_counts() == {"mouth_stretch": 0, "mouth_open": 1, "eye_squint": 0, "brows": 0}
    k.next_channel()
    assert k.active_channel == "eye_squint"
    assert k.progress("mouth_open") == pytest.approx(0.0)
    tr.seek(30.0)
    k.select("mouth_open")
    k.change("mouth_open", 0.2, 10.0)
    assert k.progress("mouth_open") == pytest.approx(30.0 / tr.last_time)


def test_two_faders_at_once_are_two_undo_steps():
    k, tr, a, e = make()
    tr.seek(1.0)
    for i in range(10):
        k.change("brows", i / 10, i * 0.02)
        k.change("mouth_open", 1 - i / 10, i * 0.02 + 0.01)
    assert len(e.history.undo_steps) == 2
    e.undo()
    assert len(a.tracks["brows"]) == 1 and len(a.tracks["mouth_open"]) == 0


def test_the_value_shown_is_the_held_control_or_the_curve():
    k, tr, a, e = make()
    e.write_run("brows", [0.0, 2.0], [0.0, 1.0])
    tr.seek(1.0)
    assert k.value("brows") == pytest.approx(0.5)
    k.change("brows", 0.9, 0.0)
    assert k.value("brows") == 0.9 and k.key_here("brows")
    assert k.value("mouth_open") == 0.0  # no keys yet


def test_a_change_while_playing_is_keyed_at_its_arrival_not_at_the_tick_that_applies_it():
    from exertion.annotation import Annotation
    from exertion.editor import Editor
    from exertion.keying import Keying
    from exertion.transport import Transport

    ed = Editor(Annotation("a", frame_rate=30.0))
    tr = Transport(fps=30.0, duration=60.0)
    k = Keying(ed, tr, ["mouth_open"])
    tr.seek(10.0)
    tr.play(1.0)
    tr.tick(100.0)                     # playing from 10 s at wall clock 100 s
    tr.tick(100.5)                     # the UI thread gets round to it at 10.5 s
    assert tr.time_at(100.2) == pytest.approx(10.2)
    k.change("mouth_open", 0.4, 100.2)       # arrived at 100.2 s: the picture showed 10.2 s
    k.change("mouth_open", 0.5, 100.21)      # later in the same frame: the latest wins
    times = ed.annotation.track("mouth_open").times
    values = ed.annotation.track("mouth_open").values
    assert times.tolist() == [pytest.approx(306 / 30)] and values.tolist() == [0.5]


def test_time_at_follows_a_loop_and_stops_at_the_ends():
    from exertion.transport import Transport

    tr = Transport(fps=30.0, duration=10.0)
    tr.set_loop(2.0, 4.0)
    tr.seek(3.5)
    tr.play(1.0)
    tr.tick(0.0)
    assert tr.time_at(1.0) == pytest.approx(2.5)       # 4.5 wraps to 2.5
    tr.set_loop(None)
    assert tr.time_at(100.0) == tr.last_time
    tr.pause()
    assert tr.time_at(5.0) == tr.time


def test_the_arrival_clock_undoes_the_interpreters_delays():
    import numpy as np

    from exertion.devices.clock import ArrivalClock

    rng = np.random.default_rng(1)
    true = 50.0 + np.cumsum(np.full(400, 0.005))      # 200 Hz
    late = true + np.abs(rng.exponential(0.02, 400))    # callbacks late by up to ~0.1 s
    late[::37] = true[::37] + 0.0003                    # now and then one runs at once
    c = ArrivalClock()
    est = np.array([c.arrival(0.0 if i == 0 else 0.005, s) for i, s in enumerate(late)])
    err = np.abs(est - true)[40:]
    assert np.percentile(err, 95) < 0.001 and np.all(est <= late + 1e-12)
    assert np.percentile(np.abs(late - true)[40:], 95) > 0.03        # what it corrects
    # a long silence starts again from the callback's own clock
    assert c.arrival(30.0, late[-1] + 30.0) == late[-1] + 30.0


def test_quick_repeats_on_one_frame_are_one_undo_step_slow_ones_two():
    """Two Down presses 0.5 s apart and wheel notches group as one fader move
    does; a press after a pause of more than a second is a step of its own."""
    k, tr, a, e = make()
    tr.seek(11.0)
    for at in (0.0, 0.5, 0.9, 1.3):              # each press released after HOLD_S
        k.change("mouth_stretch", k.value("mouth_stretch") + 0.05, now=at)
        k.tick(at + 0.31)
    assert a.track("mouth_stretch").value_at(11.0) == pytest.approx(0.20)
    assert len(e.history.undo_steps) == 1
    assert e.history.undo_steps[-1].label == "Mouth stretch key at 00:11.000"
    k.change("mouth_stretch", 0.5, now=3.0)       # 1.4 s after the last release
    k.tick(3.31)
    assert len(e.history.undo_steps) == 2
    e.undo()
    assert a.track("mouth_stretch").value_at(11.0) == pytest.approx(0.20)
    e.undo()
    assert len(a.track("mouth_stretch")) == 0
    # a repeat on another frame is a step of its own
    k.change("brows", 0.3, now=10.0)
    k.tick(10.31)
    tr.step_frames(1)
    k.change("brows", 0.4, now=10.5)
    k.tick(10.81)
    assert [s.label for s in e.history.undo_steps] == ["Brows key at 00:11.000",
                                                       "Brows key at 00:11.033"]
