"""``exertion preview``: a motion's skeleton beside the face the model gives it.

The window plays the BVH as a stick figure (drag to orbit it, wheel to
zoom), the avatar with the predicted channel weights, the curves with a
playhead, and readouts of the metabolic state at the playhead, with play,
speed, loop and a time slider. ``render_video`` writes the same view,
frame by frame, to an H.264 file (PyAV): for papers and reviews.
"""

from __future__ import annotations

import time

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QPointF, Qt, QTimer
from PySide6.QtGui import QColor, QImage, QPainter, QPen
from PySide6.QtWidgets import (QCheckBox, QDoubleSpinBox, QHBoxLayout, QLabel, QMainWindow,
                               QPushButton, QSlider, QSplitter, QVBoxLayout, QWidget)

from exertion.annotator.images import ImageView
from exertion.channels import channel_for
from exertion.transport import format_time

READOUTS = (("hr", "heart rate", "{:.0f} bpm"), ("rcn", "rcn", "{:.2f}"),
            ("vo2", "VO2", "{:.1f} ml/kg/min"), ("respiration", "respiration", "{:.0f} /min"),
            ("energy", "energy", "{:.1f} kcal/min"), ("power_w", "power", "{:.0f} W"))


class Figure:
    """A motion's joint positions per frame, up axis made +y, in metres."""

    def __init__(self, motion, skeleton):
        from exertion.trainer.kinematics import forward_kinematics

        scale = 1.0 / max(skeleton.height_units, 1e-9) * 1.75   # shown as a 1.75 m person
        pos, _, ends = forward_kinematics(motion, scale=scale)
        up, sign = skeleton.up, skeleton.up_sign
        axes = [a for a in range(3) if a != up]
        order = [axes[0], up, axes[1]]
        flip = np.array([1.0, sign, 1.0])
        self.pos = pos[:, :, order] * flip
        self.ends = {j: e[:, order] * flip for j, e in ends.items()}
        self.bones = [(j.parent, i) for i, j in enumerate(motion.joints) if j.parent >= 0]
        self.root = self.pos[:, 0].copy()
        floor = float(np.percentile(self.pos[..., 1].min(axis=1), 5))
        self.pos[..., 1] -= floor
        for e in self.ends.values():
            e[:, 1] -= floor
        self.frames = len(self.pos)


class SkeletonView(QWidget):
    """The stick figure, orthographic, orbiting the moving root."""

    def __init__(self, figure: Figure):
        super().__init__()
        self.figure = figure
        self.frame = 0
        self.yaw, self.pitch, self.zoom = 0.6, 0.15, 1.0
        self._drag = None
        self.setMinimumSize(200, 160)
        self.setToolTip("drag to orbit, wheel to zoom")

    def set_frame(self, i: int):
        self.frame = int(np.clip(i, 0, self.figure.frames - 1))
        self.update()

    def _project(self, p: np.ndarray, centre: np.ndarray) -> np.ndarray:
        q = p - centre
        cy, sy = np.cos(self.yaw), np.sin(self.yaw)
        x = cy * q[..., 0] + sy * q[..., 2]
        z = -sy * q[..., 0] + cy * q[..., 2]
        cp, sp = np.cos(self.pitch), np.sin(self.pitch)
        y = cp * q[..., 1] - sp * z
        s = min(self.width(), self.height()) / 2.3 * self.zoom
        return np.stack([self.width() / 2 + s * x, self.height() * 0.55 - s * y], -1)

    def paintEvent(self, event):
        f = self.figure
        p = QPainter(self)
        p.fillRect(self.rect(), QColor("#202226"))
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        centre = np.array([f.root[self.frame, 0], 0.9, f.root[self.frame, 2]])
        # the floor: a grid around the root
        p.setPen(QPen(QColor("#3a3d44"), 1))
        g = np.arange(-2, 2.01, 0.5)
        for a in g:
            for line in (([a, 0, -2], [a, 0, 2]), ([-2, 0, a], [2, 0, a])):
                ends = self._project(np.array(line) + [centre[0], 0, centre[2]], centre)
                p.drawLine(QPointF(*ends[0]), QPointF(*ends[1]))
        pts = self._project(f.pos[self.frame], centre)
        p.setPen(QPen(QColor("#d9dde3"), 3))
        for a, b in f.bones:
            p.drawLine(QPointF(*pts[a]), QPointF(*pts[b]))
        for j, e in f.ends.items():
            q = self._project(e[self.frame], centre)
            p.drawLine(QPointF(*pts[j]), QPointF(*q))
        p.setPen(QPen(QColor("#f5c26b"), 6))
        for q in pts:
            p.drawPoint(QPointF(*q))
        p.end()

    def mousePressEvent(self, e):
        self._drag = (e.position(), self.yaw, self.pitch)

    def mouseMoveEvent(self, e):
        if self._drag is None:
            return
        start, yaw, pitch = self._drag
        d = e.position() - start
        self.yaw = yaw + d.x() * 0.01
        self.pitch = float(np.clip(pitch + d.y() * 0.01, -1.4, 1.4))
        self.update()

    def mouseReleaseEvent(self, e):
        self._drag = None

    def wheelEvent(self, e):
        self.zoom = float(np.clip(self.zoom * (1.1 if e.angleDelta().y() > 0 else 1 / 1.1),
                                  0.2, 8))
        self.update()


