"""Messages over the window's top: at most two lines, each closable.

A long message is one line, elided (its whole text in the tooltip); more
messages than two wait their turn, counted on the second line, so that a
pile of them never shrinks the pictures."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QFrame, QHBoxLayout, QLabel, QPushButton, QVBoxLayout, QWidget

ROWS = 2


class _Row(QWidget):
    def __init__(self, banner):
        super().__init__()
        self.label = QLabel("")
        self.label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.more = QLabel("")
        self.more.setStyleSheet("color: #c9b877;")
        self.close = QPushButton("×")
        self.close.setFlat(True)
        self.close.setFixedWidth(28)
        self.close.setToolTip("close this message")
        self.close.setStyleSheet("color: #f5e6a8; font-size: 16px; border: none;")
        self.close.setFocusPolicy(Qt.FocusPolicy.NoFocus)
        lay = QHBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.label, 1)
        lay.addWidget(self.more)
        lay.addWidget(self.close)
        self.text = ""

    def show_text(self, text: str, waiting: int) -> None:
        self.text = text
        self.label.setToolTip(text)
        self.more.setText(f"+{waiting} more" if waiting else "")
        self._elide()

    def _elide(self) -> None:
        room = max(self.label.width(), 200)
        self.label.setText(self.label.fontMetrics().elidedText(
            self.text, Qt.TextElideMode.ElideRight, room))

    def resizeEvent(self, ev):
        super().resizeEvent(ev)
        self._elide()


class Banner(QFrame):
    """The window's messages, the oldest first; ``add`` one, × closes it."""

    def __init__(self):
        super().__init__()
        self.setStyleSheet("Banner { background: #3b3520; } QLabel { color: #f5e6a8; }")
        self.messages: list[str] = []
        lay = QVBoxLayout(self)
        lay.setContentsMargins(8, 2, 4, 2)
        lay.setSpacing(0)
        self.rows = []
        for i in range(ROWS):
            row = _Row(self)
            row.close.clicked.connect(lambda _=False, i=i: self.close_message(i))
            lay.addWidget(row)
            self.rows.append(row)
        self.close_button = self.rows[0].close       # the first message's ×
        self.hide()

    def add(self, text: str) -> None:
        for line in filter(None, (t.strip() for t in text.split("\n"))):
            if line not in self.messages:            # the same message once
                self.messages.append(line)
        self._show()

    def close_message(self, i: int) -> None:
        if i < len(self.messages):
            del self.messages[i]
        self._show()

    def text(self) -> str:
        return "\n".join(self.messages)

    def setText(self, text: str) -> None:
        self.messages = []
        self.add(text)

    def dismiss(self) -> None:
        self.messages = []
        self._show()

    def _show(self) -> None:
        waiting = max(len(self.messages) - ROWS, 0)
        for i, row in enumerate(self.rows):
            if i < len(self.messages):
                row.show_text(self.messages[i], waiting if i == ROWS - 1 else 0)
                row.show()
            else:
                row.hide()
        self.setVisible(bool(self.messages))
