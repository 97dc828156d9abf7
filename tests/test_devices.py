"""Devices: fakes with the real interfaces, and a real MIDI stack (JACK)."""

import json
import queue
import shutil
import time

import pytest

from exertion.devices import jack as jack_server

from exertion.devices import events as ev
from exertion.devices.fake import FakeHid, FakeMidi
from exertion.devices.midi import MidiSurface, MidiSystem
from exertion.devices.profile import builtin_profiles, generic_profile
from exertion.devices.spacemouse import SpaceMouse, State, parse, shuttle_speed
from exertion.devices.takeover import Takeover
from conftest import SAMPLES

mido = pytest.importorskip("mido")
K2 = "nanoKONTROL2:nanoKONTROL2 MIDI 1 20:0"


def cc(control, value, channel=0):
    return mido.Message("control_change", channel=channel, control=control, value=value)


def drain(q):
    out = []
    while True:
        try:
            out.append(q.get_nowait())
        except queue.Empty:
            return out


def test_profiles_decode_their_controls():
    k2, k1 = builtin_profiles()
    assert k2.matches(K2) and k2.matches("nanoKONTROL2 SLIDER/KNOB")
    assert not k1.matches(K2) and k1.matches("nanoKONTROL:nanoKONTROL MIDI 1 28:0")
    assert k2.decode(2) == ("faders", 2) and k2.decode(41) == ("transport", "play")
    assert k2.decode(33) == ("select", 1) and k2.decode(49) == ("key_here", 1)
    assert k2.decode(64) == ("delete_here", 0)
    assert k1.decode(2) == ("faders", 0) and k1.decode(45) == ("transport", "play")
    assert generic_profile().faders == []


def test_soft_takeover_picks_up_only_when_the_fader_reaches_the_value():
    t = Takeover()
    assert not t.feed(0.1, 0.6)          # far below: ignored
    assert not t.feed(0.3, 0.6)
    assert t.feed(0.62, 0.6)             # within 3/127
    assert t.feed(0.9, 0.6) and t.picked  # now it moves the value
    t.release()                           # a seek: the value changed under it
    assert not t.feed(0.85, 0.2)
    assert t.feed(0.1, 0.2)               # crossed 0.2 between two messages
    assert Takeover(enabled=False).feed(0.0, 1.0)


def test_surface_events_leds_and_states_through_a_fake_port():
    q = queue.SimpleQueue()
    fake = FakeMidi([K2, "Midi Through Port-0"])
    s = MidiSurface(q, MidiSystem(fake))
    s.poll()
    assert s.status.ok and "nanoKONTROL2" in s.status.text
    port = fake.opened[K2]
    port.feed(cc(0, 64))
    port.feed(cc(41, 127))
    port.feed(cc(41, 0))         # the release: nothing
    port.feed(cc(34, 127))
    port.feed(cc(0, 100, channel=5))  # another MIDI channel: ignored
    got = [e for e in drain(q) if not isinstance(e, ev.Status)]
    assert got[0].index == 0 and got[0].value == pytest.approx(64 / 127)
    assert got[1].action == "play" and got[2] == ev.Button("select", 2, "nanoKONTROL2",
                                                           got[2].time)
    assert len(got) == 3
    s.show_state(True, 1)
    sent = {(m.control, m.value) for m in fake.out_ports[K2].sent}
    assert (41, 127) in sent and (42, 0) in sent and (33, 127) in sent and (32, 0) in sent
    fake.inputs.remove(K2)       # unplugged
    s.poll()
    assert "unplugged" in s.status.text and port.closed
    fake.inputs.append(K2)       # plugged back: reopens without a restart
    s.poll()
    assert s.status.ok and fake.opened[K2] is not port


def test_no_midi_system_is_a_status_not_an_error():
    q = queue.SimpleQueue()
    s = MidiSurface(q, MidiSystem(FakeMidi(fail="MidiInAlsa::initialize: error creating ALSA "
                                                "sequencer client object.")))
    s.poll()
    assert s.status.text == "no MIDI system (ALSA sequencer not available)"
    s2 = MidiSurface(q, MidiSystem(FakeMidi(["Midi Through Port-0"])))
    s2.poll()
    assert s2.status.text == "no MIDI surface among 1 port"


