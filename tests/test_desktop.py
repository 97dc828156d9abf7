"""The annotator as a desktop application: menus, layout on laptop screens,
the key file's checks, the theme, banners, the first open's name."""

import shutil

import numpy as np
import pytest

pytest.importorskip("PySide6")
from PySide6.QtCore import Qt  # noqa: E402

from conftest import SAMPLES  # noqa: E402
from exertion.errors import InputError  # noqa: E402


@pytest.fixture
def config(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    return tmp_path / "config" / "exertion"


@pytest.fixture
def session_dir(tmp_path):
    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    return d


def _open(qtbot, session_dir, name="ann", size=None):
    from exertion.annotator.app import build_window

    w, msgs = build_window(session_dir, name, avatar_size=128)
    qtbot.addWidget(w)
    if size:
        w.resize(*size)
    w.show()
    qtbot.waitUntil(lambda: w.video_view.shown, timeout=20000)
    return w, msgs


@pytest.mark.parametrize("size", [(1024, 700), (1366, 768)])
def test_the_timeline_keeps_over_a_third_of_a_laptop_screen(qtbot, session_dir, config, size):
    w, _ = _open(qtbot, session_dir, size=size)
    try:
        qtbot.wait(100)
        assert w.height() == size[1]
        assert w.timeline.height() >= 0.35 * size[1] - 20, w.timeline.height()
        # the legend sits beside the plot, not over its first seconds
        assert w.legend.isVisible() and w.timeline.getPlotItem().legend is None
        assert w.splitter.count() == 3 and not w.splitter.childrenCollapsible()
    finally:
        w.shutdown()


def test_the_held_value_is_drawn_before_the_first_and_after_the_last_key(qtbot, session_dir,
                                                                         config):
    w, _ = _open(qtbot, session_dir)
    try:
        w.store.editor.set_key("brows", 30.0, 0.4)
        w.timeline.getPlotItem().setXRange(0, 60, padding=0)
        w.timeline.set_tracks(w.store.annotation.tracks)
        x, y = w.timeline.curves["brows"].getData()
        assert x.min() <= 0.1 and x.max() >= 59.9         # one key: a line across the view
        assert np.allclose(y, 0.4)
    finally:
        w.shutdown()


def test_menus_name_the_undo_step_and_the_status_bar_says_what_was_undone(qtbot, session_dir,
                                                                         config):
    from exertion.annotator.menus import name_undo_steps

    w, _ = _open(qtbot, session_dir)
    try:
        titles = [a.text() for a in w.menuBar().actions()]
        assert titles == ["&File", "&Edit", "&View", "&Devices", "&Help"]
        assert w.menu_actions["quit"].text().endswith("\tCtrl+Q")
        w.seek(3.0)
        w.panel.sliders["brows"].slider.setValue(500)
        w.keying.release_all()
        name_undo_steps(w, w.menu_actions)
        assert w.menu_actions["undo"].text().startswith("Undo Brows key at 00:03.000\t")
        assert not w.menu_actions["redo"].isEnabled()
        w.menu_actions["undo"].trigger()
        assert len(w.store.annotation.tracks["brows"]) == 0
        assert w.statusBar().currentMessage() == "undone: Brows key at 00:03.000"
        name_undo_steps(w, w.menu_actions)
        assert w.menu_actions["redo"].text().startswith("Redo Brows key at 00:03.000")
        w.act("undo")
        assert w.statusBar().currentMessage() == "nothing to undo"
    finally:
        w.shutdown()


def test_ctrl_q_quits_and_saves(qtbot, session_dir, config):
    import json

    w, _ = _open(qtbot, session_dir)
    w.seek(2.0)
    w.panel.sliders["mouth_open"].slider.setValue(300)
    qtbot.keyClick(w, Qt.Key.Key_Q, Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: not w.isVisible(), timeout=3000)
    data = json.loads((session_dir / "annotations" / "ann.json").read_text())
    ch = next(c for c in data["channels"] if c["id"] == "mouth_open")
    assert ch["values"] == [0.3]


def test_view_zoom_keeps_the_playhead_in_view(qtbot, session_dir, config):
    w, _ = _open(qtbot, session_dir)
    try:
        w.seek(90.0)
        vb = w.timeline.getPlotItem().getViewBox()
        w.act("zoom_all")
        assert vb.viewRange()[0][1] - vb.viewRange()[0][0] == pytest.approx(180, abs=1)
        w.act("zoom_in")
        x0, x1 = vb.viewRange()[0]
        assert x1 - x0 == pytest.approx(90, abs=1) and x0 <= 90 <= x1
    finally:
        w.shutdown()


def test_a_session_opens_on_its_first_minute_with_its_heart_rate_shown(qtbot, session_dir,
                                                                       config):
    """The heart-rate log's own span (the whole recording) does not become
    the timeline's zoom: it opens on the first minute, with the heart-rate
    axis fitted to the log's beats per minute."""
    w, _ = _open(qtbot, session_dir)
    try:
        assert w.transport.duration > 120
        assert w.timeline.hr_curve.xData is not None and len(w.timeline.hr_curve.xData) > 10
        assert w.timeline.getPlotItem().getViewBox().viewRange()[0] == pytest.approx([0, 60])
        lo, hi = w.timeline.hr_view.viewRange()[1]
        bpm = w.timeline.hr_curve.yData
        assert lo < bpm.min() < bpm.max() < hi and hi - lo < bpm.max() - bpm.min() + 20
    finally:
        w.shutdown()


def test_banners_close(qtbot, session_dir, config):
    w, _ = _open(qtbot, session_dir)
    try:
        w.show_banner("something to say")
        assert w.banner.isVisible()
        qtbot.mouseClick(w.banner.close_button, Qt.MouseButton.LeftButton)
        assert not w.banner.isVisible() and w.banner.text() == ""
    finally:
        w.shutdown()


def test_one_dark_theme_throughout(qtbot, session_dir, config):
    from PySide6.QtGui import QPalette
    from PySide6.QtWidgets import QApplication

    w, _ = _open(qtbot, session_dir)
    try:
        pal = QApplication.instance().palette()
        assert pal.color(QPalette.ColorRole.Window).lightness() < 60
        img = w.grab().toImage()
        # the controls at the bottom are dark too (they were Qt's light grey)
        c = img.pixelColor(img.width() // 2, img.height() - 40)
        assert c.lightness() < 90, c.name()
    finally:
        w.shutdown()


def test_help_lists_every_key_escaped_and_names_the_real_key_file(qtbot, session_dir, config):
    w, _ = _open(qtbot, session_dir)
    try:
        text = w.help.toPlainText()
        assert "previous key (any channel)" in text and "<" in text
        assert str(config / "keys.toml") in text
    finally:
        w.shutdown()


# -- the key file ------------------------------------------------------------------

def _keys(config, text):
    config.mkdir(parents=True, exist_ok=True)
    (config / "keys.toml").write_text(text, encoding="utf-8")


def test_a_key_file_with_problems_names_each_and_takes_no_lock(qtbot, session_dir, config):
    from exertion.annotator.app import build_window

    _keys(config, '[keys]\nplay_pause = "W"\nundo = "Ctrl+Bogus"\nfly = "X"\n')
    with pytest.raises(InputError) as e:
        build_window(session_dir, "ann", avatar_size=128)
    msg = str(e.value)
    assert "keys.undo: 'Ctrl+Bogus' is not a key name" in msg
    assert "keys.fly: unknown action" in msg
    assert "keys.play_pause: W is already the key of ch2_up" in msg
    assert not (session_dir / "annotations" / ".ann.lock").exists()


def test_a_remap_that_moves_the_other_action_too_is_fine(config):
    from exertion.annotator.bindings import load_bindings

    _keys(config, '[keys]\nplay_pause = "W"\nch2_up = "Y"\n')
    table = load_bindings(config / "keys.toml")
    assert table["W"] == "play_pause" and table["Y"] == "ch2_up"
    assert table["Del"] == "delete_key"         # Qt's spelling of Delete reaches it too


# -- the first open ---------------------------------------------------------------------

def test_the_name_is_asked_on_first_open_not_taken_from_the_login(monkeypatch):
    from PySide6.QtWidgets import QInputDialog, QMessageBox

    from exertion.annotator.app import ask_annotator

    answers = iter([("bad name!", True), ("Dana", True)])
    asked = []

    def fake(parent, title, label, text=""):
        asked.append(text)
        return next(answers)

    monkeypatch.setattr(QInputDialog, "getText", staticmethod(fake))
    monkeypatch.setattr(QMessageBox, "warning", staticmethod(lambda *a: None))
    assert ask_annotator() == "Dana"
    assert asked == ["", "bad name!"]                 # empty, never the login
    monkeypatch.setattr(QInputDialog, "getText", staticmethod(lambda *a, **k: ("", False)))
    assert ask_annotator() is None


def test_recent_sessions_are_remembered_newest_first(config, session_dir, tmp_path):
    from exertion.annotator import settings

    other = tmp_path / "other"
    shutil.copytree(session_dir, other)
    settings.remember_session(session_dir)
    settings.remember_session(other)
    settings.remember_session(session_dir)
    assert settings.recent_sessions() == [str(session_dir.resolve()), str(other.resolve())]
    shutil.rmtree(other)
    assert settings.recent_sessions() == [str(session_dir.resolve())]


def test_ctrl_z_after_a_sync_nudge_undoes_the_nudge_not_a_key(qtbot, session_dir, config):
    w, _ = _open(qtbot, session_dir)
    try:
        w.seek(100.0)
        w.panel.sliders["brows"].slider.setValue(500)
        w.keying.release_all()
        w.seek(2.0)                                          # the key is out of view now
        before = w.session.sync.hr_offset_s
        w.sync_panel.nudge(0.01)
        assert w.session.sync.hr_offset_s == round(before + 0.01, 6)
        qtbot.keyClick(w, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
        assert w.session.sync.hr_offset_s == before
        assert len(w.store.annotation.tracks["brows"]) == 1
        assert w.statusBar().currentMessage() == "undone: sync nudge"
        w.act("redo")
        assert w.session.sync.hr_offset_s == round(before + 0.01, 6)
    finally:
        w.shutdown()


def test_decimated_markers_change_only_near_an_edit():
    """Zoomed out over many keys, a key written mid-span changes the markers
    drawn only around it (so the edit repaints a strip, not the timeline)."""
    from exertion.annotator.timeline import changed_points, decimate

    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0, 180, 5000))
    v = rng.uniform(0, 1, 5000)
    before = decimate(t, v, 0.0, 180.0, bins=600)
    assert len(before[0]) <= 600 and before[0][0] == t[0]
    assert np.all(np.diff(before[0]) > 0)                  # evenly over the span
    assert np.percentile(np.diff(before[0]), 95) < 3 * 180 / 600
    at = np.searchsorted(t, 90.0)
    t2, v2 = np.insert(t, at, 90.0), np.insert(v, at, 0.5)
    lo, hi = changed_points(*before, *decimate(t2, v2, 0.0, 180.0, bins=600))
    assert 89.0 < lo <= hi < 91.0


def test_a_long_keying_draws_a_bounded_number_of_markers_and_keeps_its_peaks(qtbot):
    from exertion.annotator.timeline import MAX_MARKERS, Timeline
    from exertion.channels import DEFAULT_CHANNELS
    from exertion.track import Track

    n = 81_000                                 # 45 minutes keyed on every frame
    t = np.arange(n) / 30.0
    v = np.zeros(n)
    v[40_000] = 1.0                            # one frame's peak
    tl = Timeline(DEFAULT_CHANNELS, n / 30.0, 30.0)
    qtbot.addWidget(tl)
    tracks = {c.id: Track(t, v, frame_rate=30.0) for c in DEFAULT_CHANNELS}
    tl.getPlotItem().setXRange(0, n / 30.0, padding=0)
    tl.set_tracks(tracks)
    for c in DEFAULT_CHANNELS:
        assert len(tl.keys[c.id].x) <= MAX_MARKERS
        x, y = tl.curves[c.id].getData()
        assert len(x) <= 2000 and y.max() == 1.0     # the peak survives the envelope
    tl.getPlotItem().setXRange(1330, 1336, padding=0)   # zoomed in: every key, exactly
    tl.set_tracks(tracks)
    assert len(tl.keys["brows"].x) == 6 * 30 + 1


def _shown_timeline(qtbot, tracks_of):
    """A 120 s Timeline at 900x300 on screen, its tracks made by
    ``tracks_of(channels)``; (timeline, tracks, shown) where ``shown()`` is
    its pixels as the screen has them."""
    from PySide6.QtGui import QImage
    from PySide6.QtWidgets import QApplication

    from exertion.annotator.timeline import Timeline
    from exertion.channels import DEFAULT_CHANNELS

    tl = Timeline(DEFAULT_CHANNELS, 120.0, 30.0)
    qtbot.addWidget(tl)
    tl.resize(900, 300)
    tl.show()
    tracks = tracks_of(DEFAULT_CHANNELS)
    tl.set_tracks(tracks)
    app = QApplication.instance()

    def shown():
        app.processEvents()
        q = app.primaryScreen().grabWindow(tl.winId()).toImage()
        q = q.convertToFormat(QImage.Format.Format_RGB32)
        return np.array(q.constBits()).reshape(q.height(), q.width(), 4)[..., :3].copy()

    qtbot.waitUntil(lambda: shown().std() > 0, timeout=5000)
    return tl, tracks, shown


def test_the_playhead_repaints_a_strip_that_matches_a_whole_repaint(qtbot):
    """The curves and key markers draw only the strip the playhead uncovers:
    after a sweep of partial repaints the window's pixels are those of a full
    repaint, and an edit sets only the edited channel's curve again."""
    from PySide6.QtWidgets import QApplication

    from exertion.track import Track

    rng = np.random.default_rng(0)
    tl, tracks, shown = _shown_timeline(qtbot, lambda channels: {
        c.id: Track(np.sort(rng.uniform(0, 120, 80)), rng.uniform(0, 1, 80)) for c in channels})
    app = QApplication.instance()
    for t in np.arange(5.0, 40.0, 0.07):
        tl.set_playhead(float(t))
        app.processEvents()
    tl.set_playhead(50.0)
    swept = shown()
    tl.viewport().repaint()
    whole = shown()
    assert (np.abs(swept.astype(int) - whole.astype(int)).sum(axis=2) > 0).sum() == 0
    # the curve of a linear channel is its keys, held flat beyond them
    x, y = tl.curves["brows"].getData()
    tr = tracks["brows"]
    inside = (tr.times >= x[0]) & (tr.times <= x[-1])
    assert np.allclose(np.interp(tr.times[inside], x, y), tr.values[inside])
    # an edit on one channel sets that channel's curve only
    before = {c: tl.curves[c].getData()[0] for c in tl.curves}
    tracks["brows"]._insert(np.array([30.01]), np.array([0.5]))
    tl.set_tracks(tracks)
    after = {c: tl.curves[c].getData()[0] for c in tl.curves}
    assert [c for c in after if after[c] is not before[c]] == ["brows"]
    # and repaints only between the new key's neighbours, pixel for pixel as
    # a whole repaint draws it, also a new highest value (the curves' bounds
    # are the timeline's, whatever their data)
    from PySide6.QtCore import QEvent, QObject

    class Regions(QObject):
        seen = []

        def eventFilter(self, obj, ev):
            if ev.type() == QEvent.Type.Paint:
                self.seen.append(ev.region().boundingRect().width())
            return False

    spy = Regions()
    tl.viewport().installEventFilter(spy)
    shown()
    for channel, t, v in (("mouth_open", 33.3, 0.4), ("eye_squint", 12.1, 0.05),
                          ("mouth_open", 33.9, 0.6), ("brows", 20.0, 1.0)):
        spy.seen.clear()
        tracks[channel]._insert(np.array([t]), np.array([v]))
        tl.set_tracks(tracks)
        partial = shown()
        assert spy.seen and max(spy.seen) < 0.25 * tl.viewport().width(), spy.seen
        tl.viewport().repaint()
        assert (np.abs(partial.astype(int) - shown().astype(int)).sum(axis=2) > 0).sum() == 0
    tl.viewport().removeEventFilter(spy)


def test_exercises_are_shaded_and_named_and_time_stays_in_seconds(qtbot):
    """Each exercise is a band over the whole height with its name (and
    load) at its top left; scrolled across, a band's partial repaints are
    its whole repaint, pixel for pixel. The time axis says seconds at any
    zoom (pyqtgraph's SI prefix made 45 minutes "time (ks)")."""
    import pyqtgraph as pg

    from exertion.annotator.timeline import Timeline
    from exertion.channels import DEFAULT_CHANNELS
    from exertion.session import Exercise

    tl, _, shown = _shown_timeline(qtbot, lambda channels: {})
    bare = shown()
    tl.set_exercises([Exercise(10.0, 30.0, "treadmill walk", "cardio"),
                      Exercise(40.0, 50.0, "squat", "strength", load_kg=40.0, where="barbell")])
    img = shown()
    vb = tl.getPlotItem().getViewBox()

    def px(t, v):
        p = tl.mapFromScene(vb.mapViewToScene(pg.Point(t, v)))
        return p.y(), p.x()

    for t in (12.1, 28.3, 42.1):                            # shaded top to bottom
        for v in (0.05, 0.5, 0.9):
            y, x = px(t, v)
            assert np.abs(img[y, x].astype(int) - bare[y, x]).sum() > 20, (t, v)
    for t in (7.3, 36.1, 57.7):                             # and nowhere else
        y, x = px(t, 0.5)
        assert (img[y, x] == bare[y, x]).all(), t
    # the names: light text just inside each band's top left, the second a row lower
    for t0, t1, v in ((10.0, 20.0, 1.05), (40.0, 50.0, 0.99)):
        (y0, x0), (_, x1) = px(t0, v), px(t1, v)
        patch = img[y0:y0 + 22, x0:x1].astype(int).sum(axis=2)
        assert (patch > 3 * 150).sum() > 40, (t0, (patch > 450).sum())
    assert tl.bands.bands[1][3] == "squat · 40 kg barbell"
    # scroll across, strip by strip, then repaint the whole
    for x in np.arange(0.0, 30.0, 0.5):
        vb.setXRange(x, x + 60.0, padding=0)
        shown()
    swept = shown()
    tl.viewport().repaint()
    assert (np.abs(swept.astype(int) - shown().astype(int)).sum(axis=2) > 0).sum() == 0
    long = Timeline(DEFAULT_CHANNELS, 2700.0, 30.0)         # 45 minutes, zoomed out
    qtbot.addWidget(long)
    long.resize(900, 300)
    long.show()
    long.getPlotItem().getViewBox().setXRange(0.0, 2700.0, padding=0)
    qtbot.wait(10)
    axis = long.getPlotItem().getAxis("bottom")
    assert "time (s)" in axis.labelString()
    assert axis.tickStrings([0.0, 1000.0], axis.autoSIPrefixScale * axis.scale, 1000.0) == ["0", "1000"]


def test_memory_is_settled_once_the_workers_have_set_up(qtbot, monkeypatch):
    """Not at a fixed time: the avatar worker's imports and first render make
    many objects, and settled before them a full collection over them
    stalled the UI; nor for a window already closed."""
    from exertion.annotator import app

    settled = []
    monkeypatch.setattr(app, "settle_memory", lambda: settled.append(1))
    monkeypatch.setattr(app, "SETTLE_AFTER_MS", 50)
    monkeypatch.setattr(app, "SETTLE_POLL_MS", 20)

    class Window:
        closed = False
        ready = False

        def workers_ready(self):
            return self.ready

    w = Window()
    app.settle_when_ready(w)
    qtbot.wait(300)
    assert settled == []                        # still setting up
    w.ready = True
    qtbot.waitUntil(lambda: settled == [1], timeout=2000)
    gone = Window()
    gone.ready, gone.closed = True, True
    app.settle_when_ready(gone)
    qtbot.wait(200)
    assert settled == [1]


def test_settling_hides_what_is_alive_from_the_collector_and_still_collects_new_garbage():
    import gc
    import weakref

    from exertion.annotator.app import settle_memory

    class Node:
        pass

    try:
        settle_memory()
        assert gc.get_freeze_count() > 1000          # the start-up's objects
        a = Node()
        a.me = a                                     # a cycle made after settling
        gone = weakref.ref(a)
        del a
        gc.collect()
        assert gone() is None
    finally:
        gc.unfreeze()


@pytest.mark.parametrize("antialias", [False, True])
def test_a_wide_curve_drawn_as_thin_strokes_looks_like_qts_own(qtbot, antialias):
    """Curves two pixels wide are drawn as one-pixel strokes side by side
    (Qt fills a wider line's outline, 5-25 times as slow): the pixels they
    cover are those Qt's own wide stroke covers (0.93-0.98 of them alike),
    dashed ones nearly."""
    import pyqtgraph as pg
    from PySide6.QtCore import Qt

    from exertion.annotator.timeline import _Curve

    rng = np.random.default_rng(3)
    x = np.linspace(0, 10, 300)
    y = 0.5 + 0.33 * (np.sin(x) + rng.normal(0, 0.1, len(x)))     # intensities
    y[140:150] = np.nan                                  # a gap, as ghosts have

    def drawn(cls, style):
        w = pg.PlotWidget(background="#000")
        qtbot.addWidget(w)
        w.resize(600, 300)
        w.getPlotItem().hideAxis("left")
        w.getPlotItem().hideAxis("bottom")
        w.setRange(xRange=(0, 10), yRange=(0.0, 1.0), padding=0)
        w.addItem(cls(x, y, pen=pg.mkPen("#fff", width=2, style=style), antialias=antialias,
                      connect="finite"))
        w.show()
        img = w.grab().toImage()
        a = np.array([[img.pixelColor(i, j).red() for i in range(0, img.width())]
                      for j in range(0, img.height())])
        return a > 100

    # dashes fall a pixel or two apart along a jagged curve: 0.70-0.74
    for style, alike in ((Qt.PenStyle.SolidLine, 0.9), (Qt.PenStyle.DashLine, 0.65)):
        ours = drawn(lambda *a, **k: _Curve(10.0, *a, **k), style)
        qts = drawn(pg.PlotCurveItem, style)
        assert qts.sum() > 1000
        overlap = (ours & qts).sum() / (ours | qts).sum()
        assert overlap > alike, (style, overlap)
        assert abs(int(ours.sum()) - int(qts.sum())) < 0.2 * qts.sum()


def test_a_jump_of_the_playhead_draws_its_two_places_not_the_span_between(qtbot,
                                                                          monkeypatch):
    """A seek exposes the playhead's old and new places, two strips far
    apart: the curves and markers draw just those (the bounding rect of both
    is most of the timeline), and the pixels are those of a whole repaint."""
    from exertion.annotator import timeline as T
    from exertion.track import Track

    rng = np.random.default_rng(3)
    tl, tracks, shown = _shown_timeline(qtbot, lambda channels: {
        c.id: Track(np.sort(rng.uniform(0, 120, 1500)), rng.uniform(0, 1, 1500))
        for c in channels})
    tl.getPlotItem().setXRange(0, 120, padding=0)
    tl.set_playhead(10.0)
    qtbot.wait(100)                              # the axes settle: the view's place is known
    shown()
    drawn = []
    inner = T._device_xy
    monkeypatch.setattr(T, "_device_xy",
                        lambda m, x, y: drawn.append(np.array(x)) or inner(m, x, y))
    tl.set_playhead(100.0)
    jumped = shown()
    assert len(drawn) >= 8                       # four curves and four channels' markers
    x = np.concatenate(drawn)
    near = 3.0                                   # s: about 22 px, pens, dots and padding
    assert ((np.abs(x - 10.0) <= near) | (np.abs(x - 100.0) <= near)).all()
    assert (np.abs(x - 10.0) < 0.5).any() and (np.abs(x - 100.0) < 0.5).any()
    monkeypatch.undo()
    tl.viewport().repaint()
    assert (np.abs(jumped.astype(int) - shown().astype(int)).sum(axis=2) > 0).sum() == 0


def test_the_view_follows_the_playhead_on_its_own_turn_of_the_event_loop(qtbot):
    """A playhead moved out of view (playing on, a seek) is followed a few
    ms later, apart from the seek and the rest of the window's repaint,
    with the playhead a fifth into the view; back in view by then, the view
    stays."""
    from exertion.annotator.timeline import FOLLOW_MS
    from exertion.track import Track

    tl, tracks, shown = _shown_timeline(qtbot, lambda channels: {
        "brows": Track(np.array([10.0, 90.0]), np.array([0.2, 0.8]))})
    vb = tl.getPlotItem().getViewBox()
    tl.getPlotItem().setXRange(0, 40, padding=0)
    tl.set_playhead(70.0)
    assert vb.viewRange()[0] == pytest.approx([0, 40])      # not in the same stretch
    qtbot.waitUntil(lambda: vb.viewRange()[0] != pytest.approx([0, 40]),
                    timeout=FOLLOW_MS + 1000)
    assert vb.viewRange()[0] == pytest.approx([62, 102])
    tl.set_playhead(110.0)                                    # out, and back before it follows
    tl.set_playhead(80.0)
    qtbot.wait(FOLLOW_MS + 60)
    assert vb.viewRange()[0] == pytest.approx([62, 102])


def test_keys_added_past_the_last_repaint_only_a_strip(qtbot):
    """Keying new ground adds keys past the last one; the markers' bounding
    rect is the timeline's extent, so that repaints a strip around the new
    key, not the whole timeline (up to 38 ms), and the strip matches a whole
    repaint."""
    from PySide6.QtCore import QEvent, QObject, QPointF
    from PySide6.QtWidgets import QApplication

    from exertion.track import Track

    rng = np.random.default_rng(1)
    tl, tracks, shown = _shown_timeline(qtbot, lambda channels: {
        c.id: Track(np.sort(rng.uniform(0, 30, 40)), rng.uniform(0, 1, 40)) for c in channels})
    app = QApplication.instance()

    class Paints(QObject):
        widths, rects = [], []

        def eventFilter(self, obj, ev):
            if ev.type() == QEvent.Type.Paint:
                self.rects.append(ev.region().boundingRect())
                self.widths.append(self.rects[-1].width())
            return False
    paints = Paints()
    tl.viewport().installEventFilter(paints)
    vb = tl.getPlotItem().getViewBox()
    first_key = vb.mapViewToDevice(QPointF(float(tracks["brows"].times[0]), 0.5)).x()
    tracks["brows"]._insert(np.array([30.5]), np.array([0.9]))
    tl.set_tracks(tracks)
    for _ in range(5):
        app.processEvents()
    for t in (31.0, 31.5):                   # keying on past the last key, the fader held
        paints.widths.clear()
        paints.rects.clear()
        tracks["brows"]._insert(np.array([t]), np.array([0.9]))
        tl.set_tracks(tracks)
        for _ in range(5):
            app.processEvents()
        assert paints.widths
        lefts = [r.left() for r in paints.rects]
        assert min(lefts) > first_key + 100, (t, paints.rects)   # not from the first key on
    assert max(paints.widths) < 0.1 * tl.viewport().width(), paints.widths
    keyed = shown()
    tl.viewport().repaint()
    assert (np.abs(keyed.astype(int) - shown().astype(int)).sum(axis=2) > 0).sum() == 0


def test_a_scroll_paints_the_timeline_once_and_as_drawn_afresh(qtbot):
    """Scrolling (the playhead leaving the view while playing, a seek, a
    pan) paints the timeline once, not once more straight after for
    pyqtgraph's lazy move of the view's contents; the axes, drawn from
    pixmaps kept between paints, look as drawn directly."""
    from PySide6.QtCore import QEvent, QObject
    from PySide6.QtWidgets import QApplication, QGraphicsItem

    from exertion.track import Track

    rng = np.random.default_rng(5)
    tl, tracks, shown = _shown_timeline(qtbot, lambda channels: {
        c.id: Track(np.sort(rng.uniform(0, 120, 300)), rng.uniform(0, 1, 300))
        for c in channels})
    app = QApplication.instance()
    tl.getPlotItem().setXRange(0, 40, padding=0)
    qtbot.wait(100)

    class Paints(QObject):
        n = 0

        def eventFilter(self, obj, ev):
            if ev.type() == QEvent.Type.Paint:
                self.n += 1
            return False
    paints = Paints()
    tl.viewport().installEventFilter(paints)
    for x0 in (50.0, 20.0, 70.0):
        paints.n = 0
        tl.set_playhead(x0 + 5)
        tl.getPlotItem().setXRange(x0, x0 + 40, padding=0)
        qtbot.wait(60)
        assert paints.n == 1, (x0, paints.n)
    scrolled = shown()
    for axis in ("left", "bottom", "right"):
        tl.getPlotItem().getAxis(axis).setCacheMode(QGraphicsItem.CacheMode.NoCache)
    tl.viewport().repaint()
    app.processEvents()
    assert (np.abs(scrolled.astype(int) - shown().astype(int)).sum(axis=2) > 0).sum() == 0


def test_key_markers_are_drawn_at_their_keys_and_found_under_the_pointer(qtbot):
    """Each key is a dot of its channel's colour where the key is on screen;
    the pointer over a key finds it (nearest first) and its tooltip names it;
    between keys it finds none."""
    from PySide6.QtCore import QPointF
    from PySide6.QtGui import QColor

    from exertion.track import Track

    times = np.array([10.0, 10.4, 30.0, 60.0, 90.0])
    values = np.array([0.2, 0.2, 0.5, 0.8, 0.35])
    tl, tracks, shown = _shown_timeline(qtbot, lambda channels: {
        "brows": Track(times, values)})
    tl.set_active("brows")                           # the others' markers are dimmed
    tl.getPlotItem().setXRange(0, 120, padding=0)
    qtbot.wait(100)                                  # the axes settle: the view's place is known
    tl.viewport().repaint()
    img = shown()
    vb = tl.getPlotItem().getViewBox()
    keys = tl.keys["brows"]
    colour = QColor(next(c for c in tl.channels if c.id == "brows").colour)
    want = np.array([colour.blue(), colour.green(), colour.red()])     # shown() is BGR
    for t, v in zip(times, values):
        p = tl.mapFromScene(vb.mapViewToScene(QPointF(t, v)))
        assert np.abs(img[p.y(), p.x()].astype(int) - want).max() <= 12, (t, img[p.y(), p.x()])
        assert keys.keys_at(QPointF(t, v))[0] == t
    # between two keys under 3 px apart, nearer the second: both, the second first
    assert 0.4 / keys.pixelWidth() < 3
    assert list(keys.keys_at(QPointF(10.25, 0.2))) == [10.4, 10.0]
    assert len(keys.keys_at(QPointF(45.0, 0.6))) == 0
    assert len(keys.keys_at(QPointF(30.0, 0.9))) == 0        # right time, wrong value

    from PySide6.QtTest import QTest

    def hover(t, v):                  # the real pointer, through pyqtgraph's scene
        QTest.mouseMove(tl.viewport(), tl.mapFromScene(vb.mapViewToScene(QPointF(t, v))))
        qtbot.wait(20)
    hover(60.0, 0.8)
    assert vb.toolTip() == "Brows key: 0.80 at 01:00.000  frame 1800"
    hover(45.0, 0.6)
    assert vb.toolTip() == ""


def test_messages_stack_at_most_two_lines_each_closable(qtbot, session_dir, config):
    w, _ = _open(qtbot, session_dir, size=(1024, 700))
    try:
        for i in range(4):
            w.show_banner(f"message {i} " + "long words " * 30)
        qtbot.wait(50)
        rows = [r for r in w.banner.rows if r.isVisible()]
        assert len(rows) == 2 and rows[1].more.text() == "+2 more"
        assert all(r.label.fontMetrics().horizontalAdvance(r.label.text()) <= r.label.width() + 2
                   for r in rows)                    # one line each, elided
        assert w.banner.height() < 70
        qtbot.mouseClick(rows[1].close, Qt.MouseButton.LeftButton)     # the second goes
        assert [m.split()[1] for m in w.banner.messages] == ["0", "2", "3"]
        qtbot.mouseClick(w.banner.rows[0].close, Qt.MouseButton.LeftButton)
        assert w.banner.rows[0].text.startswith("message 2") and w.banner.rows[1].more.text() == ""
    finally:
        w.shutdown()
