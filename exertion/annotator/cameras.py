"""The session's other cameras in the window: V shows the next one, all
seeking together (a camera's frame for video time t is at t + its
offset), and a nudge row to correct an offset by eye, saved to
session.toml as a manual one."""

from __future__ import annotations

from PySide6.QtWidgets import QHBoxLayout, QLabel, QWidget

from exertion.annotator.syncpanel import add_nudges, seconds_box
from exertion.errors import InputError


class CameraSet:
    """The main video and the cameras that could be opened."""

    def __init__(self, session, main_source):
        from exertion.io.video import VideoSource

        self.session = session
        self.names = ["main"]
        self.sources = [main_source]
        self.offsets = [0.0]
        self.problems: list[str] = []
        for cam in session.cameras:
            try:
                self.sources.append(VideoSource(cam.file))
            except InputError as e:
                self.problems.append(f"camera {cam.name} not shown: {e}")
                continue
            self.names.append(cam.name)
            self.offsets.append(cam.offset_s or 0.0)
            if cam.offset_s is None:
                self.problems.append(f"camera {cam.name} is not aligned yet (exertion sync "
                                     "--cameras): shown with offset 0")
        self.current = 0

    def __len__(self):
        return len(self.sources)

    def next(self) -> int:
        self.current = (self.current + 1) % len(self.sources)
        return self.current

    def frame_for(self, video_time: float) -> int:
        """The shown camera's frame for a time on the main video's clock."""
        src = self.sources[self.current]
        t = video_time + self.offsets[self.current]
        return int(min(max(round(t * src.fps), 0), max(src.frame_count - 1, 0)))

    def close(self):
        for s in self.sources[1:]:
            s.close()


class CameraNudge(QWidget):
    """Offset of the shown camera, nudged by frames or milliseconds."""

    def __init__(self, cameras: CameraSet, on_change):
        super().__init__()
        self.cameras = cameras
        self.on_change = on_change
        lay = QHBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        self.label = QLabel()
        lay.addWidget(self.label)
        self.offset = seconds_box(4)
        self.offset.valueChanged.connect(self._typed)
        lay.addWidget(self.offset)
        add_nudges(lay, self.nudge)
        self.state = QLabel()
        lay.addWidget(self.state)
        lay.addStretch()
        self.show_camera()

    def show_camera(self):
        k = self.cameras.current
        self.setVisible(k != 0)
        if k == 0:
            return
        self.label.setText(f"camera {self.cameras.names[k]}: offset")
        self.offset.blockSignals(True)
        self.offset.setValue(self.cameras.offsets[k])
        self.offset.blockSignals(False)

    def nudge(self, frames: int, seconds: float):
        k = self.cameras.current
        fps = self.cameras.sources[k].fps
        self._set(self.cameras.offsets[k] + frames / fps + seconds)
        self.offset.blockSignals(True)
        self.offset.setValue(self.cameras.offsets[k])
        self.offset.blockSignals(False)

    def _typed(self, value: float):
        self._set(float(value))

    def _set(self, value: float):
        from exertion.io.session_file import save_camera_offset

        k = self.cameras.current
        if k == 0:
            return
        self.cameras.offsets[k] = value
        try:
            save_camera_offset(self.cameras.session.folder, self.cameras.names[k], value, None)
            self.state.setText("saved (manual)")
        except (OSError, InputError) as e:
            self.state.setText(f"not saved: {e}")
        self.on_change()
