"""Keys go where the person looks: menus, fields and dialogs keep theirs, the
keying surface takes the bound keys (offscreen Qt, the real window)."""

import shutil

import pytest

pytest.importorskip("PySide6")
from PySide6.QtCore import Qt, QTimer  # noqa: E402
from PySide6.QtWidgets import QApplication  # noqa: E402

from conftest import SAMPLES  # noqa: E402


@pytest.fixture
def window(qtbot, tmp_path):
    from exertion.annotator.app import build_window

    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    w, _ = build_window(d, "alice", avatar_size=128)
    qtbot.addWidget(w)
    w.show()
    w.activateWindow()
    qtbot.waitUntil(lambda: w.video_view.shown and w.avatar_view.shown, timeout=20000)
    yield w
    w.shutdown()


def _keys(w):
    return {c: w.store.annotation.tracks[c].times.tolist() for c in w.channel_ids}


def _focus(w):
    return QApplication.focusWidget()


def test_the_window_starts_with_the_keys_on_the_keying_surface(qtbot, window):
    assert _focus(window) is window.timeline
    assert window.status_keys.text() == "keys: keying"
    window.seek(11.0)
    qtbot.keyClick(_focus(window), Qt.Key.Key_Up)
    assert window.store.annotation.tracks["mouth_stretch"].value_at(11.0) == pytest.approx(0.05)


def test_an_open_menu_gets_its_arrows_and_esc_closes_it(qtbot, window):
    window.seek(11.0)
    before = _keys(window)
    frame = window.transport.frame
    menu = window.menuBar().actions()[0].menu()          # File
    seen = {}

    def in_menu():
        popup = QApplication.activePopupWidget()
        seen["open"] = popup is menu
        qtbot.keyClick(popup, Qt.Key.Key_Down)
        qtbot.keyClick(popup, Qt.Key.Key_Down)
        qtbot.keyClick(popup, Qt.Key.Key_Right)
        seen["active"] = popup.activeAction()
        qtbot.keyClick(popup, Qt.Key.Key_Escape)
        seen["after_esc"] = QApplication.activePopupWidget()
    QTimer.singleShot(200, in_menu)
    menu.popup(window.mapToGlobal(window.rect().center()))
    qtbot.waitUntil(lambda: "after_esc" in seen, timeout=5000)
    assert seen["open"]
    assert seen["active"] is not None                # the menu's own highlight moved
    assert seen["after_esc"] is None                 # Esc closed it
    assert _keys(window) == before                   # no key was set or undone
    assert window.transport.frame == frame           # Right did not step


def test_a_spin_box_keeps_its_keys_until_enter_then_keying_keys_key(qtbot, window):
    window.seek(11.0)
    box = window.sync_panel.offset
    box.setFocus()
    assert "typing into the heart-rate sync offset" in window.status_keys.text()
    box.lineEdit().selectAll()
    qtbot.keyClicks(box.lineEdit(), "3.5")
    qtbot.keyClick(box.lineEdit(), Qt.Key.Key_Up)     # the box's own: 3.51
    assert _keys(window)["mouth_stretch"] == []
    qtbot.keyClick(box.lineEdit(), Qt.Key.Key_Return)
    qtbot.waitUntil(lambda: _focus(window) is window.timeline, timeout=2000)
    assert window.session.sync.hr_offset_s == pytest.approx(3.51)
    assert window.status_keys.text() == "keys: keying"
    qtbot.keyClick(_focus(window), Qt.Key.Key_Up)
    qtbot.keyClick(_focus(window), Qt.Key.Key_Up)
    qtbot.keyClick(_focus(window), Qt.Key.Key_Q)      # channel 1 up once more
    assert window.session.sync.hr_offset_s == pytest.approx(3.51)
    assert window.store.annotation.tracks["mouth_stretch"].value_at(11.0) == \
        pytest.approx(0.15)


def test_esc_leaves_a_field_without_taking_what_was_typed(qtbot, window):
    box = window.jump_box
    box.setFocus()
    box.lineEdit().selectAll()
    qtbot.keyClicks(box.lineEdit(), "99")
    qtbot.keyClick(box.lineEdit(), Qt.Key.Key_Escape)
    assert _focus(window) is window.timeline
    assert box.value() == 10 and window.controller.jump_frames == 10
    frame = window.transport.frame
    qtbot.keyClick(_focus(window), Qt.Key.Key_Right)
    assert window.transport.frame == frame + 1


