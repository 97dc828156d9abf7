"""The timeline's curves as a keyer reads and handles them: proposals
rescale up and down from the point grabbed, the active channel's curve is
the one grabbed, clicks seek (plot and ruler), equal curves stay visible."""

import shutil

import numpy as np
import pytest

pytest.importorskip("PySide6")
from PySide6.QtCore import QEvent, QPointF, Qt  # noqa: E402
from PySide6.QtGui import QMouseEvent  # noqa: E402
from PySide6.QtWidgets import QApplication  # noqa: E402

from conftest import SAMPLES  # noqa: E402
from exertion.annotator.timeline import rescale  # noqa: E402


@pytest.mark.parametrize("lo,hi,y0,y", [
    (0.0, 1.0, 0.5, 0.75),      # up from the full range: the bottom comes up
    (0.0, 1.0, 0.5, 0.25),      # down: the top comes down
    (0.2, 0.8, 0.5, 0.1),       # below the bottom: the range moves and shrinks onto 0
    (0.3, 0.6, 0.45, 0.9),      # up past what the top can give
    (0.0, 0.4, 0.3, 0.35),
])
def test_the_grabbed_point_follows_the_hand_both_ways(lo, hi, y0, y):
    share = (y0 - lo) / (hi - lo)
    lo2, hi2 = rescale(lo, hi, y0, y, False)
    assert 0 <= lo2 < hi2 <= 1
    assert lo2 + share * (hi2 - lo2) == pytest.approx(y, abs=1e-9)
    assert (lo2, hi2) != (lo, hi)


@pytest.fixture
def window(qtbot, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "cfg"))
    from exertion.annotator.app import build_window

    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    w, _ = build_window(d, "alice", avatar_size=96)
    qtbot.addWidget(w)
    w.resize(1280, 900)
    w.show()
    qtbot.waitUntil(lambda: w.video_view.shown, timeout=20000)
    yield w
    w.shutdown()


def _click(tl, pos, button=Qt.MouseButton.LeftButton):
    vp = tl.viewport()
    for kind, buttons in ((QEvent.Type.MouseButtonPress, button),
                          (QEvent.Type.MouseButtonRelease, Qt.MouseButton.NoButton)):
        p = QPointF(pos)
        QApplication.sendEvent(vp, QMouseEvent(kind, p, vp.mapToGlobal(p), button, buttons,
                                               Qt.KeyboardModifier.NoModifier))


def _at(tl, t, v):
    vb = tl.getPlotItem().getViewBox()
    return tl.mapFromScene(vb.mapViewToScene(QPointF(t, v)))


def test_a_click_on_the_time_ruler_seeks(qtbot, window):
    tl = window.timeline
    tl.getPlotItem().setXRange(0, 60, padding=0)
    qtbot.wait(100)
    axis = tl.getPlotItem().getAxis("bottom").sceneBoundingRect()
    x = tl.mapFromScene(tl.getPlotItem().getViewBox().mapViewToScene(QPointF(42.0, 0))).x()
    _click(tl, QPointF(x, tl.mapFromScene(axis.center()).y()))
    qtbot.wait(50)
    assert window.transport.time == pytest.approx(42.0, abs=0.3)


def test_the_active_channel_is_on_top_thicker_and_equal_curves_both_show(qtbot, window):
    tl = window.timeline
    ed = window.store.editor
    for ch in ("mouth_stretch", "mouth_open"):       # equal values all along
        ed.set_key(ch, 2.0, 0.6)
        ed.set_key(ch, 40.0, 0.6)
    window.keying.select("mouth_open")
    window._refresh(force=True)
    tl.set_tracks(window.store.annotation.tracks)
    tl.getPlotItem().setXRange(0, 60, padding=0)
    qtbot.wait(150)
    on, off = tl.curves["mouth_open"], tl.curves["mouth_stretch"]
    assert on.zValue() > off.zValue()
    assert on.opts["pen"].widthF() > off.opts["pen"].widthF()
    row = int(_at(tl, 20.0, 0.6).y())
    col = int(_at(tl, 20.0, 0.6).x())
    both = tl.grab().toImage()
    off.setVisible(False)
    qtbot.wait(50)
    alone = tl.grab().toImage()
    off.setVisible(True)
    dpr = both.devicePixelRatio()
    near = [(col * dpr, (row + d) * dpr) for d in range(-2, 3)]
    differ = sum(both.pixelColor(int(x), int(y)) != alone.pixelColor(int(x), int(y))
                 for x, y in near)
    assert differ >= 1                # mouth stretch shows through mouth open


