"""The annotator: the Qt application (PySide6 + pyqtgraph).

The only part of exertion that imports Qt (with the viewer's widget).
Views are thin: the Qt-free core (Editor, Keying, Transport, VideoSource,
HeadRenderer) does the work; workers keep decoding and rendering off the
UI thread.
"""