def test_a_slider_with_focus_keys_the_active_channel_not_its_own(qtbot, window):
    window.seek(4.0)
    slider = window.panel.sliders["brows"].slider
    slider.setFocus()
    qtbot.keyClick(slider, Qt.Key.Key_Up)
    assert window.store.annotation.tracks["mouth_stretch"].value_at(4.0) == pytest.approx(0.05)
    assert len(window.store.annotation.tracks["brows"]) == 0


def test_save_works_from_a_field_by_its_shortcut(qtbot, window):
    window.seek(3.0)
    window.panel.sliders["brows"].slider.setValue(400)
    window.jump_box.setFocus()
    qtbot.keyClick(window.jump_box.lineEdit(), Qt.Key.Key_S, Qt.KeyboardModifier.ControlModifier)
    assert not window.store.dirty
    assert "saved" in window.statusBar().currentMessage()


def test_the_timeline_menu_is_exertions_own_and_the_axes_come_back(qtbot, window):
    p = window.timeline.getPlotItem()
    assert not p.menuEnabled() and not p.getViewBox().menuEnabled()
    assert not p.autoBtn.isVisible()
    window.seek(6.0)
    window.store.editor.set_key("brows", 6.0, 0.5)
    window._refresh(force=True)
    window.timeline.set_tracks(window.store.annotation.tracks)
    from exertion.annotator.timeline_menu import build_menu

    menu = build_menu(window, 6.0, [("brows", 6.0)])
    texts = [a.text() for a in menu.actions()]
    assert texts[0] == "Delete the Brows key at 00:06.000  frame 180"
    assert "Interpolation of Brows" in texts and "Whole video" in texts
    menu.actions()[0].trigger()
    assert len(window.store.annotation.tracks["brows"]) == 0
    window.act("undo")
    assert len(window.store.annotation.tracks["brows"]) == 1
    p.getViewBox().setYRange(-5, 5, padding=0)
    window.act("zoom_all")
    (x0, x1), (y0, y1) = p.getViewBox().viewRange()
    assert (y0, y1) == pytest.approx((-0.02, 1.05)) and x0 == pytest.approx(0)
    assert x1 == pytest.approx(window.transport.duration)


def test_the_keys_help_lists_each_key_once_and_closes_with_esc(qtbot, window):
    window.act("help")
    assert window.help.isVisible()
    text = window.help.toPlainText()
    assert "make channel 5 active" not in text          # four channels
    assert "make channel 4 active" in text
    assert "Backspace, Del\ndelete the selected" in text       # Delete and Del: one key, once
    from exertion.annotator.bindings import help_rows

    keys = [k for ks, _ in help_rows(window.bindings, 4) for k in ks.split(", ")]
    assert len(keys) == len(set(keys))
    window.help.activateWindow()
    qtbot.waitUntil(lambda: window.help.isActiveWindow(), timeout=2000)
    qtbot.keyClick(window.help, Qt.Key.Key_Escape)
    assert not window.help.isVisible()


def test_reopening_returns_to_the_last_time_and_zoom(qtbot, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "cfg"))
    from exertion.annotator.app import build_window

    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    w, _ = build_window(d, "alice", avatar_size=96)
    qtbot.addWidget(w)
    w.seek(47.3)
    w.timeline.getPlotItem().setXRange(40.0, 52.0, padding=0)
    t = w.transport.time
    w.shutdown()
    w2, _ = build_window(d, "alice", avatar_size=96)
    qtbot.addWidget(w2)
    try:
        assert w2.transport.time == pytest.approx(t)
        assert w2.timeline.getPlotItem().getViewBox().viewRange()[0] == pytest.approx(
            [40.0, 52.0], abs=0.01)
    finally:
        w2.shutdown()
    w3, _ = build_window(d, "bob", avatar_size=96)      # another annotator: from the start
    qtbot.addWidget(w3)
    try:
        assert w3.transport.time == 0.0
    finally:
        w3.shutdown()