def test_a_generic_profile_with_its_numbers_filled_in_drives_the_faders():
    q = queue.SimpleQueue()
    fake = FakeMidi(["My Controller"])
    p = generic_profile()
    p.match, p.faders = ["my controller"], [77]
    s = MidiSurface(q, MidiSystem(fake), profiles=[p])
    s.poll()
    fake.opened["My Controller"].feed(cc(77, 127))
    fake.opened["My Controller"].feed(cc(16, 64))     # a knob: no function, no event
    e = [x for x in drain(q) if isinstance(x, ev.ChannelValue)]
    assert len(e) == 1 and e[0].index == 0 and e[0].value == 1.0


def test_hid_reports_of_both_layouts():
    st = State([0.0] * 6)
    assert parse(bytes.fromhex("0200 00e2 ff00 00".replace(" ", "")), "split", st)
    assert st.axes[4] == pytest.approx(-30 / 350)  # Ry = 0xffe2 = -30
    assert parse(bytes([1]) + (100).to_bytes(2, "little", signed=True) + bytes(4), "split", st)
    assert st.axes[0] == pytest.approx(100 / 350)
    six = b"".join(v.to_bytes(2, "little", signed=True) for v in (1, 2, 3, 4, 5, -350))
    assert parse(bytes([1]) + six, "combined", st)
    assert st.axes[5] == -1.0 and st.axes[3] == pytest.approx(4 / 350)
    assert parse(bytes([3, 0b10, 0]), "split", st) and st.buttons == 2
    assert shuttle_speed(0.1) == 0 and shuttle_speed(1.0) == 8.0 and shuttle_speed(-1.0) == -8.0
    assert 0 < shuttle_speed(0.5) < 2


def _wait(pred, timeout=5.0):
    end = time.time() + timeout
    while time.time() < end:
        if pred():
            return True
        time.sleep(0.01)
    return False


def test_spacemouse_shuttles_jogs_holds_and_survives_unplugging():
    q = queue.SimpleQueue()
    hid = FakeHid(0x256F, 0xC635)   # SpaceMouse Compact: split reports
    m = SpaceMouse(q, hid, poll_s=0.05)
    m.start()
    try:
        assert _wait(lambda: m.status.ok)
        twist = (-300).to_bytes(2, "little", signed=True)
        hid.feed(bytes([2, 0, 0, 0, 0]) + twist)
        assert _wait(lambda: m._speed < -4)
        time.sleep(0.3)                 # no reports: the state holds
        assert m._speed < -4
        hid.feed(bytes([2, 0, 0, 0, 0, 0, 0]))
        assert _wait(lambda: m._speed == 0)
        hid.feed(bytes([1]) + (300).to_bytes(2, "little", signed=True) + bytes(4))
        time.sleep(0.4)
        hid.feed(bytes([1]) + bytes(6))
        hid.feed(bytes([3, 1, 0]))
        time.sleep(0.1)
        got = drain(q)
        jogs = [e for e in got if isinstance(e, ev.Jog)]
        assert 2 <= len(jogs) <= 5 and all(j.frames == 1 for j in jogs)  # repeats while held
        assert any(isinstance(e, ev.Button) and e.name == "play_pause" for e in got)
        speeds = [e.speed for e in got if isinstance(e, ev.Shuttle)]
        assert speeds[0] < -4 and speeds[-1] == 0
        hid.unplug()
        assert _wait(lambda: "unplugged" in m.status.text)
        hid.plug()
        assert _wait(lambda: m.status.ok)
    finally:
        m.stop()


def test_refused_hid_device_names_the_udev_rule():
    q = queue.SimpleQueue()
    hid = FakeHid()
    hid.refuse = True
    m = SpaceMouse(q, hid, poll_s=0.05)
    m.start()
    try:
        assert _wait(lambda: "udev" in m.status.text)
        assert 'ATTRS{idVendor}=="256f"' in m.status.text
    finally:
        m.stop()


# -- through the annotator -----------------------------------------------------------

@pytest.fixture
def window_with_devices(qtbot, tmp_path):
    pytest.importorskip("PySide6")
    from exertion.annotator.app import build_window
    from exertion.devices.manager import Devices

    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    fake, hid = FakeMidi([K2]), FakeHid()
    devices = Devices(MidiSystem(fake), hid, poll_s=0.05)
    devices.start()
    w, _ = build_window(d, "alice", avatar_size=128, devices=devices)
    qtbot.addWidget(w)
    w.show()
    assert _wait(lambda: fake.opened.get(K2) is not None)
    yield w, fake, hid, d
    w.shutdown()


