"""One slider per channel: the value at the playhead, whether a key sits on
this frame, the pass progress; dragging, the wheel and clicks feed the same
Keying path as the keyboard and devices.

Each channel is one compact horizontal strip (name, slider, value, key
mark, fader position, progress), so that the timeline keeps the height on
a laptop screen."""

from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (QFrame, QGridLayout, QHBoxLayout, QLabel, QProgressBar, QSlider,
                               QVBoxLayout, QWidget)

STEPS = 1000


class ChannelSlider(QFrame):
    moved = Signal(str, float)      # channel, value (a user change)
    released = Signal(str)
    picked = Signal(str)            # made active

    def __init__(self, channel, index: int):
        super().__init__()
        self.channel = channel
        self.setFrameShape(QFrame.Shape.StyledPanel)
        self.title = QLabel(f"{index + 1}  {channel.label}")
        self.title.setStyleSheet(f"color: {channel.colour}; font-weight: bold;")
        self.title.setMinimumWidth(120)
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setRange(0, STEPS)
        self.slider.setMinimumWidth(120)
        self.value_label = QLabel("0.00")
        self.value_label.setMinimumWidth(34)
        self.key_label = QLabel("")
        self.key_label.setToolTip("a key sits on this frame")
        self.key_label.setMinimumWidth(44)
        self.device_label = QLabel("")
        self.device_label.setToolTip("the fader's position, until it picks the value up")
        self.device_label.setMinimumWidth(70)
        self.progress = QProgressBar()
        self.progress.setRange(0, 100)
        self.progress.setTextVisible(False)
        self.progress.setMaximumHeight(4)
        self.progress.setToolTip("keyed through (pass progress)")
        lay = QVBoxLayout(self)
        lay.setContentsMargins(6, 2, 6, 2)
        lay.setSpacing(1)
        row = QHBoxLayout()
        row.setSpacing(8)
        row.addWidget(self.title)
        row.addWidget(self.slider, 1)
        row.addWidget(self.value_label)
        row.addWidget(self.key_label)
        row.addWidget(self.device_label)
        lay.addLayout(row)
        lay.addWidget(self.progress)
        self._writing = False
        self._state = None
        self.slider.valueChanged.connect(self._changed)
        self.slider.sliderReleased.connect(lambda: self.released.emit(self.channel.id))
        self.slider.sliderPressed.connect(lambda: self.picked.emit(self.channel.id))

    def _changed(self, v: int):
        if not self._writing:
            self.moved.emit(self.channel.id, v / STEPS)

    def wheelEvent(self, event):
        steps = event.angleDelta().y() / 120
        self.picked.emit(self.channel.id)
        self.moved.emit(self.channel.id, min(1.0, max(0.0, self.value() + 0.02 * steps)))
        event.accept()

    def value(self) -> float:
        return self.slider.value() / STEPS

    def show_state(self, value: float, key_here: bool, active: bool, enabled: bool,
                   progress: float, device: float | None = None) -> None:
        """Write the model's state back without it counting as a user change
        (and only what changed: this runs on every UI tick)."""
        state = (round(value, 3), key_here, active, enabled, round(progress, 2),
                 None if device is None else round(device, 2), self.slider.isSliderDown())
        if state == self._state:
            return
        old = self._state or (None,) * 7
        self._state = state
        self._writing = True
        try:
            if not self.slider.isSliderDown():
                self.slider.setValue(int(round(value * STEPS)))
        finally:
            self._writing = False
        self.value_label.setText(f"{value:.2f}")
        if key_here != old[1]:
            self.key_label.setText("◆ key" if key_here else "·")
        if state[5] != old[5]:
            self.device_label.setText("" if device is None else f"fader {device:.2f}")
        if state[4] != old[4]:
            self.progress.setValue(int(round(progress * 100)))
        if active != old[2] or enabled != old[3]:
            border = "2px solid #f0c000" if active else "1px solid #555"
            # a channel that takes no input now (pass mode, between poses) is dimmed
            dim = "" if enabled else " QLabel { color: #6b6f76; }"
            self.setStyleSheet(f"ChannelSlider {{ border: {border}; border-radius: 4px; }}{dim}")
        if enabled != old[3]:
            self.slider.setEnabled(enabled)


class ChannelPanel(QWidget):
    """The strips in two columns (one for up to two channels)."""

    def __init__(self, channels):
        super().__init__()
        lay = QGridLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.setHorizontalSpacing(6)
        lay.setVerticalSpacing(2)
        self.sliders = {}
        cols = 2 if len(channels) > 2 else 1
        for i, ch in enumerate(channels):
            s = ChannelSlider(ch, i)
            self.sliders[ch.id] = s
            lay.addWidget(s, i // cols, i % cols)