class PreviewWindow(QMainWindow):
    def __init__(self, prediction, figure: Figure, head, title: str, avatar_size: int = 384,
                 threaded: bool = True):
        super().__init__()
        self.pred = prediction
        self.figure = figure
        self.head = head
        self.t = 0.0
        self.speed = 1.0
        self.playing = False
        self.duration = float(prediction.time_s[-1]) if len(prediction.time_s) else 0.0
        self.setWindowTitle(f"{title} — exertion preview")

        self.skeleton = SkeletonView(figure)
        self.face = ImageView("rendering the face…")
        top = QSplitter(Qt.Orientation.Horizontal)
        top.addWidget(self.skeleton)
        top.addWidget(self.face)
        top.setSizes([1, 1])

        self.readouts = QLabel()
        self.readouts.setStyleSheet("QLabel { color: #d9dde3; padding: 2px 6px; }")
        self.plot = pg.PlotWidget()
        self.plot.setBackground("#1b1d21")
        self.plot.setYRange(0, 1.02)
        self.plot.setLabel("left", "weight")
        self.plot.setLabel("bottom", "time (s)")
        self.plot.addLegend(offset=(8, 4), colCount=4)
        t = prediction.time_s
        for i, (ch, v) in enumerate(prediction.curves.items()):
            c = channel_for(ch, index=i)
            self.plot.plot(t, v, pen=pg.mkPen(c.colour, width=2), name=c.label)
        self.playhead = pg.InfiniteLine(0.0, pen=pg.mkPen("#f5c26b", width=2))
        self.plot.addItem(self.playhead)
        self.plot.setMouseEnabled(y=False)

        self.play_button = QPushButton("▶ / ❚❚")
        self.play_button.clicked.connect(self.toggle)
        self.speed_box = QDoubleSpinBox()
        self.speed_box.setRange(0.1, 8.0)
        self.speed_box.setSingleStep(0.25)
        self.speed_box.setValue(1.0)
        self.speed_box.setSuffix(" x")
        self.speed_box.valueChanged.connect(lambda v: setattr(self, "speed", v))
        self.loop_box = QCheckBox("loop")
        self.loop_box.setChecked(True)
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setRange(0, max(len(t) - 1, 0))
        self.slider.valueChanged.connect(self._slid)
        self.time_label = QLabel()
        controls = QHBoxLayout()
        for w in (self.play_button, self.speed_box, self.loop_box, self.time_label):
            controls.addWidget(w)
        controls.addWidget(self.slider, 1)

        body = QWidget()
        lay = QVBoxLayout(body)
        lay.setContentsMargins(4, 4, 4, 4)
        lay.addWidget(top, 3)
        lay.addWidget(self.readouts)
        lay.addWidget(self.plot, 2)
        lay.addLayout(controls)
        self.setCentralWidget(body)

        self.avatar = None
        self.renderer = None
        if threaded:
            from exertion.annotator.workers import AvatarWorker

            self.avatar = AvatarWorker(head, avatar_size, self.face.target_size)
            self.avatar.ready.connect(lambda img, asked: self.face.show_image(img))
            self.avatar.failed.connect(lambda m: self.face.setText(f"face: {m}"))
            self.avatar.start()
        self.timer = QTimer(self)
        self.timer.setInterval(16)
        self.timer.timeout.connect(self._tick)
        self._last = None
        self._keys()
        self.seek(0.0)

    def _keys(self):
        """The preview's keys work wherever focus is in it: Space plays and
        pauses, Esc and Ctrl+W close it, Ctrl+Q quits (as the annotator)."""
        from PySide6.QtGui import QKeySequence, QShortcut

        for keys, fn in ((("Space",), self.toggle), (("Escape", "Ctrl+W"), self.close),
                         (("Ctrl+Q",), self._quit)):
            for k in keys:
                sc = QShortcut(QKeySequence(k), self)
                sc.setContext(Qt.ShortcutContext.WindowShortcut)
                sc.activated.connect(fn)
        for w in (self.play_button, self.loop_box):
            w.setFocusPolicy(Qt.FocusPolicy.NoFocus)      # Space is the window's, not theirs

    def _quit(self):
        from PySide6.QtWidgets import QApplication

        self.close()
        QApplication.instance().quit()

    # -- time -------------------------------------------------------------------
    def frame_at(self, t: float) -> int:
        return int(np.clip(np.searchsorted(self.pred.time_s, t, side="right") - 1, 0,
                           len(self.pred.time_s) - 1))

    def values_at(self, i: int) -> dict[str, float]:
        return {c: float(v[i]) for c, v in self.pred.curves.items()}

    def seek(self, t: float):
        self.t = float(np.clip(t, 0.0, self.duration))
        i = self.frame_at(self.t)
        self.skeleton.set_frame(min(i, self.figure.frames - 1))
        self.playhead.setValue(self.t)
        s = self.pred.state
        self.readouts.setText("    ".join(f"{label} <b>{fmt.format(float(s[k][i]))}</b>"
                                           for k, label, fmt in READOUTS if k in s))
        self.time_label.setText(format_time(self.t, 1.0 / max(self.figure_dt(), 1e-9)))
        if self.slider.value() != i:
            self.slider.blockSignals(True)
            self.slider.setValue(i)
            self.slider.blockSignals(False)
        if self.avatar is not None:
            self.avatar.request((self.values_at(i), time.perf_counter()))

    def figure_dt(self) -> float:
        t = self.pred.time_s
        return float(t[1] - t[0]) if len(t) > 1 else 1 / 30

    def _slid(self, i: int):
        self.seek(float(self.pred.time_s[i]))

    def toggle(self):
        self.playing = not self.playing
        self._last = None
        self.timer.start() if self.playing else self.timer.stop()

    def _tick(self):
        now = time.perf_counter()
        dt = 0.0 if self._last is None else now - self._last
        self._last = now
        t = self.t + dt * self.speed
        if t >= self.duration:
            if self.loop_box.isChecked():
                t = t % max(self.duration, 1e-9)
            else:
                t = self.duration
                self.toggle()
        self.seek(t)

    # -- offline ----------------------------------------------------------------
    def render_face_now(self, renderer, i: int):
        """The face for frame ``i`` drawn here and now (offline rendering)."""
        self.face.show_image(renderer.render(self.values_at(i)))

    def closeEvent(self, event):
        self.timer.stop()
        if self.avatar is not None:
            self.avatar.stop()
            self.avatar = None
        super().closeEvent(event)