def test_fader_keys_land_in_the_annotation_file(qtbot, window_with_devices):
    w, fake, hid, d = window_with_devices
    w.seek(4.0)
    port = fake.opened[K2]
    port.feed(cc(1, 2))              # mouth_open at 0.016: the value there is 0 -> picks up
    port.feed(cc(1, 64))
    tr = w.store.annotation.tracks["mouth_open"]
    qtbot.waitUntil(lambda: len(tr) == 1 and abs(tr.values[0] - 64 / 127) < 1e-6, timeout=3000)
    w.act("save")
    data = json.loads((d / "annotations" / "alice.json").read_text())
    ch = next(c for c in data["channels"] if c["id"] == "mouth_open")
    assert ch["times"] == [4.0] and ch["values"] == [pytest.approx(64 / 127)]
    qtbot.waitUntil(lambda: "nanoKONTROL2" in w.status_devices.text(), timeout=3000)


def test_soft_takeover_after_a_seek_through_the_window(qtbot, window_with_devices):
    w, fake, hid, d = window_with_devices
    port = fake.opened[K2]
    w.seek(2.0)
    port.feed(cc(3, 0))
    port.feed(cc(3, 100))            # brows to 0.79 at 2 s
    qtbot.waitUntil(lambda: len(w.store.annotation.tracks["brows"]) == 1, timeout=3000)
    qtbot.wait(400)                   # the gesture ends (300 ms without a change)
    w.seek(60.0)                      # the curve there is still 0.79 (hold)...
    w.store.editor.set_key("brows", 60.0, 0.1)   # ...but another input set 0.1
    qtbot.wait(50)
    port.feed(cc(3, 90))             # the fader is far from 0.1: no change yet
    qtbot.wait(100)
    assert w.store.annotation.tracks["brows"].value_at(60.0) == pytest.approx(0.1)
    assert w.device_input.positions.get("brows") == pytest.approx(90 / 127)
    assert "fader 0.71" in w.panel.sliders["brows"].device_label.text()
    port.feed(cc(3, 10))             # crosses 0.1: picked up
    port.feed(cc(3, 20))
    qtbot.waitUntil(lambda: abs(w.store.annotation.tracks["brows"].value_at(60.0) - 20 / 127)
                    < 1e-6, timeout=3000)


def test_shuttle_twist_sets_the_playback_speed(qtbot, window_with_devices):
    w, fake, hid, d = window_with_devices
    qtbot.waitUntil(lambda: "3D mouse" in w.status_devices.text(), timeout=3000)
    w.seek(10.0)
    hid.feed(bytes([2, 0, 0, 0, 0]) + (350).to_bytes(2, "little", signed=True))
    qtbot.waitUntil(lambda: w.transport.playing and w.transport.speed == 8.0, timeout=3000)
    qtbot.wait(200)
    hid.feed(bytes([2, 0, 0, 0, 0, 0, 0]))
    qtbot.waitUntil(lambda: not w.transport.playing, timeout=3000)
    assert w.transport.time > 10.0


# -- a real MIDI stack ------------------------------------------------------------------

@pytest.fixture(scope="module")
def jack():
    if not jack_server.available():
        pytest.skip("jackd (Debian jackd2) is not installed; .ci/run installs it")
    with jack_server.jack_midi(period=256) as backend:
        yield backend


def test_real_jack_port_named_like_a_nanokontrol2_is_found_and_keys(qtbot, jack, tmp_path):
    pytest.importorskip("PySide6")
    from exertion.annotator.app import build_window
    from exertion.devices.manager import Devices

    out = jack.open_output("nanoKONTROL2 MIDI 1", virtual=True)
    try:
        d = tmp_path / "cardio"
        shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
        devices = Devices(MidiSystem(jack), FakeHid(present=False), poll_s=0.1)
        devices.start()
        w, _ = build_window(d, "jack", avatar_size=128, devices=devices)
        qtbot.addWidget(w)
        try:
            assert _wait(lambda: devices.midi.status.ok, 15), devices.midi.status
            assert "nanoKONTROL2" in devices.midi.port_name
            w.seek(7.0)
            out.send(cc(2, 1))
            out.send(cc(2, 80))       # eye_squint: picked up at 0, then 0.63
            tr = w.store.annotation.tracks["eye_squint"]
            qtbot.waitUntil(lambda: len(tr) == 1 and abs(tr.values[0] - 80 / 127) < 1e-6,
                            timeout=5000)
            assert tr.times.tolist() == [7.0]
        finally:
            w.shutdown()
    finally:
        out.close()


