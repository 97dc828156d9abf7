"""A label that shows numpy RGB images scaled to fit, keeping the aspect."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import Qt
from PySide6.QtGui import QImage, QPixmap
from PySide6.QtWidgets import QLabel, QSizePolicy


def fit(rgb: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Scale an image to fit ``size`` (w, h) keeping its aspect (OpenCV:
    fast, and it runs on the workers' threads)."""
    import cv2

    h, w = rgb.shape[:2]
    s = min(size[0] / w, size[1] / h)
    nw, nh = max(1, int(w * s)), max(1, int(h * s))
    if (nw, nh) == (w, h):
        return rgb
    return cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)


def to_qimage(rgb: np.ndarray) -> QImage:
    rgb = np.ascontiguousarray(rgb)
    h, w, _ = rgb.shape
    return QImage(rgb.data, w, h, 3 * w, QImage.Format.Format_RGB888).copy()


class ImageView(QLabel):
    def __init__(self, placeholder: str = ""):
        super().__init__(placeholder)
        self.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.setMinimumSize(160, 120)
        self.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Ignored)
        self.setStyleSheet("background: #202226; color: #9aa0a6;")
        self._pixmap: QPixmap | None = None
        self._target = (640, 480)
        self.shown = 0  # images shown so far (for tests and benchmarks)

    def show_image(self, image) -> None:
        """Show a QImage made by a worker (already fitted), or an RGB array."""
        if isinstance(image, np.ndarray):
            image = to_qimage(fit(image, self.target_size()))
        self._pixmap = QPixmap.fromImage(image)
        if self._pixmap.size() == self._fitted(self._pixmap.size()):
            self.setPixmap(self._pixmap)
        else:
            self._rescale()
        self.shown += 1

    def target_size(self) -> tuple[int, int]:
        """The size images are shown at; safe to call from worker threads
        (a plain value kept up to date by resize events)."""
        return self._target

    def _fitted(self, size):
        return size.scaled(self.size(), Qt.AspectRatioMode.KeepAspectRatio)

    def _rescale(self):
        if self._pixmap is not None:
            self.setPixmap(self._pixmap.scaled(self.size(), Qt.AspectRatioMode.KeepAspectRatio,
                                               Qt.TransformationMode.SmoothTransformation))

    def resizeEvent(self, event):
        super().resizeEvent(event)
        self._target = (max(self.width(), 16), max(self.height(), 16))
        self._rescale()