def test_a_press_on_overlapping_proposals_grabs_the_active_channels(qtbot, window):
    from exertion.proposal import ProposalLayer, ProposedChannel

    tl = window.timeline
    chans = {c.id: c for c in window.session.channels}
    t = np.linspace(0, 60, 121)
    v = np.full_like(t, 0.5)
    layer = ProposalLayer("assist", {cid: ProposedChannel(chans[cid], t, v, 0.0, 1.0)
                                     for cid in ("mouth_open", "brows")}, 30.0)
    window.proposals = layer
    tl.set_proposals(layer)
    tl.getPlotItem().setXRange(0, 60, padding=0)
    qtbot.wait(100)
    scene = tl.getPlotItem().getViewBox().mapViewToScene(QPointF(20.0, 0.5))
    window.keying.select("brows")
    window._refresh(force=True)
    assert tl.proposal_at(scene) is tl.proposal_curves["brows"]
    window.keying.select("mouth_open")
    window._refresh(force=True)
    assert tl.proposal_at(scene) is tl.proposal_curves["mouth_open"]
    # a click near a proposal curve (not a drag) seeks
    _click(tl, _at(tl, 30.0, 0.52))
    qtbot.wait(50)
    assert window.transport.time == pytest.approx(30.0, abs=0.3)


def _layer(window, t, v):
    from exertion.proposal import ProposalLayer, ProposedChannel

    chans = {c.id: c for c in window.session.channels}
    layer = ProposalLayer("assist", {"mouth_open": ProposedChannel(chans["mouth_open"], t, v,
                                                                   0.0, 1.0)}, 30.0)
    window.proposals = layer
    window.timeline.set_proposals(layer)
    return layer


def test_the_loop_is_a_band_that_drags_and_says_when_it_is_empty(qtbot, window):
    said = []
    window.controller.on_say = lambda text, ms=0: said.append(text)
    window.seek(10.0)
    window.act("loop_in")
    window.act("loop_out")                    # O on I's frame
    assert window.transport.loop is None and "two different frames" in said[-1]
    window.seek(30.0)
    window.act("loop_out")
    assert window.transport.loop == pytest.approx((10.0, 30.0))
    window._refresh(force=True)
    band = window.timeline.loop_band
    assert band.isVisible() and band.getRegion() == pytest.approx((10.0, 30.0))
    band.setRegion((12.0, 28.0))               # as its handles are dragged
    band.sigRegionChangeFinished.emit(band)
    assert window.transport.loop == pytest.approx((12.0, 28.0))
    window.act("loop_clear")
    window._refresh(force=True)
    assert not band.isVisible()
    # T over a loop with nothing proposed in it says so and keys nothing
    _layer(window, np.linspace(0, 5, 11), np.full(11, 0.5))
    window.transport.set_loop(10.0, 30.0)
    window.keying.select("mouth_open")
    msg = window.accept_proposals(["mouth_open"])
    assert "nothing proposed in the loop" in msg
    assert len(window.store.annotation.tracks["mouth_open"]) == 0


def test_accepting_over_a_loop_changes_nothing_outside_it(qtbot, window):
    ed = window.store.editor
    ed.set_key("mouth_open", 5.0, 0.2)
    ed.set_key("mouth_open", 20.0, 0.4)
    ed.set_key("mouth_open", 40.0, 0.3)
    ed.set_key("brows", 2.0, 0.1)               # keys only before the loop: held after
    tracks = window.store.annotation.tracks
    outside = np.r_[np.arange(0, 10 - 1 / 30, 1 / 30), np.arange(30 + 2 / 30, 60, 1 / 30)]
    before = {c: tracks[c].sample(outside) for c in ("mouth_open", "brows")}
    t = np.linspace(0, 60, 601)
    _layer(window, t, 0.5 + 0.4 * np.sin(t))
    from exertion.proposal import ProposedChannel

    ch = {c.id: c for c in window.session.channels}["brows"]
    window.proposals.channels["brows"] = ProposedChannel(ch, t, 0.5 + 0.3 * np.cos(t), 0, 1)
    window.transport.set_loop(10.0, 30.0)
    msg = window.accept_proposals(["mouth_open", "brows"])
    assert msg.startswith("accepted")
    for c in ("mouth_open", "brows"):
        assert np.allclose(tracks[c].sample(outside), before[c]), c
        inside = tracks[c].between(10.0, 30.0)
        assert len(inside) > 100
    window.act("undo")                           # one step
    assert len(tracks["mouth_open"]) == 3 and len(tracks["brows"]) == 1


def test_a_dragged_key_stops_before_its_neighbour_and_the_curve_follows_the_drag(qtbot,
                                                                                window):
    said = []
    window.timeline.said.connect(said.append)
    ed = window.store.editor
    ed.write_run("brows", [1.0, 2.0, 3.0], [0.2, 0.8, 0.4])
    window.keying.select("brows")
    window._refresh(force=True)
    tl = window.timeline
    tl.set_tracks(window.store.annotation.tracks)
    tl.getPlotItem().setXRange(0, 5, padding=0)
    qtbot.wait(100)
    tl.select_key("brows", 2.0)
    tl.preview_move(0.5, 0.0)                          # mid-drag: the curve is redrawn
    x, y = tl.curves["brows"].getData()
    assert y[np.argmin(np.abs(x - 2.5))] == pytest.approx(0.8, abs=0.01)
    assert not said
    tl.preview_move(3.0, 0.0)                          # past the key at 3 s
    assert said and "keep their order" in said[-1]
    tl.finish_move(3.0, 0.0)
    tr = window.store.annotation.tracks["brows"]
    assert tr.times.tolist() == pytest.approx([1.0, 3.0 - 1 / 30, 3.0])
    assert tr.values.tolist() == pytest.approx([0.2, 0.8, 0.4])