@pytest.fixture
def busy_cores():
    """Two processes at normal priority keeping both cores busy (a compile, a
    browser), for as long as the test runs."""
    import subprocess
    import sys

    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    yield
    for p in procs:
        p.kill()
        p.wait()


def test_every_fader_burst_ends_where_the_hand_stopped_on_busy_cores(qtbot, jack, tmp_path,
                                                                     busy_cores):
    """100 bursts of 5 control changes 20 ms apart through a real JACK port,
    with both cores busy: the last value of each burst is the key on its
    frame and the value the slider shows, and every message arrives.
    (rtmidi's callback on JACK's cycle used to wait for the interpreter;
    JACK then dropped whole cycles.) The JACK server here runs without
    realtime scheduling, so on busy cores it misses cycles of its own and
    logs each (``JackEngine::XRun``): a burst that lost messages while the
    server logged one is the stack's loss, sent again (at most 10 times);
    a loss with no XRun logged fails the test."""
    import random

    pytest.importorskip("PySide6")
    from exertion.annotator.app import build_window
    from exertion.devices.manager import Devices

    out = jack.open_output("nanoKONTROL2 MIDI 1", virtual=True)
    try:
        d = tmp_path / "cardio"
        shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
        devices = Devices(MidiSystem(jack), FakeHid(present=False), poll_s=0.1)
        devices.start()
        w, _ = build_window(d, "bursts", avatar_size=128, devices=devices)
        qtbot.addWidget(w)
        w.show()
        try:
            assert _wait(lambda: devices.midi.status.ok, 15), devices.midi.status
            tr = w.store.annotation.tracks["mouth_stretch"]
            rng = random.Random(7)
            w.seek(1.0)
            out.send(cc(0, 0))                      # picks up at 0
            qtbot.waitUntil(lambda: len(tr) == 1, timeout=5000)
            wrong, lost, again, extra = [], [], 0, 0
            burst = 0
            while burst < 100:
                t = 2.0 + burst * 0.5
                w.seek(t)                           # past the last key: the value held there
                values = [rng.randint(0, 127) for _ in range(5)]
                r0, x0 = devices.midi.received, jack_server.xruns(jack.server_log)
                for v in values:
                    out.send(cc(0, v))
                    time.sleep(0.02)
                    qtbot.wait(0)
                qtbot.waitUntil(lambda: tr.has_key(t), timeout=5000)
                qtbot.wait(60)
                _wait(lambda: devices.midi.received - r0 >= 5, 1.0)
                got = devices.midi.received - r0
                if got < 5:
                    x1 = jack_server.xruns(jack.server_log)
                    if x0 is not None and x1 > x0 and again < 10:
                        again += 1                  # the server missed a cycle: send it again
                        extra += got
                        continue
                    lost.append((burst, got, x0, x1))
                keyed = tr.value_at(t)
                shown = w.panel.sliders["mouth_stretch"].value()
                if abs(keyed - values[-1] / 127) > 1e-6 or abs(shown - values[-1] / 127) > 1e-3:
                    wrong.append((burst, values, round(keyed * 127, 2), round(shown * 127, 2)))
                burst += 1
            assert not wrong, f"{len(wrong)} of 100 bursts ended elsewhere: {wrong[:5]}"
            assert not lost, f"messages lost with no XRun logged by JACK: {lost[:5]}"
            print(f"bursts sent again after a JACK XRun: {again}")
            assert devices.midi.received == 1 + 500 + extra      # none twice, none more
        finally:
            w.shutdown()
    finally:
        out.close()


