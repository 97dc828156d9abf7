"""The sync panel: the heart-rate log's offset to the video, found by the
beep or set by hand, nudged by a frame or 10 ms while the heart-rate curve
moves on the timeline; stored in session.toml (method auto or manual)."""

from __future__ import annotations

import threading

from PySide6.QtCore import QTimer, Signal
from PySide6.QtWidgets import QDoubleSpinBox, QHBoxLayout, QLabel, QPushButton, QWidget

from exertion.errors import InputError
from exertion.io.audio import read_audio
from exertion.io.session_file import save_sync
from exertion.io.sync import detect_beep
from exertion.priority import background_thread
from exertion.session import Sync


def seconds_box(decimals: int) -> QDoubleSpinBox:
    """An offset in seconds, typed or stepped; a typed value counts once
    it is finished, not at every digit."""
    box = QDoubleSpinBox()
    box.setRange(-86400, 86400)
    box.setDecimals(decimals)
    box.setSingleStep(0.01)
    box.setSuffix(" s")
    box.setKeyboardTracking(False)
    return box


def add_nudges(lay, nudge) -> None:
    """The -1 frame, -10 ms, +10 ms, +1 frame buttons; each calls
    ``nudge(frames, seconds)``. They take no focus, so the keys stay the
    transport's."""
    for text, frames, secs in (("−1 frame", -1, 0), ("−10 ms", 0, -0.01),
                               ("+10 ms", 0, 0.01), ("+1 frame", 1, 0)):
        b = QPushButton(text)
        b.setFocusPolicy(b.focusPolicy().NoFocus)
        b.clicked.connect(lambda _=False, f=frames, s=secs: nudge(f, s))
        lay.addWidget(b)


class SyncPanel(QWidget):
    changed = Signal(object)       # the new Sync
    recorded = Signal(object, object, str)  # before, after, what: a change to undo
    _detected = Signal(object, str)

    def __init__(self, session, fps: float):
        super().__init__()
        self.session = session
        self.fps = fps
        self._closing = threading.Event()
        self._search: threading.Thread | None = None
        lay = QHBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(QLabel("HR sync: beep at"))
        self.offset = seconds_box(3)
        lay.addWidget(self.offset)
        add_nudges(lay, lambda frames, secs: self.nudge(frames / fps + secs))
        self.detect_button = QPushButton("find the beep")
        self.detect_button.clicked.connect(self.detect)
        lay.addWidget(self.detect_button)
        self.state = QLabel()
        lay.addWidget(self.state)
        lay.addStretch()
        self._save_timer = QTimer(self)
        self._save_timer.setSingleShot(True)
        self._save_timer.setInterval(400)
        self._save_timer.timeout.connect(self.save)
        self._writing = False
        self.offset.valueChanged.connect(self._typed)
        self._detected.connect(self._apply_detection)
        self._show()

    def _show(self):
        s = self.session.sync
        self._writing = True
        try:
            self.offset.setValue(s.hr_offset_s or 0.0)
        finally:
            self._writing = False
        if s.hr_offset_s is None:
            self.state.setText("not synced")
        else:
            conf = f", confidence {s.confidence:.2f}" if s.confidence is not None else ""
            self.state.setText(f"{s.method}{conf}")

    def _typed(self, value: float):
        if not self._writing:
            self.set_offset(value, "manual")

    def nudge(self, step: float):
        self.set_offset((self.session.sync.hr_offset_s or 0.0) + step, "manual")

    def set_offset(self, value: float, method: str, confidence: float | None = None,
                   what: str = "sync nudge"):
        before = self.session.sync
        self.restore(Sync(round(value, 6), method, confidence if method == "auto" else None))
        self.recorded.emit(before, self.session.sync, what)

    def restore(self, sync: Sync):
        """Set the sync (an undo or redo, too): shown, drawn, saved shortly."""
        self.session.sync = sync
        self._show()
        self.changed.emit(self.session.sync)
        self._save_timer.start()

    def save(self):
        save_sync(self.session.folder, self.session.sync)

    def detect(self):
        self.detect_button.setEnabled(False)
        self.state.setText("listening for the beep…")

        def work():
            background_thread()          # the window stays quick while it listens
            try:
                r, why = detect_beep(read_audio(self.session.video)), ""
            except InputError as e:
                r, why = None, str(e)
            if not self._closing.is_set():   # a closed window's panel takes no result
                self._detected.emit(r, why)
        self._search = threading.Thread(target=work, name="beep-search", daemon=True)
        self._search.start()

    def close_panel(self, wait_s: float = 1.0) -> None:
        """The window closes: a pending offset is saved, and a running beep
        search delivers nothing more."""
        if self._save_timer.isActive():
            self._save_timer.stop()
            self.save()
        self._closing.set()
        if self._search is not None:
            self._search.join(timeout=wait_s)

    def _apply_detection(self, result, error: str):
        self.detect_button.setEnabled(True)
        if result is None:
            self.state.setText(error.split(": ", 1)[-1])
            return
        self.set_offset(result.onset_s, "auto", round(result.confidence, 3), what="beep found")
