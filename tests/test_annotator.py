"""The annotator window, for real: offscreen Qt, real video, real rendering."""

import json
import shutil
import time

import numpy as np
import pytest

pytest.importorskip("PySide6")
from PySide6.QtCore import Qt  # noqa: E402

from conftest import SAMPLES  # noqa: E402


@pytest.fixture
def session_dir(tmp_path):
    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    return d


@pytest.fixture
def window(qtbot, session_dir):
    from exertion.annotator.app import build_window

    w, _ = build_window(session_dir, "alice", avatar_size=256)
    qtbot.addWidget(w)
    w.show()
    qtbot.waitUntil(lambda: w.video_view.shown and w.avatar_view.shown, timeout=20000)
    yield w
    w.shutdown()


def _on_disk(session_dir, channel):
    data = json.loads((session_dir / "annotations" / "alice.json").read_text())
    ch = next(c for c in data["channels"] if c["id"] == channel)
    return list(zip(ch["times"], ch["values"]))


def test_seek_shows_that_frame(qtbot, window):
    window.seek(10.0)
    qtbot.waitUntil(lambda: window._shown_frame == 300, timeout=10000)
    assert window.time_label.text().startswith("00:10.00")


def test_slider_sets_a_key_that_reaches_the_file_and_undo_removes_it(qtbot, window,
                                                                     session_dir):
    window.seek(5.0)
    window.panel.sliders["brows"].slider.setValue(600)
    assert window.store.annotation.tracks["brows"].times.tolist() == [5.0]
    window.act("save")
    assert _on_disk(session_dir, "brows") == [(5.0, 0.6)]
    assert "◆" in window.panel.sliders["brows"].key_label.text()
    window.act("undo")
    window.act("save")
    assert _on_disk(session_dir, "brows") == []