def test_midi_learn_gives_each_channel_the_fader_moved_and_keeps_it(qtbot, tmp_path,
                                                                    monkeypatch):
    from exertion.annotator.app import build_window
    from exertion.devices.manager import Devices
    from exertion.devices.profile import builtin_profiles, user_profile_dir

    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    fake = FakeMidi([K2])
    devices = Devices(MidiSystem(fake), FakeHid(present=False), poll_s=0.05)
    devices.start()
    w, _ = build_window(d, "alice", avatar_size=128, devices=devices)
    qtbot.addWidget(w)
    try:
        w.show()
        assert _wait(lambda: fake.opened.get(K2) is not None)
        port = fake.opened[K2]
        w.act("midi_learn")
        assert "move the fader for 1 Mouth stretch" in w.statusBar().currentMessage()
        for i, control in enumerate((16, 17, 18, 19)):      # the knobs, say
            port.feed(cc(40, 60))                             # a brush of another control
            port.feed(cc(40, 62))
            for v in (10, 20, 40, 60):
                port.feed(cc(control, v))
            qtbot.waitUntil(lambda: len(w.device_input.learn.learned) == i + 1
                            if w.device_input.learn else True, timeout=3000)
        qtbot.waitUntil(lambda: w.device_input.learn is None, timeout=3000)
        assert "faders 1: CC 16, 2: CC 17, 3: CC 18, 4: CC 19" in w.statusBar().currentMessage()
        assert devices.midi.profile.faders == [16, 17, 18, 19]
        assert 16 not in devices.midi.profile.knobs
        kept = builtin_profiles(user_profile_dir())[0]     # used from now on
        assert kept.name == "nanoKONTROL2" and kept.faders == [16, 17, 18, 19]
        w.seek(3.0)
        port.feed(cc(17, 0))                               # now CC 17 is mouth open
        port.feed(cc(17, 64))
        tr = w.store.annotation.tracks["mouth_open"]
        qtbot.waitUntil(lambda: len(tr) == 1 and abs(tr.values[0] - 64 / 127) < 1e-6,
                        timeout=3000)
        w.act("midi_learn")
        w.act("cancel")
        assert w.device_input.learn is None and not devices.midi.learning
        assert "cancelled" in w.statusBar().currentMessage()
    finally:
        w.shutdown()


def test_midi_learn_without_a_surface_says_so(qtbot, tmp_path, monkeypatch):
    from exertion.annotator.app import build_window

    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    w, _ = build_window(d, "alice", avatar_size=128)
    qtbot.addWidget(w)
    try:
        w.act("midi_learn")
        assert "needs a MIDI surface connected" in w.statusBar().currentMessage()
    finally:
        w.shutdown()


def test_the_router_drives_the_fader_path_without_qt():
    """Device events through the Qt-free router and controller into keys:
    soft takeover, transport buttons, arrival times, the delete button."""
    from exertion.annotation import Annotation
    from exertion.channels import DEFAULT_CHANNELS
    from exertion.controller import Controller
    from exertion.devices import events as ev
    from exertion.devices.router import DeviceRouter
    from exertion.editor import Editor
    from exertion.keying import Keying
    from exertion.session_undo import SessionUndo
    from exertion.transport import Transport

    ed = Editor(Annotation("a", frame_rate=30.0))
    tr = Transport(fps=30.0, duration=60.0)
    ids = [c.id for c in DEFAULT_CHANNELS]
    k = Keying(ed, tr, ids)
    c = Controller(tr, k, ed, SessionUndo(ed, lambda *_: None), DEFAULT_CHANNELS)
    said, changed = [], []
    c.on_say = lambda text, ms=0: said.append(text)
    c.on_change = lambda t, refresh: changed.append(t)
    r = DeviceRouter(c)
    tr.seek(2.0)
    r.handle(ev.ChannelValue(1, 0.0, "test", 10.0))     # at the value there: picked up
    r.handle(ev.ChannelValue(1, 0.5, "test", 10.01))
    assert ed.annotation.track("mouth_open").values.tolist() == [0.5]
    assert changed[-1] == 10.01                           # the view hears of it, with its arrival
    ed.set_key("brows", 2.0, 0.2)                         # another input set brows
    r.handle(ev.ChannelValue(3, 0.9, "test", 11.0))      # far from it: not yet
    assert ed.annotation.track("brows").values.tolist() == [0.2] and r.positions["brows"] == 0.9
    r.handle(ev.Transport("play", "test", 12.0))
    assert tr.playing
    r.handle(ev.Transport("cycle", "test", 12.1))        # loop from here
    assert tr.loop is not None
    r.handle(ev.Transport("play", "test", 12.2))
    tr.set_loop(None)
    tr.play(1.0)
    tr.tick(100.0)
    tr.tick(100.5)                                        # handled at 2.5 s of media time
    k.release_all()
    r.handle(ev.ChannelValue(1, 0.6, "test", 100.2))     # arrived at 2.2 s
    assert ed.annotation.track("mouth_open").has_key(66 / 30)
    k.release_all()
    c.seek(66 / 30)
    r.handle(ev.Button("delete_here", 1, "test", 101.0))   # the S button of mouth open
    assert not ed.annotation.track("mouth_open").has_key(66 / 30)
    c.run("undo")
    assert said[-1].startswith("undone")