def grab_rgb(widget) -> np.ndarray:
    img = widget.grab().toImage().convertToFormat(QImage.Format.Format_RGB888)
    w, h = img.width(), img.height()
    buf = np.frombuffer(img.constBits(), np.uint8, count=img.bytesPerLine() * h)
    return buf.reshape(h, img.bytesPerLine())[:, :3 * w].reshape(h, w, 3).copy()


def _encode(window, out, n, size, fps, app, progress, HeadRenderer) -> int:
    """Every frame of the window into the opened container ``out``."""
    import av

    frames = 0
    try:
        with HeadRenderer(window.head, max(size[1], 64), max(size[1], 64), samples=4) as r:
            first = None
            for k in range(n):
                window.seek(k / fps)
                window.render_face_now(r, window.frame_at(k / fps))
                if app is not None:
                    app.processEvents()
                rgb = grab_rgb(window)
                h, w = (rgb.shape[0] // 2) * 2, (rgb.shape[1] // 2) * 2
                if first is None:
                    first = (w, h)
                    vs = out.add_stream("libx264", rate=int(round(fps)))
                    vs.width, vs.height, vs.pix_fmt = w, h, "yuv420p"
                frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb[:h, :w]),
                                                   format="rgb24")
                for packet in vs.encode(frame):
                    out.mux(packet)
                frames += 1
                if progress is not None:
                    progress(k + 1, n)
            for packet in vs.encode():
                out.mux(packet)
    finally:
        out.close()
    return frames


