"""Where the keyboard goes: to what the person is looking at.

Keys belong to the widget that has focus. The keying surface (the video,
the avatar, the timeline and the channel sliders) takes the bound keys:
arrows, letters and digits key, step and select there, before a slider or
the timeline would use them for themselves. Everything else keeps its own
keys: an open menu or context menu, a dialog, and a field (a spin box, a
text field) get their arrows, Enter and Esc as Qt delivers them. In a
field, Esc gives up the edit and Enter commits it; both hand the keys back
to the surface, where the window starts. Window commands with Ctrl, Alt or
an F key are also the menu entries' own shortcuts (``menus.py``), so that
Ctrl+S or Ctrl+Q work from a field too.

An event filter on the surface's widgets, not on the application: a key
reaches it only when one of them, or the window itself, has focus.
"""

from __future__ import annotations

from typing import Callable

from PySide6.QtCore import QEvent, QObject, Qt, QTimer, Signal
from PySide6.QtWidgets import QAbstractSpinBox, QApplication, QComboBox, QLineEdit, QWidget

FOCUS_RING = "#4a8fe7"         # the colour of the frame round the focused part
_ENTER = (Qt.Key.Key_Return, Qt.Key.Key_Enter)


def focus_ring_css(selector: str) -> str:
    """A style sheet that frames ``selector`` while it has focus (and keeps
    the frame's room when not, so nothing moves)."""
    return (f"{selector} {{ border: 2px solid transparent; }} "
            f"{selector}:focus {{ border: 2px solid {FOCUS_RING}; }}")


def field_of(widget: QWidget | None) -> QWidget | None:
    """The field ``widget`` belongs to (a spin box's own line edit is the
    spin box), or None when it is no field."""
    w = widget
    while w is not None:
        if isinstance(w, (QAbstractSpinBox, QComboBox)):
            return w
        if isinstance(w, QLineEdit) and not isinstance(w.parentWidget(),
                                                       (QAbstractSpinBox, QComboBox)):
            return w
        w = w.parentWidget()
    return None


class KeyingSurface(QObject):
    """The widgets where bound keys key, and the fields that hand the keys
    back. ``handle(event, pressed)`` does the bound action and says whether
    the key was one."""

    focus_moved = Signal(str)      # a line saying where the keys go now

    def __init__(self, window: QWidget, handle: Callable[[object, bool], bool]):
        super().__init__(window)
        self.window = window
        self.handle = handle
        self.widgets: list[QWidget] = []
        self.home: QWidget | None = None
        window.installEventFilter(self)
        app = QApplication.instance()
        app.focusChanged.connect(self._focus_changed)

    # -- set-up ----------------------------------------------------------------------
    def add(self, *widgets: QWidget, home: bool = False) -> None:
        """Widgets of the keying surface (``home``: the one given focus when
        the keys come back)."""
        for w in widgets:
            self.widgets.append(w)
            if w.focusPolicy() == Qt.FocusPolicy.NoFocus:
                w.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
            w.installEventFilter(self)
            for child in w.findChildren(QWidget):
                if field_of(child) is None:
                    child.installEventFilter(self)
            if home or self.home is None:
                self.home = w

    def add_fields(self) -> None:
        """Every field now in the window gives the keys back on Esc and Enter;
        a spin box takes its value on Enter (or leaving it), not at each
        digit typed."""
        for w in self.window.findChildren(QWidget):
            if field_of(w) is w:
                w.installEventFilter(self)
                if isinstance(w, QAbstractSpinBox):
                    w.setKeyboardTracking(False)
                edit = w.lineEdit() if isinstance(w, (QAbstractSpinBox, QComboBox)) else None
                if edit is not None:
                    edit.installEventFilter(self)

    def focus(self) -> None:
        """Give the keys back to the surface."""
        if self.home is not None:
            self.home.setFocus(Qt.FocusReason.OtherFocusReason)

    # -- where focus is ----------------------------------------------------------------
    def owns(self, widget: QWidget | None) -> bool:
        """Whether keys for ``widget`` are the surface's: the window itself
        (nothing focused) or a widget of the surface, not a field in it."""
        if widget is None or widget is self.window:
            return True
        if field_of(widget) is not None:
            return False
        w = widget
        while w is not None:
            if w in self.widgets:
                return True
            w = w.parentWidget()
        return False

    def where(self) -> str:
        focus = QApplication.focusWidget()
        field = field_of(focus)
        if field is not None:
            name = field.accessibleName() or field.toolTip().split("\n")[0] or "a field"
            return f"keys: typing into {name} (Esc or Enter gives them back)"
        return "keys: keying"

    def _focus_changed(self, _old, _new) -> None:
        self.focus_moved.emit(self.where())

    # -- keys ---------------------------------------------------------------------------
    def eventFilter(self, obj, ev) -> bool:
        kind = ev.type()
        if kind not in (QEvent.Type.KeyPress, QEvent.Type.KeyRelease):
            return False
        field = field_of(obj) if isinstance(obj, QWidget) else None
        if field is not None:
            return self._field_key(field, ev)
        app = QApplication.instance()
        if app.activePopupWidget() is not None or app.activeModalWidget() is not None:
            return False                # a menu or a dialog has the keyboard
        if not self.owns(QApplication.focusWidget()):
            return False                # the key is on its way up from a field
        if not self.window.isActiveWindow():
            return False
        return self.handle(ev, kind == QEvent.Type.KeyPress)

    def _field_key(self, field: QWidget, ev) -> bool:
        if ev.type() != QEvent.Type.KeyPress:
            return False
        if ev.key() == Qt.Key.Key_Escape and not ev.modifiers():
            if hasattr(field, "setValue"):      # a spin box: the typing not yet taken goes
                field.setValue(field.value())
            self.focus()
            return True
        if ev.key() in _ENTER:
            QTimer.singleShot(0, self.focus)     # after the field has taken the value
        return False


def close_keys(window: QWidget, keys=("Escape", "F1", "Ctrl+W")) -> None:
    """A secondary window (the keys help) closes with Esc, F1 (as it was
    opened) or Ctrl+W, as such windows do."""
    from PySide6.QtGui import QKeySequence, QShortcut

    for k in keys:
        sc = QShortcut(QKeySequence(k), window)
        sc.setContext(Qt.ShortcutContext.WindowShortcut)
        sc.activated.connect(window.close)