def test_keyboard_moves_the_playhead_and_keys_channels(qtbot, window):
    window.seek(2.0)
    qtbot.keyClick(window, Qt.Key.Key_Right)
    assert window.transport.frame == 61
    qtbot.keyClick(window, Qt.Key.Key_Left, Qt.KeyboardModifier.ShiftModifier)
    assert window.transport.frame == 31
    qtbot.keyClick(window, Qt.Key.Key_2)
    assert window.keying.active_channel == "mouth_open"
    for _ in range(4):
        qtbot.keyClick(window, Qt.Key.Key_Up)
    assert window.store.annotation.tracks["mouth_open"].values.tolist() == [pytest.approx(0.2)]
    assert len(window.store.editor.history.undo_steps) == 1  # quick presses: one gesture
    qtbot.keyClick(window, Qt.Key.Key_R)  # channel 4 up
    assert window.store.annotation.tracks["brows"].values.tolist() == [pytest.approx(0.05)]
    qtbot.keyClick(window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert len(window.store.annotation.tracks["brows"]) == 0


def test_playing_the_avatar_is_drawn_once_a_video_frame_and_follows_the_faders(qtbot, window):
    """The pose changes on every 15 ms tick while playing; the avatar is asked
    for once per video frame (at most AVATAR_PLAYING_HZ), not per tick, and
    the values it is asked for follow a moved fader within a frame or two."""
    from exertion.annotator.window import AVATAR_PLAYING_HZ

    asked = []
    inner = window.avatar.request
    window.avatar.request = lambda req: (asked.append((window.transport.frame, req[0])),
                                         inner(req))
    window.seek(20.0)
    window.act("play_pause")
    slider = window.panel.sliders["mouth_stretch"].slider
    t0 = time.perf_counter()
    for i in range(20):
        slider.setValue(100 + 40 * i)
        qtbot.wait(25)
    window.act("play_pause")
    elapsed = time.perf_counter() - t0
    frames = [f for f, _ in asked]
    assert len(asked) >= 5
    assert len(asked) <= len(set(frames)) + 2          # once a frame (and after the pause)
    assert len(asked) <= AVATAR_PLAYING_HZ * elapsed + 3
    assert asked[-1][1]["mouth_stretch"] == pytest.approx(slider.value() / 1000, abs=0.02)


def test_play_advances_time_and_writes_keys_along_a_moved_slider(qtbot, window):
    window.seek(20.0)
    window.act("play_pause")
    slider = window.panel.sliders["mouth_stretch"].slider
    for i in range(30):
        slider.setValue(300 + 15 * i)
        qtbot.wait(30)
    qtbot.wait(500)  # held for 300 ms, then released and thinned
    window.act("play_pause")
    assert window.transport.time > 20.8
    tr = window.store.annotation.tracks["mouth_stretch"]
    assert 2 <= len(tr) < 30
    assert tr.times[0] >= 20.0 and tr.times[-1] > 20.6
    v = tr.sample(np.linspace(tr.times[0], tr.times[-1], 20))
    assert v[-1] > v[0] + 0.3  # the ramp is in the curve


def test_pass_mode_refuses_other_channels(qtbot, window):
    window.act("pass_mode")
    assert window.keying.pass_mode and window.keying.active_channel == "mouth_stretch"
    window.seek(3.0)
    window.panel.sliders["brows"].slider.setValue(800)
    assert len(window.store.annotation.tracks["brows"]) == 0
    assert not window.panel.sliders["brows"].slider.isEnabled()
    window.panel.sliders["mouth_stretch"].slider.setValue(400)
    assert len(window.store.annotation.tracks["mouth_stretch"]) == 1
    assert "PASS" in window.mode_label.text()


def test_the_avatar_region_changes_when_a_channel_moves(qtbot, window, tmp_path):
    before = window.avatar_view.grab().toImage()
    shown = window.avatar_view.shown
    window.seek(1.0)
    window.panel.sliders["mouth_open"].slider.setValue(1000)
    qtbot.waitUntil(lambda: window.avatar_view.shown > shown, timeout=10000)
    qtbot.wait(50)
    after = window.avatar_view.grab().toImage()
    w, h = before.width(), before.height()
    diff = sum(before.pixel(x, y) != after.pixel(x, y)
               for x in range(0, w, 4) for y in range(0, h, 4))
    assert diff > 50
    window.grab().save(str(tmp_path / "mouth-open.png"))


def test_crash_recovery_is_reported_on_reopening(qtbot, session_dir):
    from exertion.annotator.app import build_window
    from exertion.io.session_file import load_session
    from exertion.io.store import AnnotationStore

    store = AnnotationStore.open(load_session(session_dir), "alice", frame_rate=30.0,
                                 autosave_s=1e9)
    store.editor.set_key("brows", 1.0, 0.5)
    store.editor.set_key("brows", 2.0, 0.6)
    store.journal.close()  # killed: no save, no unlock
    store.lock._file.close()
    w, messages = build_window(session_dir, "alice", avatar_size=128)
    qtbot.addWidget(w)
    try:
        assert "recovered 2 unsaved edits from the journal" in messages
        assert "recovered 2 unsaved edits" in w.banner.text()
        assert w.store.annotation.tracks["brows"].times.tolist() == [1.0, 2.0]
    finally:
        w.shutdown()


def test_a_second_window_on_the_same_annotator_is_refused(qtbot, window, session_dir):
    from exertion.annotator.app import build_window
    from exertion.errors import LockedError

    with pytest.raises(LockedError, match="open in another exertion"):
        build_window(session_dir, "alice")


def test_demo_copies_a_sample_and_runs_without_a_screen(tmp_path):
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    env["XDG_DATA_HOME"] = str(tmp_path / "data")
    env["XDG_CONFIG_HOME"] = str(tmp_path / "config")
    r = subprocess.run([sys.executable, "-m", "exertion", "demo", "--annotator", "dana"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    demo = tmp_path / "data" / "exertion" / "demo" / "cardio"
    assert (demo / "session.toml").is_file() and (demo / "video.mp4").is_file()
    assert "no screen: saved a screenshot" in r.stdout
    assert (demo / "annotator-screenshot.png").stat().st_size > 10_000
    assert (demo / "annotations" / "dana.json").is_file()
    assert not (SAMPLES / "cardio" / "annotations" / "dana.json").exists()  # bundle untouched
    assert not (SAMPLES / "cardio" / "annotator-screenshot.png").exists()
    assert "dana" in (tmp_path / "config" / "exertion" / "settings.toml").read_text()


def test_timeline_selects_drags_and_deletes_keys(qtbot, window):
    ed = window.store.editor
    ed.write_run("eye_squint", [1.0, 2.0, 3.0], [0.2, 0.4, 0.6])
    window._refresh()
    qtbot.wait(120)
    window._refresh()
    tl = window.timeline
    tl.select_key("eye_squint", 2.0)
    tl.select_key("eye_squint", 3.0, add=True)
    tl.finish_move(0.5, 0.1)  # what a finished drag does: one edit
    tr = window.store.annotation.tracks["eye_squint"]
    assert tr.times.tolist() == pytest.approx([1.0, 2.5, 3.5])
    assert tr.values.tolist() == pytest.approx([0.2, 0.5, 0.7])
    assert tl.selection == {("eye_squint", 2.5), ("eye_squint", 3.5)}
    window.act("delete_key")
    assert tr.times.tolist() == [1.0]
    window.act("undo")
    assert len(tr) == 3
    window.act("help")
    assert window.help.isVisible() and "J" in window.help.toPlainText()


def test_sync_panel_finds_the_beep_and_nudges_the_heart_rate_curve(qtbot, session_dir):
    from exertion.annotator.app import build_window
    from exertion.io.session_file import load_session, update_session_file

    update_session_file(session_dir, "sync", {"method": "none", "hr_offset_s": None,
                                              "confidence": None})
    window, _ = build_window(session_dir, "alice", avatar_size=128)
    qtbot.addWidget(window)
    window.show()
    try:
        _sync_panel_checks(qtbot, window, session_dir, load_session)
    finally:
        window.shutdown()


def _sync_panel_checks(qtbot, window, session_dir, load_session):
    panel = window.sync_panel
    assert panel.isVisibleTo(window) and panel.state.text() == "not synced"
    x = window.timeline.hr_curve.getData()[0]
    assert x is None or len(x) == 0
    panel.detect()
    qtbot.waitUntil(lambda: panel.state.text().startswith("auto"), timeout=20000)
    truth = json.loads((session_dir / "truth.json").read_text())["beep"]["video_time_s"]
    assert abs(window.session.sync.hr_offset_s - truth) < 0.001
    x0 = window.timeline.hr_curve.getData()[0][0]
    panel.nudge(1 / 30)
    x1 = window.timeline.hr_curve.getData()[0][0]
    assert x1 - x0 == pytest.approx(1 / 30, abs=1e-6)
    assert window.session.sync.method == "manual"
    panel.save()
    s = load_session(session_dir)
    assert s.sync.method == "manual" and s.sync.hr_offset_s == pytest.approx(truth + 1 / 30,
                                                                             abs=1e-3)


def test_blind_pose_mode_keys_only_at_the_poses(qtbot, tmp_path):
    from exertion.annotator.app import build_window
    from exertion.io.poses import load_pose_set
    from exertion.io.session_file import load_session

    d = tmp_path / "s"
    shutil.copytree(SAMPLES / "cardio", d)
    poses = load_pose_set(load_session(d), "poses18")
    w, _ = build_window(d, "newbie", poses_name="poses18", avatar_size=128)
    qtbot.addWidget(w)
    try:
        assert w.transport.time == pytest.approx(poses[0])
        assert "BLIND" in w.mode_label.text()
        w.act("next_key")
        assert w.transport.time == pytest.approx(poses[1])
        w.panel.sliders["brows"].slider.setValue(700)
        assert w.store.annotation.tracks["brows"].times.tolist() == [pytest.approx(poses[1])]
        w.seek(poses[1] + 0.5)
        w.panel.sliders["brows"].slider.setValue(300)  # between poses: refused
        assert len(w.store.annotation.tracks["brows"]) == 1
        w.timeline.set_tracks(w.store.annotation.tracks)
        assert len(w.timeline.keys["brows"].x) == 1  # only this annotator's own keys
    finally:
        w.shutdown()


def test_a_models_prediction_shows_as_ghost_curves_scaled_by_the_keyed_maximum(qtbot,
                                                                               session_dir):
    from exertion.annotator.app import build_window
    from exertion.trainer.predict import load_default_model

    w, messages = build_window(session_dir, "alice", avatar_size=128, model="default")
    qtbot.addWidget(w)
    w.show()
    try:
        assert any("bundled model" in m and "prediction" in m for m in messages)
        ghosts = {c: w.timeline.ghost_curves[c].getData() for c in w.channel_ids}
        t, v = ghosts["mouth_open"]
        assert len(t) > 100 and np.nanmax(v) <= 1 and np.nanmin(v) >= 0
        # nothing keyed yet: the model's own units; the run (45-125 s) above the walk
        run, walk = v[(t > 100) & (t < 124)], v[(t > 10) & (t < 40)]
        assert np.nanmean(run) > np.nanmean(walk) + 0.1
        expected = w.timeline._ghost.normalised["mouth_open"]
        assert np.allclose(v, expected, equal_nan=True)
        # a key sets the annotator's maximum: the ghost scales to it
        w.seek(60.0)
        w.change("mouth_open", 0.5, 60.0)
        w._refresh(force=True)
        qtbot.waitUntil(lambda: np.allclose(w.timeline.ghost_curves["mouth_open"].getData()[1],
                                            np.clip(0.5 * expected, 0, 1), equal_nan=True),
                        timeout=5000)
        w.act("toggle_ghost")
        assert not w.timeline.ghost_visible
        w.act("toggle_ghost")
        assert w.timeline.ghost_visible
        assert load_default_model().provenance["generated_data"] is True
    finally:
        w.shutdown()


def test_a_model_that_cannot_be_used_is_a_message_not_a_failure(qtbot, session_dir, tmp_path):
    from exertion.annotator.app import build_window

    w, messages = build_window(session_dir, "alice", avatar_size=128, model=str(tmp_path))
    qtbot.addWidget(w)
    try:
        assert any("model prediction not shown" in m and "no manifest.json" in m
                   for m in messages)
        assert w.timeline._ghost is None
        w.act("toggle_ghost")   # says why instead of failing
        assert "no model prediction" in w.banner.text()
    finally:
        w.shutdown()


def test_dragging_a_key_past_the_start_stops_it_at_0_s(qtbot, window, session_dir):
    """A real mouse drag on the timeline, 1 s to the left of a key at 0.3 s:
    the key lands at 0 s, and the saved file stays readable by every command."""
    from PySide6.QtCore import QPointF
    from PySide6.QtTest import QTest

    from exertion.io.inspect import check_session

    ed = window.store.editor
    ed.write_run("brows", [0.3, 2.0], [0.5, 0.6])
    window._refresh()
    tl = window.timeline
    tl.getPlotItem().setXRange(-1, 3, padding=0)
    qtbot.wait(200)
    vb = tl.getPlotItem().getViewBox()

    def at(t, v):
        return tl.mapFromScene(vb.mapViewToScene(QPointF(t, v)))
    start, end = at(0.3, 0.5), at(-0.7, 0.5)
    view = tl.viewport()
    QTest.mousePress(view, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, start)
    for k in range(1, 11):
        QTest.mouseMove(view, start + (end - start) * (k / 10))
        qtbot.wait(15)
    QTest.mouseRelease(view, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, end)
    qtbot.wait(100)
    tr = window.store.annotation.tracks["brows"]
    assert tr.times.tolist() == [0.0, 2.0]
    window.store.save()
    assert all(t >= 0 for t, _ in _on_disk(session_dir, "brows"))
    _, problems, _ = check_session(session_dir)
    assert problems == []


def test_the_annotator_opens_in_a_real_x_window_that_fits_a_laptop_screen(tmp_path):
    """Under Xvfb (1366x768, a laptop's screen) with Qt's xcb platform: the
    display check passes, the window opens no larger than the screen."""
    import os
    import shutil as sh
    import subprocess
    import sys
    import time

    from PIL import Image

    if sh.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (Debian xvfb; .ci/run installs it)")
    from exertion.annotator.platform import missing_xcb_libraries

    if missing_xcb_libraries():
        pytest.skip(f"Qt's xcb libraries are missing: {missing_xcb_libraries()}")
    display = f":{90 + os.getpid() % 100}"
    x = subprocess.Popen(["Xvfb", display, "-screen", "0", "1366x768x24"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.5)
        d = tmp_path / "strength"
        sh.copytree(SAMPLES / "strength", d, ignore=sh.ignore_patterns("annotations"))
        env = {**os.environ, "DISPLAY": display, "QT_QPA_PLATFORM": "xcb",
               "XDG_CONFIG_HOME": str(tmp_path / "config")}
        shot = tmp_path / "x.png"
        r = subprocess.run([sys.executable, "-m", "exertion", "annotate", str(d), "--annotator",
                            "xw", "--screenshot", str(shot), "--quit-after", "3"],
                           capture_output=True, text=True, env=env, timeout=180)
        assert r.returncode == 0, r.stderr
        w, h = Image.open(shot).size
        assert w <= 1366 and h <= 768 and w >= 1000
    finally:
        x.terminate()
        try:
            x.wait(2)
        except subprocess.TimeoutExpired:
            x.kill()


def _still_burst_settle(qtbot, worker, n):
    """Start ``worker`` (an AvatarWorker logging (detail, asked, ...) per
    image): a first image, stillness, ``n`` changes 50 ms apart, then wait
    for the settled redraw (asked NaN)."""
    import time

    from exertion.annotator.workers import SETTLE_S

    w = worker
    w.start()
    try:
        w.request(({"mouth_open": 0.0}, time.perf_counter()))
        qtbot.waitUntil(lambda: len(w.log) == 1, timeout=10000)    # set up, first image
        time.sleep(SETTLE_S * 2)
        for v in np.linspace(0.1, 0.9, n):
            w.request(({"mouth_open": float(v)}, time.perf_counter()))
            time.sleep(SETTLE_S / 3)
        qtbot.waitUntil(lambda: bool(w.log) and w.log[-1][1] != w.log[-1][1], timeout=10000)
    finally:
        w.stop()


def test_the_avatar_is_drawn_light_while_poses_come_quickly_and_full_once_still(qtbot):
    """Fader moves in quick succession are drawn from the lighter mesh; once
    the pose holds still it is drawn again at full detail, unasked."""

    from exertion.annotator.workers import AvatarWorker
    from exertion.viewer.procedural import build_head

    class Recording(AvatarWorker):
        log = []

        def _show(self, img, asked):
            self.log.append((self.renderer.detail, asked, img.shape[:2]))
            super()._show(img, asked)

    # shown 64 px high: the light image is 0.75 of that (48), not of the 96 drawn
    w = Recording(build_head(), 96, size_of=lambda: (120, 64))
    _still_burst_settle(qtbot, w, 6)
    details = [d for d, _, _ in w.log[1:]]
    assert details[0] == "full"                  # a first change after stillness
    assert "light" in details[1:-1]              # the burst
    assert details[-1] == "full"                 # the settled pose, redrawn (asked NaN)
    assert sum(a != a for _, a, _ in w.log) == 1
    sizes = {d: {s for e, _, s in w.log if e == d} for d in ("full", "light")}
    assert sizes == {"full": {(96, 96)}, "light": {(48, 48)}}


def test_a_burst_of_changes_is_drawn_light_on_a_machine_that_draws_slowly(qtbot):
    """Whether a change is quick follows when the changes were made: with
    each image taking longer than the settling time to draw (a loaded
    machine), a burst is still drawn light, then the settled pose at full
    detail (judged by when the thread got to them, every image was full and
    the settled redraw never came)."""
    import time

    from exertion.annotator.workers import SETTLE_S, AvatarWorker
    from exertion.viewer.procedural import build_head

    class Slow(AvatarWorker):
        log = []

        def setup(self):
            super().setup()
            render = self.renderer.render

            def slowly(*a, **kw):
                time.sleep(SETTLE_S * 1.5)
                return render(*a, **kw)
            self.renderer.render = slowly

        def _show(self, img, asked):
            self.log.append((self.renderer.detail, asked))
            super()._show(img, asked)

    w = Slow(build_head(), 64)
    _still_burst_settle(qtbot, w, 10)
    details = [d for d, _ in w.log[1:]]
    assert details[0] == "full"                   # the first change, after stillness
    assert set(details[1:-1]) == {"light"}        # the rest of the burst
    assert details[-1] == "full" and w.log[-1][1] != w.log[-1][1]


def test_stepping_back_while_paused_prefetches_backwards(qtbot, window):
    """The prefetcher decodes the way the playhead travels, stepping too
    (stepping back used to hint forwards when paused)."""
    asked = []
    inner = window.frames.request
    window.frames.request = lambda req: (asked.append(req[:2]), inner(req))
    window.seek(5.0)
    qtbot.wait(30)
    for _ in range(3):
        window.act("frame_back")
        window._refresh()
    assert [d for _, d in asked[-3:]] == [-1, -1, -1]
    window.act("frame_forward")
    window._refresh()
    assert asked[-1][1] == 1
    window.act("frame_back")
    window.seek(1.0)                    # far back: a seek, not travel (no groups decoded behind)
    assert asked[-2][1] == -1 and asked[-1][1] == 1


def test_a_key_press_is_keyed_where_it_arrived_not_where_it_was_handled(qtbot, window):
    """Playing, a key press that waited 150 ms for the UI thread (its window
    system stamp says when it came) keys the media time of its arrival."""
    import time

    from PySide6.QtCore import QEvent
    from PySide6.QtGui import QKeyEvent

    def press(stamp_ms):
        ev = QKeyEvent(QEvent.Type.KeyPress, Qt.Key.Key_Up, Qt.KeyboardModifier.NoModifier)
        ev.setTimestamp(stamp_ms)
        return ev

    window.seek(10.0)
    window.act("play_pause")
    window.transport.tick(time.perf_counter())   # playing from now
    window.handle_key(press(5000), True)         # the anchor: handled as it came
    window.keying.release_all()
    time.sleep(0.25)                             # came 0.1 s later, handled 0.15 s after that
    window.transport.tick(time.perf_counter())
    media_when_handled = window.transport.time
    window.handle_key(press(5100), True)
    window.act("play_pause")
    track = window.store.annotation.tracks["mouth_stretch"]
    later = [t for t in track.times.tolist() if t > 10.05]
    assert media_when_handled > 10.2 and later, track.times
    assert later[0] == pytest.approx(media_when_handled - 0.15, abs=0.04)


def test_the_stamp_clock_recovers_arrivals_from_device_stamps():
    from exertion.devices.clock import StampClock

    c = StampClock()
    assert c.arrival(0, 5.0) == 5.0                       # no stamp: when seen
    assert c.arrival(1000, 10.0) == 10.0                  # the anchor
    assert c.arrival(1100, 10.25) == pytest.approx(10.1)  # seen 150 ms late
    assert c.arrival(1200, 10.2) == pytest.approx(10.2)   # never later than seen
    assert c.arrival(900, 11.0) == 11.0                   # stamps went back: start again


def test_annotate_shows_the_head_it_is_given_and_refuses_a_bad_one_in_one_line(tmp_path):
    import os
    import subprocess
    import sys

    from conftest import shared

    ict = shared("head/ict-face-arkit.glb")
    folder = tmp_path / "s"
    shutil.copytree(SAMPLES / "cardio", folder, ignore=shutil.ignore_patterns("annotations"))
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    env["XDG_CONFIG_HOME"] = str(tmp_path / "config")
    bad = tmp_path / "head.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00 not really")
    r = subprocess.run([sys.executable, "-m", "exertion", "annotate", str(folder),
                        "--annotator", "dana", "--head", str(bad)],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2 and "Traceback" not in r.stderr         # bad input: exit 2
    assert len(r.stderr.strip().splitlines()) == 1 and "head.glb" in r.stderr
    assert not (folder / "annotations" / "dana.json").exists()     # nothing opened

    shots = {}
    for name, head in (("built-in", None), ("ict", ict)):
        shot = tmp_path / f"{name}.png"
        cmd = [sys.executable, "-m", "exertion", "annotate", str(folder), "--annotator", "dana",
               "--quit-after", "3", "--screenshot", str(shot)]
        r = subprocess.run(cmd + (["--head", str(head)] if head else []),
                           capture_output=True, text=True, env=env, timeout=300)
        assert r.returncode == 0, r.stderr
        shots[name] = shot.read_bytes()
    assert shots["built-in"] != shots["ict"]              # another face in the window


def test_file_avatar_swaps_the_head_remembers_it_and_says_what_it_lacks(qtbot, window,
                                                                        session_dir):
    from gltf_maker import textured_quad

    from exertion.annotator.app import build_window

    face = textured_quad(session_dir / "quad.glb")          # only jawOpen: mouth_open
    window.view_actions.choose_avatar(str(face))
    assert window.head.name == "quad"
    note = window.avatar_note.text()
    assert window.avatar_note.isVisibleTo(window) and "Mouth stretch" in note and \
        "Brows" in note and "Mouth open" not in note
    qtbot.waitUntil(lambda: window.avatar.head is window.head, timeout=20000)
    shown = window.avatar_view.shown
    window.panel.sliders["mouth_open"].slider.setValue(800)  # the new head is drawn
    qtbot.waitUntil(lambda: window.avatar_view.shown > shown, timeout=20000)
    assert 'head = "quad.glb"' in (session_dir / "session.toml").read_text()
    window.shutdown()
    again, messages = build_window(session_dir, "alice", avatar_size=128)
    try:
        assert again.head.name == "quad" and messages == []   # remembered for the session
    finally:
        again.shutdown()


def test_a_bad_avatar_file_changes_nothing_and_says_why(qtbot, window, session_dir):
    bad = session_dir / "broken.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00 not really")
    before = window.head
    window.view_actions.choose_avatar(str(bad))
    assert window.head is before and "avatar not changed" in window.banner.text()
    assert "broken.glb" in window.banner.text()
    assert "[avatar]" not in (session_dir / "session.toml").read_text()
    assert not window.avatar_note.isVisibleTo(window)         # the built-in head has all four


def test_a_session_avatar_that_is_gone_opens_the_built_in_head_and_says_so(session_dir):
    from exertion.annotator.app import build_window

    with open(session_dir / "session.toml", "a") as f:
        f.write('\n[avatar]\nhead = "elsewhere/gone.glb"\n')
    w, messages = build_window(session_dir, "alice", avatar_size=128)
    try:
        assert w.head.name != "gone" and any("avatar not shown" in m and "gone.glb" in m
                                             for m in messages)
        assert "avatar not shown" in w.banner.text()
    finally:
        w.shutdown()
