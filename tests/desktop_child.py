"""The annotator in a real X window for ``desktop.py``: opened as
``exertion annotate`` opens it (devices on, the session's avatar), with one
addition for the tests: once its first frame and avatar image are shown, it
writes where its parts are on screen (global pixels) to a JSON file, then
runs until the person quits.

    python desktop_child.py SESSION ANNOTATOR WHERE.json [--poses SET]
"""

import json
import sys


def _rect(w):
    p = w.mapToGlobal(w.rect().topLeft())
    return [p.x(), p.y(), w.width(), w.height()]


def _timeline_map(w):
    """Global pixels of the timeline's (time, value) coordinates: x = ax*t +
    bx, y = ay*v + by, as the view is now."""
    from PySide6.QtCore import QPointF

    tl = w.timeline
    vb = tl.getPlotItem().getViewBox()

    def glob(t, v):
        p = tl.mapToGlobal(tl.mapFromScene(vb.mapViewToScene(QPointF(t, v))))
        return p.x(), p.y()
    (x0, y0), (x1, y1) = glob(0.0, 0.0), glob(10.0, 1.0)
    return {"ax": (x1 - x0) / 10.0, "bx": x0, "ay": y1 - y0, "by": y0}


def main():
    session, annotator, where = sys.argv[1:4]
    poses = sys.argv[sys.argv.index("--poses") + 1] if "--poses" in sys.argv else None
    from PySide6.QtCore import QTimer
    from PySide6.QtWidgets import QApplication

    from exertion.annotator.app import build_window, settle_when_ready
    from exertion.annotator.theme import apply_theme
    from exertion.devices.manager import Devices

    app = QApplication(sys.argv[:1])
    app.setApplicationName("exertion")
    apply_theme(app)
    devices = Devices()
    devices.start()
    w, _ = build_window(session, annotator, poses, devices=devices, avatar_size=256)
    w.show()
    settle_when_ready(w)

    def ready():
        if not (w.video_view.shown and w.avatar_view.shown):
            QTimer.singleShot(100, ready)
            return
        bar = w.menuBar()
        menus = {}
        for a in bar.actions():
            r = bar.actionGeometry(a)
            p = bar.mapToGlobal(r.topLeft())
            menus[a.text().replace("&", "")] = [p.x(), p.y(), r.width(), r.height()]
        out = {"x_window": int(w.winId()), "window": _rect(w), "timeline": _rect(w.timeline),
               "sync_offset": _rect(w.sync_panel.offset), "jump_box": _rect(w.jump_box),
               "avatar": _rect(w.avatar_view), "video": _rect(w.video_view), "menus": menus,
               "sliders": {c: _rect(s.slider) for c, s in w.panel.sliders.items()},
               "map": _timeline_map(w), "fps": w.video.fps}
        with open(where + ".part", "w") as f:
            json.dump(out, f)
        import os

        os.replace(where + ".part", where)
    QTimer.singleShot(300, ready)
    w.open_session.connect(lambda _f: None)
    code = app.exec()
    w.shutdown()
    devices.stop()
    sys.exit(code)


if __name__ == "__main__":
    main()
