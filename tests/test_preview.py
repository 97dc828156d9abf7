"""``exertion preview`` (issue 17, part 6): the skeleton, face, curves and
readouts of a motion, played in a window or rendered to H.264."""

import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import shared

pytest.importorskip("pytestqt")

BODY = ["--age", "30", "--sex", "f", "--height", "1.7", "--weight", "60",
        "--training-level", "5"]


@pytest.fixture
def window(qtbot):
    from exertion.annotator.preview import Figure, PreviewWindow
    from exertion.cli.model import predict_person
    from exertion.io.bvh import read_bvh
    from exertion.trainer.skeleton import map_skeleton
    from exertion.viewer.procedural import build_head

    bvh = shared("motion/cmu-12_01-walk.bvh")
    res, _, _ = predict_person(str(bvh), None, 30, "f", 1.7, 60, 5, None, (), 0.05, None)
    motion = read_bvh(bvh)
    w = PreviewWindow(res, Figure(motion, map_skeleton(motion)), build_head(), "walk",
                      avatar_size=128)
    qtbot.addWidget(w)
    w.resize(800, 560)
    w.show()
    yield w
    w.close()


def test_the_playhead_moves_skeleton_curves_readouts_and_face_together(qtbot, window):
    qtbot.waitUntil(lambda: window.face.shown > 0, timeout=20000)
    first = window.face.shown
    window.seek(2.0)
    i = window.frame_at(2.0)
    assert window.skeleton.frame == i and window.playhead.value() == pytest.approx(2.0)
    hr = window.pred.state["hr"][i]
    assert f"{hr:.0f} bpm" in window.readouts.text()
    qtbot.waitUntil(lambda: window.face.shown > first, timeout=20000)   # the face follows
    a = window.figure.pos[0]
    b = window.figure.pos[i]
    assert np.abs(a - b).max() > 0.05          # the walker moved between the two frames
    from PySide6.QtCore import QEvent, QPointF, Qt
    from PySide6.QtGui import QMouseEvent

    def mouse(kind, x):
        return QMouseEvent(kind, QPointF(x, 50), QPointF(x, 50), Qt.MouseButton.LeftButton,
                           Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier)
    yaw = window.skeleton.yaw
    window.skeleton.mousePressEvent(mouse(QEvent.Type.MouseButtonPress, 10))
    window.skeleton.mouseMoveEvent(mouse(QEvent.Type.MouseMove, 90))
    window.skeleton.mouseReleaseEvent(mouse(QEvent.Type.MouseButtonRelease, 90))
    assert window.skeleton.yaw == pytest.approx(yaw + 0.8)     # dragging orbits the figure


def test_playing_advances_and_loops(qtbot, window):
    window.speed_box.setValue(8.0)
    window.toggle()
    qtbot.waitUntil(lambda: window.t > 1.0, timeout=10000)
    qtbot.waitUntil(lambda: window.t < 1.0, timeout=10000)     # 4.4 s at 8x: looped
    window.toggle()
    assert not window.playing


def test_render_writes_an_h264_video_of_the_view(tmp_path):
    import av

    out = tmp_path / "walk.mp4"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "exertion", "preview",
                        str(shared("motion/cmu-12_01-walk.bvh")), *BODY, "--render", str(out),
                        "--fps", "10", "--size", "720x480"], capture_output=True, text=True,
                       timeout=600, env=env)
    assert r.returncode == 0, r.stderr
    with av.open(str(out)) as c:
        s = c.streams.video[0]
        assert s.codec_context.name == "h264" and (s.width, s.height) == (720, 480)
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    assert len(frames) == 44                                    # 4.35 s at 10 fps, + 1
    left = [f[:260, :340].astype(int) for f in frames]          # the skeleton's side
    assert np.abs(left[0] - left[20]).mean() > 0.5              # the figure moves
    assert all(f.mean() > 10 for f in frames)                   # not black frames