def render_video(window: PreviewWindow, path, fps: float = 30.0, app=None,
                 progress=None) -> int:
    """The window's view, frame by frame, as H.264 (PyAV), written beside
    ``path`` and renamed over it when whole; returns frames."""
    import av

    from exertion.io.atomic import atomic_output
    from exertion.viewer.render import HeadRenderer

    n = int(np.floor(window.duration * fps + 1e-9)) + 1
    size = window.face.target_size()
    with atomic_output(path) as tmp:          # killed part way: the old file stays whole
        frames = _encode(window, av.open(str(tmp), "w", format="mp4"), n, size, fps, app,
                         progress, HeadRenderer)
    return frames


def fitting(size) -> tuple[int, int]:
    """``size``, or less where the screen's free area is smaller (room kept
    for the title bar): the controls at the bottom stay on screen."""
    from PySide6.QtGui import QGuiApplication

    screen = QGuiApplication.primaryScreen()
    if screen is None:
        return tuple(size)
    free = screen.availableGeometry()
    return min(size[0], free.width()), min(size[1], free.height() - 40)


def run_preview(prediction, motion, skeleton, head, title: str, size, render_path=None,
                fps: float = 30.0) -> str:
    """The window on a screen (until closed), or, with ``render_path``, the
    video; without a screen, a screenshot. Returns what to tell the user."""
    import os
    import sys
    import time
    from pathlib import Path

    from PySide6.QtWidgets import QApplication

    from exertion.annotator.app import headless
    from exertion.annotator.platform import check_display
    from exertion.annotator.theme import apply_theme

    offscreen = headless() or render_path is not None
    if offscreen:
        os.environ["QT_QPA_PLATFORM"] = "offscreen"
    else:
        check_display()
    app = QApplication.instance() or QApplication(sys.argv[:1])
    apply_theme(app)
    window = PreviewWindow(prediction, Figure(motion, skeleton), head, title,
                           threaded=render_path is None)
    window.resize(*(size if offscreen else fitting(size)))
    window.show()
    if render_path:
        app.processEvents()
        n = render_video(window, render_path, fps, app)
        got = window.size()
        window.close()
        shown = (got.width(), got.height())
        return (f"{render_path}: {n} frames at {fps:g} fps, {shown[0]}x{shown[1]}" +
                ("" if shown == tuple(size) else
                 f" (the window's smallest; {size[0]}x{size[1]} was asked)"))
    if offscreen:
        shot = Path(title).with_suffix(".preview.png").name
        end = time.perf_counter() + 2.0
        while time.perf_counter() < end:        # the first face arrives
            app.processEvents()
            time.sleep(0.01)
        from exertion.annotator.app import save_png

        save_png(window.grab(), shot)
        window.close()
        return f"no screen: saved a screenshot of the preview to {shot}"
    window.toggle()
    app.exec()
    return f"{title}: preview closed"
