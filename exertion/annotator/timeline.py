"""The timeline (pyqtgraph): one curve per channel in its colour with its
keys as points, the heart-rate curve on its own axis (placed by the sync
offset), exercise spans with names and loads, and a playhead.

Click to seek, drag the playhead to scrub; wheel zooms, drag pans. Keys:
click to select (Shift adds), drag selected keys in time and value (one
undo step when the drag finishes), Delete removes them.
"""

from __future__ import annotations

import html

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QPointF, QRectF, Qt, QTimer, Signal
from PySide6.QtGui import QColor, QFontMetricsF, QPainter, QPen, QPixmap, QTransform
from PySide6.QtWidgets import QGraphicsItem
import shiboken6

from exertion.interpolation import Interpolation
from exertion.trainer.ghost import scaled
from exertion.transport import format_time


MAX_MARKERS = 600       # key markers drawn per channel (decimated beyond)
CURVE_POINTS = 1500     # samples of each curve across the view
FOLLOW_MS = 10          # the view follows the playhead this long after it left


def envelope(times: np.ndarray, values: np.ndarray, x0: float, x1: float,
             bins: int = CURVE_POINTS // 2):
    """Dense keys as a waveform view draws them: each bin's lowest and highest
    value, so no peak is lost when thousands of keys share a pixel."""
    edges = np.searchsorted(times, np.linspace(x0, x1, bins + 1)[:-1])
    edges = np.unique(np.clip(edges, 0, len(times) - 1))
    lo = np.minimum.reduceat(values, edges)
    hi = np.maximum.reduceat(values, edges)
    x = np.repeat(times[edges], 2)
    y = np.empty(2 * len(edges))
    y[0::2], y[1::2] = lo, hi
    return x, y


def decimate(times: np.ndarray, values: np.ndarray, x0: float, x1: float,
             bins: int = MAX_MARKERS):
    """At most ``bins`` markers, evenly over [x0, x1]: the first key at or
    after each bin's start. A key added or removed changes the pick only
    near itself (picking every n-th key would shift them all, and an edit
    would repaint the whole timeline)."""
    first = np.unique(np.searchsorted(times, np.linspace(x0, x1, bins + 1)[:-1]))
    first = first[first < len(times)]
    return times[first], values[first]


def changed_span(xa, ya, xb, yb):
    """Where polyline b differs from polyline a, as (lo, hi) in x, () where
    they are the same, or None where they cannot be compared (other ends,
    a point or none): an edit that moves one key redraws only between its
    neighbours."""
    if xa is None or len(xa) < 2 or len(xb) < 2 or xa[0] != xb[0] or xa[-1] != xb[-1]:
        return None
    u = np.union1d(xa, xb)
    differ = np.flatnonzero(np.abs(np.interp(u, xa, ya) - np.interp(u, xb, yb)) > 1e-9)
    if not len(differ):
        return ()
    return float(u[max(differ[0] - 1, 0)]), float(u[min(differ[-1] + 1, len(u) - 1)])


def changed_points(xa, ya, xb, yb):
    """As changed_span, for markers (points with unique, sorted x)."""
    if xa is None or not len(xa) or not len(xb):
        return None
    moved = np.setxor1d(xa, xb)
    both, ia, ib = np.intersect1d(xa, xb, assume_unique=True, return_indices=True)
    moved = np.concatenate([moved, both[np.abs(ya[ia] - yb[ib]) > 1e-9]])
    return (float(moved.min()), float(moved.max())) if len(moved) else ()


class _Quiet:
    """Data set on an item without it asking for a repaint of all of itself
    (or a new place in the scene: only while its bounds stay the same); the
    caller then repaints the part that changed."""

    NAMES = ("update", "prepareGeometryChange", "informViewBoundsChanged")

    def __init__(self, item):
        self.item = item

    def __enter__(self):
        for n in self.NAMES:
            setattr(self.item, n, _nothing)
        return self.item

    def __exit__(self, *exc):
        for n in self.NAMES:
            delattr(self.item, n)


def _nothing(*args, **kwargs):
    return None


def _device_xy(m, x, y):
    """Points mapped by the affine QTransform ``m`` (to device pixels), in numpy."""
    return m.m11() * x + m.m21() * y + m.dx(), m.m12() * x + m.m22() * y + m.dy()


def _strips(m, opt, widget, pad: float) -> list[tuple[float, float]]:
    """The x ranges (item coordinates, ``pad`` wider on each side) a repaint
    asks an item for, ``m`` the painter's transform: one per part of the
    exposed region. A seek exposes two narrow strips far apart, the
    playhead's old and new places, and the bounding rect of both (all that
    ``opt.exposedRect`` says) is most of the timeline: the curves drew
    across all of it, about 6 ms of a seek's 10 ms repaint."""
    r = opt.exposedRect
    lo, hi = r.left() - pad, r.right() + pad
    view = widget.parentWidget() if widget is not None else None
    region = getattr(view, "exposed", None)
    if region is None or m.m21() or not m.m11():
        return [(lo, hi)]
    # device x -> item x, one pixel more on each side for antialiasing
    spans = sorted(sorted(((q.left() - 1 - m.dx()) / m.m11() - pad,
                           (q.right() + 2 - m.dx()) / m.m11() + pad)) for q in region)
    merged = []
    for a, b in spans:
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    return [(max(a, lo), min(b, hi)) for a, b in merged if b > lo and a < hi] or [(lo, hi)]


def _limits(duration: float) -> dict:
    """How far the view may pan: a second beyond each end, a little beyond 0-1."""
    return {"xMin": -1.0, "xMax": duration + 1.0, "yMin": -0.1, "yMax": 1.2}


def _extent(duration: float) -> QRectF:
    """The view's limits as a rect: the bounds of items that span the timeline."""
    lim = _limits(duration)
    return QRectF(QPointF(lim["xMin"], lim["yMin"]), QPointF(lim["xMax"], lim["yMax"]))


def legend_html(channels, blind: bool = False) -> str:
    """The timeline's legend, drawn beside it (inside, it hides the first
    seconds and the playhead); in blind mode only the channels and the
    poses (nothing else is drawn)."""
    items = [f"<span style='color:{c.colour}'>&#9472;&#9472; {html.escape(c.label)}</span>"
             for c in channels]
    if blind:
        items.append("<span style='color:#8fb3e8'>&#9661; poses (filled: rated)</span>")
    else:
        items += ["<span style='color:#e8e8e8'>- - heart rate</span>",
                  "<span style='color:#9aa0a6'>- - model (G) &nbsp; -·- proposals (P)</span>"]
    return " &nbsp;&nbsp; ".join(items)


class _Keys(pg.GraphicsObject):
    """A channel's key markers, drawn as one pre-rendered dot per key.

    pyqtgraph's ScatterPlotItem keeps a Python record per point: setting a
    channel of 600 markers cost about 2 ms of the UI thread, and an edit
    while playing resets all four channels together. Here the keys are
    two arrays; a repaint stamps the dot once per key in the strip it
    asks for, in one call (QPainter.drawPixmapFragments).

    Click to select (Shift adds); dragging a selected key drags the
    selection; hovering names the key.
    """

    SIZE = 8.0                  # the dot's diameter, pixels

    def __init__(self, timeline, channel):
        super().__init__()
        self.timeline = timeline
        self.channel = channel.id
        self._label = channel.label
        self._colour = QColor(channel.colour)
        self._dot = None        # (device pixel ratio, pixmap)
        self._drag = None
        self.x = np.zeros(0)
        self.y = np.zeros(0)
        self.setFlag(QGraphicsItem.GraphicsItemFlag.ItemUsesExtendedStyleOption)
        self._extent = _extent(timeline.duration)

    def setData(self, x, y):
        self.x = np.asarray(x, dtype=float)
        self.y = np.asarray(y, dtype=float)
        self.update()

    def boundingRect(self):
        """The timeline's whole extent, whatever the keys: keying new ground
        adds keys past the last one, and each grown bounding rect repainted
        the whole timeline under the markers (up to 38 ms) where a strip does."""
        return self._extent

    def _pixmap(self, dpr: float) -> QPixmap:
        if self._dot is None or self._dot[0] != dpr:
            side = int(np.ceil((self.SIZE + 2) * dpr))
            pm = QPixmap(side, side)
            pm.fill(Qt.GlobalColor.transparent)
            q = QPainter(pm)
            q.setRenderHint(QPainter.RenderHint.Antialiasing)
            q.setPen(QPen(QColor("#111"), dpr))
            q.setBrush(self._colour)
            pad = (side - self.SIZE * dpr) / 2
            q.drawEllipse(QRectF(pad, pad, self.SIZE * dpr, self.SIZE * dpr))
            q.end()
            self._dot = (dpr, pm)
        return self._dot[1]

    def paint(self, p, opt, widget):
        """Only the keys in the strips a repaint asks for (as `_Curve` does)."""
        m = p.transform()
        if not len(self.x) or not m.isAffine():
            return
        pad = (self.SIZE + 4.0) / max(abs(m.m11()), 1e-12)
        ends = np.searchsorted(self.x, _strips(m, opt, widget, pad)).reshape(-1, 2)
        if not (ends[:, 1] > ends[:, 0]).any():
            return
        at = np.concatenate([np.arange(a, b) for a, b in ends])
        xs, ys = self.x[at], self.y[at]
        dpr = widget.devicePixelRatioF() if widget is not None else p.device().devicePixelRatioF()
        pm = self._pixmap(dpr)
        frags = np.empty((len(at), 10))
        frags[:, 0], frags[:, 1] = _device_xy(m, xs, ys)       # the dot's centre, pixels
        frags[:, 2:6] = (0.0, 0.0, pm.width(), pm.height())   # all of the pixmap
        frags[:, 6:10] = (1 / dpr, 1 / dpr, 0.0, 1.0)          # scale, rotation, opacity
        np.clip(frags[:, :2], -2.0 ** 30, 2.0 ** 30, out=frags[:, :2])
        p.save()
        p.resetTransform()
        first = shiboken6.wrapInstance(frags.ctypes.data, QPainter.PixmapFragment)
        p.drawPixmapFragments(first, len(frags), pm)
        p.restore()

    def keys_at(self, pos) -> np.ndarray:
        """The times of the keys under ``pos`` (item coordinates), nearest first."""
        px, py = self.pixelWidth(), self.pixelHeight()
        r = self.SIZE / 2 + 1
        if not len(self.x) or not px or not py:
            return np.zeros(0)
        a, b = np.searchsorted(self.x, [pos.x() - r * px, pos.x() + r * px])
        dx = (self.x[a:b] - pos.x()) / px
        dy = (self.y[a:b] - pos.y()) / py
        d = np.hypot(dx, dy)
        near = np.flatnonzero(d <= r)
        return self.x[a:b][near[np.argsort(d[near])]]

    def hoverEvent(self, ev):
        hit = np.zeros(0) if ev.isExit() else self.keys_at(ev.pos())
        vb = self.getViewBox()
        if vb is None:
            return
        if len(hit):
            t = float(hit[0])
            v = float(self.y[np.searchsorted(self.x, t)])
            vb.setToolTip(f"{self._label} key: {v:.2f} at {format_time(t, self.timeline.fps)}")
        elif vb.toolTip().startswith(f"{self._label} key:"):
            vb.setToolTip("")

    def mouseClickEvent(self, ev):
        hit = self.keys_at(ev.pos())
        if ev.button() != Qt.MouseButton.LeftButton or not len(hit):
            ev.ignore()
            return
        self.timeline.select_key(self.channel, float(hit[0]),
                                 add=bool(ev.modifiers() & Qt.KeyboardModifier.ShiftModifier))
        ev.accept()

    def mouseDragEvent(self, ev):
        if ev.button() != Qt.MouseButton.LeftButton:
            ev.ignore()
            return
        if ev.isStart():
            hit = self.keys_at(ev.buttonDownPos())
            if not len(hit):
                ev.ignore()
                return
            t = float(hit[0])
            if (self.channel, t) not in self.timeline.selection:
                self.timeline.select_key(self.channel, t)
            self._drag = ev.buttonDownPos()
        if self._drag is None:
            ev.ignore()
            return
        d = ev.pos() - self._drag
        self.timeline.preview_move(d.x(), d.y())
        if ev.isFinish():
            self._drag = None
            self.timeline.finish_move(d.x(), d.y())
        ev.accept()


class _Bands(pg.GraphicsObject):
    """The exercises as shaded bands, each named at its top left: one item.

    pyqtgraph's LinearRegionItem (with its two edge lines) and a TextItem
    per exercise each worked out their place in Python whenever the view
    moved, and a scroll's repaint spent about 2.5 ms on three exercises.
    Here a band is a rectangle filled where the repaint asks, and a name
    is text drawn at a fixed size.
    """

    MARGIN = 4.0        # pixels from a band's corner to its name (a TextItem's margin)
    TEXT = QColor("#c8ccd2")

    def __init__(self, duration: float):
        super().__init__()
        self._extent = _extent(duration)
        self.bands = []             # (start, end, colour, name, y of the name)
        self.setFlag(QGraphicsItem.GraphicsItemFlag.ItemUsesExtendedStyleOption)
        self.setZValue(-10)

    def set_bands(self, bands):
        self.bands = list(bands)
        self.update()

    def boundingRect(self):
        return self._extent

    def paint(self, p, opt, widget):
        m = p.transform()
        if not self.bands or not m.isAffine():
            return
        r = opt.exposedRect
        for x0, x1, colour, _, _ in self.bands:
            band = QRectF(x0, r.top(), x1 - x0, r.height()).intersected(r)
            if not band.isEmpty():
                p.fillRect(band, colour)
        p.save()
        p.resetTransform()
        p.setPen(self.TEXT)
        down = self.MARGIN + QFontMetricsF(p.font()).ascent()
        for x0, _, _, name, y in self.bands:
            at = m.map(QPointF(x0, y))
            p.drawText(QPointF(at.x() + self.MARGIN, at.y() + down), name)
        p.restore()


class _Curve(pg.PlotCurveItem):
    """A curve drawn cheaply on a software rasteriser.

    - A solid curve strokes only the parts the view repaints: each move of
      the playhead repaints a strip a few pixels wide (a seek two, far
      apart), and stroking all 1,500 segments of each curve for it took
      the UI thread about a millisecond per curve. Dashed ones are drawn
      whole (their pattern would restart at the strip).
    - A pen two or three pixels wide is drawn as one-pixel strokes side by
      side (``_brush``): Qt draws a one-pixel line directly, and a wider one
      as an outline it then fills, 5 times as long without antialiasing
      and 25 times with it (a full timeline redraw of four curves of 1,000
      keys spent 35 ms on them). The look is the same at these widths.
    - Gaps (NaN, as ghosts and proposals have) are kept.
    - Its bounds are the timeline's whole extent, whatever the data (as
      `_Keys`): pyqtgraph works a curve's bounds out in Python from its data
      and the view's pixel size, anew after every scroll and asked some ten
      times a repaint (about 1 ms of a scroll for four curves).
    """

    def __init__(self, duration: float, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._extent = _extent(duration)
        self.setFlag(QGraphicsItem.GraphicsItemFlag.ItemUsesExtendedStyleOption)

    def boundingRect(self):
        return self._extent

    def paint(self, p, opt, widget):
        x, y, pen, m = self.xData, self.yData, self.opts["pen"], p.transform()
        if (x is None or len(x) < 2 or not m.isAffine() or self.opts["shadowPen"] is not None
                or self.opts["fillLevel"] is not None or self.opts["stepMode"]):
            return super().paint(p, opt, widget)
        parts = [(0, len(x))]
        if pen.style() == Qt.PenStyle.SolidLine:
            # from a point a few pixels outside each strip on each side, so
            # that the pen's end caps fall outside it and the strip matches
            # the whole
            pad = 4.0 / max(abs(m.m11()), 1e-12)
            parts = []
            for lo, hi in _strips(m, opt, widget, pad):
                a = max(int(np.searchsorted(x, lo, side="right")) - 1, 0)
                b = min(int(np.searchsorted(x, hi, side="left")) + 1, len(x))
                if b - a >= 2:
                    parts.append((a, b))
            if not parts:
                return
        shapes = [self._shape(m, x[a:b], y[a:b]) for a, b in parts]
        p.save()
        p.resetTransform()
        aa = bool(self.opts["antialias"])
        p.setRenderHint(QPainter.RenderHint.Antialiasing, aa)
        offsets = _brush(pen.widthF(), aa)
        if offsets is None:
            p.setPen(pen)
            offsets = [(0.0, 0.0)]
        else:
            thin = QPen(pen)
            thin.setWidthF(1.0)
            if pen.style() != Qt.PenStyle.SolidLine:
                thin.setDashPattern(_thin_dashes(pen))
            p.setPen(thin)
        for dx, dy in offsets:
            p.setTransform(QTransform.fromTranslate(dx, dy))
            for draw, shape in shapes:
                draw(p, shape)
        p.restore()

    @staticmethod
    def _shape(m, xs, ys):
        """(draw, shape) of these points in device pixels: a pen stroked
        through the view's scaling costs more. Gaps (NaN) make a path."""
        xs, ys = _device_xy(m, xs, ys)
        if np.isfinite(xs).all() and np.isfinite(ys).all():
            return QPainter.drawPolyline, pg.functions.arrayToQPolygonF(xs, ys)
        return QPainter.drawPath, pg.functions.arrayToQPath(xs, ys, connect="finite")


def _thin_dashes(pen: QPen) -> list[float]:
    """``pen``'s dash pattern for a one-pixel pen: its lengths are in pen
    widths, and the wide pen's caps (but for flat ones) lengthen each dash
    by a width, shortening each gap."""
    width = pen.widthF()
    cap = 0.0 if pen.capStyle() == Qt.PenCapStyle.FlatCap else width - 1.0
    return [max(d * width + (cap if i % 2 == 0 else -cap), 0.5)
            for i, d in enumerate(pen.dashPattern())]


def _brush(width: float, antialias: bool):
    """Where to put one-pixel strokes so that together they draw a line
    ``width`` wide; None when one stroke of the pen itself does (one pixel
    wide, or too wide for a few strokes). Without antialiasing a square of
    them, as a square brush draws; with it four, a little apart."""
    if width <= 1.0 or width > 3.5:
        return None
    if antialias:
        r = (width - 1.0) / 2
        return [(-r, 0.0), (r, 0.0), (0.0, -r), (0.0, r)]
    k = int(round(width))
    c = (k - 1) / 2                     # centred on the line, as Qt's stroke is
    return [(i - c, j - c) for i in range(k) for j in range(k)]


class _Proposal(_Curve):
    """A proposal layer's channel, dashed; dragging it up or down rescales
    its range (the top follows the hand; with Shift the whole range moves)."""

    def __init__(self, timeline, channel):
        c = QColor(channel.colour).lighter(150)
        super().__init__(timeline.duration, pen=pg.mkPen(c, width=1.6, style=Qt.PenStyle.DashDotLine))
        self.setClickable(True, width=10)
        self.setZValue(15)
        self.timeline = timeline
        self.channel = channel.id
        self._start = None

    def mouseClickEvent(self, ev):
        ev.ignore()                   # a click (not a drag) near the curve seeks, as elsewhere

    def distance(self, scene_pos) -> float | None:
        """Pixels from ``scene_pos`` to the curve, vertically, where the
        pointer's time is inside it; None when it is not under the pointer."""
        if not self.isVisible():
            return None
        pos = self.mapFromScene(scene_pos)
        if not self.mouseShape().contains(pos):
            return None
        x, y = self.getData()
        if x is None or not len(x):
            return None
        i = int(np.clip(np.searchsorted(x, pos.x()), 1, len(x) - 1))
        j = i - 1 if abs(x[i - 1] - pos.x()) < abs(x[i] - pos.x()) else i
        if not np.isfinite(y[j]):
            return None
        return abs(float(y[j]) - pos.y()) / (self.pixelHeight() or 1.0)

    def mouseDragEvent(self, ev):
        if ev.button() != Qt.MouseButton.LeftButton:
            ev.ignore()
            return
        vb = self.getViewBox()
        if ev.isStart():
            if self.timeline.proposal_at(ev.buttonDownScenePos()) is not self:
                ev.ignore()           # another channel's curve is the one meant
                return
            pc = self.timeline.proposal_channel(self.channel)
            y0 = float(vb.mapSceneToView(ev.buttonDownScenePos()).y())
            self._start = (pc.lo, pc.hi, y0)
        if self._start is None:
            ev.ignore()
            return
        lo, hi, y0 = self._start
        y = float(vb.mapSceneToView(ev.scenePos()).y())
        shift = bool(ev.modifiers() & Qt.KeyboardModifier.ShiftModifier)
        new = rescale(lo, hi, y0, y, shift)
        self.timeline.preview_rescale(self.channel, *new)
        if ev.isFinish():
            self._start = None
            self.timeline.rescale_requested.emit(self.channel, *new)
        ev.accept()


def split_unsure(t: np.ndarray, v: np.ndarray, spans) -> tuple[tuple, tuple]:
    """A proposal curve as two: (times, values) outside the unsure spans and
    inside them, each NaN where the other is drawn; both hold the spans'
    ends, so the two join."""
    if not spans or len(t) < 2:
        return (t, v), (np.array([]), np.array([]))
    ends = np.array([x for ab in spans for x in ab])
    mids = np.array([(a + b) / 2 for a, b in spans])
    extra = np.concatenate([ends, mids])
    extra = extra[(extra > t[0]) & (extra < t[-1])]
    tt = np.union1d(t, extra)
    vv = np.interp(tt, t, v)
    vv[np.isin(tt, t)] = v[np.searchsorted(t, tt[np.isin(tt, t)])]   # NaN gaps kept
    inside = np.zeros(len(tt), bool)
    strictly = np.zeros(len(tt), bool)
    for a, b in spans:
        inside |= (tt >= a - 1e-9) & (tt <= b + 1e-9)
        strictly |= (tt > a + 1e-9) & (tt < b - 1e-9)
    return (tt, np.where(strictly, np.nan, vv)), (tt, np.where(inside, vv, np.nan))


def rescale(lo: float, hi: float, y0: float, y: float, shift: bool) -> tuple[float, float]:
    """The range after dragging a proposal curve from y0 to y: the point
    grabbed follows the hand, up or down (its share of the range kept: the
    top moves, or the bottom once the top is at 1, or the whole range once
    the top would pass below the bottom); with Shift the range moves as a
    whole."""
    span = hi - lo
    if shift:
        d = float(np.clip(y - y0, -lo, 1 - hi))
        return lo + d, hi + d
    y = float(np.clip(y, 0.0, 1.0))
    share = (y0 - lo) / span if span > 1e-6 else 1.0
    if share <= 0.05:                          # grabbed near the bottom: move the bottom
        return float(np.clip(y, 0, hi)), hi
    top = lo + (y - lo) / share
    if top > 1.0 and share < 0.999:            # the top at 1: the bottom comes up
        return float(np.clip((y - share) / (1 - share), 0.0, 0.99)), 1.0
    if top < lo + 0.01:                        # below the bottom: the range moves down,
        lo2 = y - share * span                 # then shrinks onto 0
        if lo2 >= 0.0:
            return lo2, lo2 + span
        return 0.0, float(np.clip(y / share, 0.01, 1.0))
    return lo, float(np.clip(top, lo + 0.01, 1.0))


ACTIVE_ALPHA = 160      # the active curve, on top: another at the same values shows through


def _moved(track, times, dt: float, dv: float):
    """A copy of ``track`` with the keys at ``times`` moved (a drag's preview)."""
    from exertion.track import Track

    t, v = track.times, track.values
    sel = np.isin(np.round(t, 6), np.round(times, 6))
    nt = np.concatenate([t[~sel], t[sel] + dt])
    nv = np.concatenate([v[~sel], np.clip(v[sel] + dv, 0, 1)])
    order = np.argsort(nt, kind="stable")
    return Track(nt[order], nv[order], track.interpolation)


def _active_pen(colour: str):
    """The active channel's curve: on top, three pixels wide, and partly
    see-through, so that another channel's curve at the same values still
    shows through it."""
    c = QColor(colour)
    c.setAlpha(ACTIVE_ALPHA)
    return pg.mkPen(c, width=3)


def _dim_pen(colour: str):
    """Another channel's curve: one pixel, dimmed (solid: a dashed curve is
    stroked whole at every playhead strip, ``_Curve``)."""
    c = QColor(colour).darker(115)
    c.setAlpha(200)
    return pg.mkPen(c, width=1)


def _move_contents_now(view, *_):
    """pyqtgraph moves a view's contents to a new range lazily, as the next
    paint starts, and the move marks the whole view for a second paint
    straight after: each scroll or jump of the timeline was painted twice
    (16 ms, then 7 ms here). Moved when the range changes, it is one."""
    view.updateMatrix()


class Timeline(pg.PlotWidget):
    seek_requested = Signal(float)
    move_requested = Signal(str, object, float, float)  # channel, times, dt, dv
    selection_changed = Signal()
    rescale_requested = Signal(str, float, float)        # channel, lo, hi
    # a right click: where (global pixels), the time there, and the keys
    # under the pointer as (channel, time), nearest first
    menu_requested = Signal(object, float, list)
    loop_requested = Signal(float, float)                # the loop band dragged: in, out
    said = Signal(str)                                   # a line for the status bar

    def __init__(self, channels, duration: float, fps: float):
        super().__init__(background="#1b1d21")
        self.channels = channels
        self.duration = duration
        self.fps = fps
        self.selection: set[tuple[str, float]] = set()
        self.exposed = None         # the region being painted, in paintEvent
        self._follow = QTimer(self, singleShot=True, interval=FOLLOW_MS)
        self._follow.timeout.connect(self._follow_playhead)
        p = self.getPlotItem()
        p.showGrid(x=True, y=True, alpha=0.15)
        p.setLabel("bottom", "time", units="s")
        # seconds at any zoom: pyqtgraph's SI prefix made a 45-minute
        # session "time (ks)", and re-set the label (also the hidden top
        # axis's) on every scroll
        for axis in ("bottom", "top"):
            p.getAxis(axis).enableAutoSIPrefix(False)
        # two levels of time ticks, not three: the third's grid lines (each
        # second in a minute's view) were 6/255 off the background, and
        # working them out in Python cost a scroll about 2.5 ms
        p.getAxis("bottom").setStyle(maxTickLevel=1)
        p.setLabel("left", "intensity")
        p.setYRange(-0.02, 1.05, padding=0)
        p.setXRange(0, min(duration, 60), padding=0)
        p.getViewBox().setLimits(**_limits(duration))
        p.getViewBox().setMouseEnabled(x=True, y=False)
        # exertion's own right-click menu (key actions), not pyqtgraph's
        # generic one (View All, Mouse Mode, Export...), and no auto-range
        # button: the intensity axis is always 0-1
        p.setMenuEnabled(False)
        p.hideButtons()
        self.bands = _Bands(duration)
        p.addItem(self.bands)
        self.curves = {}
        self.keys = {}
        self._tracks = {}
        self._drawn = {}            # channel -> what its curve and keys show
        self._pens = {ch.id: (_active_pen(ch.colour), pg.mkPen(ch.colour, width=1))
                      for ch in channels}
        self._dim = {ch.id: _dim_pen(ch.colour) for ch in channels}
        self.active_channel = None      # set_active: drawn on top, thicker; others dimmed
        for ch in channels:
            self.curves[ch.id] = _Curve(duration, pen=self._pens[ch.id][0])
            p.addItem(self.curves[ch.id])
            k = _Keys(self, ch)
            p.addItem(k)
            self.keys[ch.id] = k
        self.selected_item = pg.ScatterPlotItem(size=13, pen=pg.mkPen("#fff", width=2),
                                                brush=None)
        p.addItem(self.selected_item)
        # heart rate on its own axis
        self.hr_view = pg.ViewBox()
        # its time axis is the timeline's (linked below); left to auto-range,
        # the heart-rate log's span became the timeline's zoom
        self.hr_view.enableAutoRange(x=False)
        p.showAxis("right")
        p.scene().addItem(self.hr_view)
        p.getAxis("right").linkToView(self.hr_view)
        p.getAxis("right").setLabel("heart rate", units="bpm")
        self.hr_view.setXLink(p)
        self.hr_curve = pg.PlotCurveItem(pen=pg.mkPen("#e8e8e8", width=1, style=Qt.PenStyle.DashLine))
        self.hr_view.addItem(self.hr_curve)
        p.getViewBox().sigResized.connect(self._sync_views)
        self.playhead = pg.InfiniteLine(0, angle=90, movable=True,
                                        pen=pg.mkPen("#f0c000", width=2),
                                        hoverPen=pg.mkPen("#ffe070", width=3))
        self.playhead.setZValue(50)
        p.addItem(self.playhead)
        # the loop: a band with a handle at each end (drag them, or the band)
        self.loop_band = pg.LinearRegionItem(
            (0, 1), movable=True, brush=pg.mkBrush(240, 192, 0, 28),
            hoverBrush=pg.mkBrush(240, 192, 0, 48), pen=pg.mkPen("#f0c000", width=2),
            hoverPen=pg.mkPen("#ffe070", width=3), bounds=(0, duration))
        self.loop_band.setZValue(2)
        self.loop_band.setVisible(False)
        p.addItem(self.loop_band, ignoreBounds=True)
        self.loop_band.sigRegionChangeFinished.connect(
            lambda item: self.loop_requested.emit(*item.getRegion()))
        self.playhead.sigDragged.connect(lambda line: self.seek_requested.emit(
            float(np.clip(line.value(), 0, duration))))
        self.scene().sigMouseClicked.connect(self._clicked)
        p.getViewBox().sigXRangeChanged.connect(lambda *_: self._redraw_curves())
        for view in (p.getViewBox(), self.hr_view):
            view.sigRangeChanged.connect(_move_contents_now)
        for axis in ("left", "bottom", "right"):
            # an axis (and its grid) is drawn from a pixmap kept between
            # paints: the playhead's strips and a scroll, which leaves the
            # intensity and heart-rate axes as they were, only copy it
            p.getAxis(axis).setCacheMode(QGraphicsItem.CacheMode.DeviceCoordinateCache)
        self._preview = None
        self._ghost = None          # a trainer.ghost.Ghost: the model's normalised prediction
        self.ghost_curves = {}
        for ch in channels:
            c = QColor(ch.colour)
            c = c.lighter(135)
            item = _Curve(duration, pen=pg.mkPen(c, width=2.4, style=Qt.PenStyle.DashLine))
            item.setZValue(20)      # over the keys: the point is to compare
            p.addItem(item)
            self.ghost_curves[ch.id] = item
        self._layer = None          # a ProposalLayer (exertion assist)
        self.proposal_curves = {}
        self.unsure_curves = {}     # the same, where the proposals are unsure: fainter
        self._proposal_pens = {}
        for ch in channels:
            item = _Proposal(self, ch)
            p.addItem(item)
            self.proposal_curves[ch.id] = item
            c = QColor(ch.colour).lighter(150)
            unsure = QColor(c)
            unsure.setAlpha(70)
            weak = _Curve(duration, pen=pg.mkPen(unsure, width=1.0,
                                                 style=Qt.PenStyle.DotLine))
            weak.setZValue(14)
            p.addItem(weak)
            self.unsure_curves[ch.id] = weak
            faint = QColor(c)
            faint.setAlpha(110)
            self._proposal_pens[ch.id] = (
                pg.mkPen(c, width=2.6, style=Qt.PenStyle.DashDotLine),
                pg.mkPen(faint, width=1.2, style=Qt.PenStyle.DashDotLine))
        self.set_active(channels[0].id)

    def paintEvent(self, ev):
        """Keeps the exposed region while the scene paints: items draw only
        its parts (``_strips``)."""
        self.exposed = ev.region()
        try:
            super().paintEvent(ev)
        finally:
            self.exposed = None

    def _sync_views(self):
        self.hr_view.setGeometry(self.getPlotItem().getViewBox().sceneBoundingRect())

    # -- content -------------------------------------------------------------
    def set_exercises(self, exercises):
        bands = []
        for i, e in enumerate(exercises):
            colour = QColor(("#4a6fa5", "#5a86c5")[i % 2] if e.kind == "cardio"
                            else ("#a5744a", "#c58a5a")[i % 2])
            colour.setAlpha(70)
            load = f" · {e.load_kg:g} kg {e.where or ''}".rstrip() if e.load_kg else ""
            bands.append((e.start_s, e.end_s, colour, f"{e.name}{load}", 1.05 - 0.06 * (i % 2)))
        self.bands.set_bands(bands)

    # -- blind mode ------------------------------------------------------------
    def set_poses(self, poses):
        """Blind mode: the pose set's poses as markers (numbered, a line each),
        and no keyed curve at all, the annotator's own included: what was
        keyed elsewhere must not steer a rating."""
        p = self.getPlotItem()
        for item in (*self.curves.values(), *self.keys.values(), self.selected_item):
            item.setVisible(False)
        p.hideAxis("right")                     # no heart-rate axis either
        self.poses = list(poses)
        self.pose_lines = []
        for i, t in enumerate(self.poses):
            line = pg.InfiniteLine(t, angle=90, movable=False,
                                   pen=pg.mkPen("#8fb3e8", width=1, style=Qt.PenStyle.DotLine),
                                   label=str(i + 1),
                                   labelOpts={"position": 0.93, "color": "#8fb3e8"})
            line.setZValue(5)
            p.addItem(line)
            self.pose_lines.append(line)
        self.pose_marks = pg.ScatterPlotItem(size=11, symbol="t", pen=pg.mkPen("#8fb3e8"))
        self.pose_marks.setZValue(6)
        p.addItem(self.pose_marks)
        self.mark_poses([False] * len(self.poses))

    def mark_poses(self, rated):
        """Which poses have a rating: filled, the others hollow (whether, never
        the value)."""
        brushes = [pg.mkBrush("#8fb3e8") if r else pg.mkBrush(0, 0, 0, 0) for r in rated]
        self.pose_marks.setData(self.poses, [0.97] * len(self.poses), brush=brushes)
        self.pose_rated = list(rated)

    def set_heart_rate(self, times_video, bpm, label: str = ""):
        self.hr_curve.setData(np.asarray(times_video), np.asarray(bpm))
        if len(bpm):
            lo, hi = float(np.min(bpm)), float(np.max(bpm))
            self.hr_view.setYRange(lo - 5, hi + 5)
        self._sync_views()

    def set_ghost(self, ghost):
        """A model's prediction (trainer.ghost.Ghost, or None) beside the keyed
        curves, drawn dashed in each channel's colour, scaled by the channel's
        current keyed maximum."""
        self._ghost = ghost
        self._redraw_ghosts()

    def show_ghost(self, on: bool):
        for item in self.ghost_curves.values():
            item.setVisible(on)

    @property
    def has_ghost(self) -> bool:
        return self._ghost is not None

    @property
    def ghost_visible(self) -> bool:
        return self._ghost is not None and any(i.isVisible() for i in self.ghost_curves.values())

    def _redraw_ghosts(self):
        g = self._ghost
        for cid, item in self.ghost_curves.items():
            if g is None or cid not in g.normalised:
                item.setData([], [])
                continue
            tr = self._tracks.get(cid)
            top = float(tr.values.max()) if tr is not None and len(tr) else None
            item.setData(g.times, scaled(g, cid, top), connect="finite")

    # -- proposals -------------------------------------------------------------
    def set_proposals(self, layer):
        """A proposal layer (or None) drawn dash-dotted in each channel's colour,
        broken where no face was found."""
        self._layer = layer
        for cid, item in self.proposal_curves.items():
            pc = layer.channels.get(cid) if layer is not None else None
            if pc is None:
                item.setData([], [])
                self.unsure_curves[cid].setData([], [])
            else:
                self._draw_proposal(item, pc)

    def _draw_proposal(self, item, pc, lo=None, hi=None):
        if lo is not None:
            pc = pc.rescaled(lo, hi)
        t, v = pc.times, pc.scaled()
        if len(t) > 1 and self._layer.gaps:
            starts = np.array([a for a, _ in self._layer.gaps])
            before = np.searchsorted(t, starts) - 1       # the key before each gap
            broken = np.unique(before[(before >= 0) & (before < len(t) - 1)])
            mid = (t[broken] + t[broken + 1]) / 2
            t = np.insert(t, broken + 1, mid)
            v = np.insert(v, broken + 1, np.nan)
        sure, weak = split_unsure(t, v, pc.unsure)
        item.setData(*sure, connect="finite")
        self.unsure_curves[pc.channel.id].setData(*weak, connect="finite")

    def proposal_at(self, scene_pos):
        """The proposal curve a press at ``scene_pos`` grabs: the active
        channel's when it is under the pointer, else the nearest."""
        near = []
        for cid, item in self.proposal_curves.items():
            d = item.distance(scene_pos)
            if d is not None:
                near.append((cid != self.active_channel, d, cid))
        return self.proposal_curves[min(near)[2]] if near else None

    def set_active(self, cid: str):
        """The active channel: its curve and proposal on top, thicker; the
        others dimmed."""
        if cid == self.active_channel:
            return
        self.active_channel = cid
        for ch in self.channels:
            on = ch.id == cid
            self.curves[ch.id].setPen(self._pen_of(ch.id))
            self.curves[ch.id].setZValue(12 if on else 10)
            self.keys[ch.id].setZValue(13 if on else 11)
            self.keys[ch.id].setOpacity(1.0 if on else 0.55)
            prop = self.proposal_curves[ch.id]
            prop.setPen(self._proposal_pens[ch.id][0 if on else 1])
            prop.setZValue(16 if on else 15)

    def _pen_of(self, cid: str):
        return self._pens[cid][0] if cid == self.active_channel else self._dim[cid]

    def proposal_channel(self, cid: str):
        return self._layer.channels[cid]

    def preview_rescale(self, cid: str, lo: float, hi: float):
        self._draw_proposal(self.proposal_curves[cid], self._layer.channels[cid], lo, hi)

    def show_proposals(self, on: bool):
        for item in (*self.proposal_curves.values(), *self.unsure_curves.values()):
            item.setVisible(on)

    @property
    def has_proposals(self) -> bool:
        return self._layer is not None

    @property
    def proposals_visible(self) -> bool:
        return self._layer is not None and any(i.isVisible()
                                               for i in self.proposal_curves.values())

    def set_tracks(self, tracks: dict):
        self._tracks = tracks
        self.selection = {(c, t) for c, t in self.selection
                          if c in tracks and tracks[c].has_key(t)}
        self._show_selection()
        self._redraw_curves()
        if self._ghost is not None:
            self._redraw_ghosts()

    def _redraw_curves(self):
        """The curves and key markers of the visible span only. Zoomed out over
        a long keying (81,000 keys a channel), markers are decimated to at
        most MAX_MARKERS per channel, evenly over the span, and the curve is
        drawn from CURVE_POINTS samples, as a waveform view does."""
        x0, x1 = self.getPlotItem().getViewBox().viewRange()[0]
        x0, x1 = max(x0, 0.0), min(x1, self.duration)
        if x1 <= x0:
            return
        t = np.linspace(x0, x1, CURVE_POINTS)
        for cid, tr in self._tracks.items():
            if cid not in self.curves:
                continue
            # a channel left as it was drawn is not set again: setting it
            # repaints its items, and an edit changes one channel
            drawn = (tr, tr.revision, tr.interpolation, x0, x1)
            was = self._drawn.get(cid)
            if was is not None and was[0] is tr and was[1:] == drawn[1:]:
                continue
            self._drawn[cid] = drawn
            if len(tr) == 0:
                self.curves[cid].setData([], [])
                self.keys[cid].setData([], [])
                continue
            times = tr.times
            a, b = np.searchsorted(times, x0), np.searchsorted(times, x1, side="right")
            shown_t, shown_v = times[a:b], tr.values[a:b]
            if b - a > MAX_MARKERS:
                shown_t, shown_v = decimate(shown_t, shown_v, x0, x1)
            # the whole view: before the first key and after the last the
            # value is held, and the avatar shows it, so the curve says so;
            # every key's corner is drawn while there are few enough
            if b - a <= CURVE_POINTS and tr.interpolation is Interpolation.LINEAR:
                # exact and light: straight between keys, held at the ends
                tt = np.concatenate(([x0], times[a:b], [x1]))
                xy, pen = (tt, tr.sample(tt)), self._pen_of(cid)
            elif b - a <= CURVE_POINTS:
                tt = np.union1d(t, times[a:b])
                xy, pen = (tt, tr.sample(tt)), self._pen_of(cid)
            else:           # a thin pen: wide lines cost a software rasteriser dearly
                xy, pen = envelope(times[a:b], tr.values[a:b], x0, x1), self._pens[cid][1]
            curve = self.curves[cid]
            same_view = was is not None and was[3:] == drawn[3:]
            span = (changed_span(curve.xData, curve.yData, *xy)
                    if same_view and curve.opts["pen"] == pen else None)
            self._set_part(curve, span, lambda: curve.setData(*xy, pen=pen))
            k = self.keys[cid]
            old = k.x, k.y
            span = changed_points(*old, shown_t, shown_v) if same_view else None
            self._set_part(k, span, lambda: k.setData(shown_t, shown_v))

    def _set_part(self, item, span, set_data):
        """``set_data()``; where only ``span`` (x) of the item changed, only
        that part is repainted (its bounds, the timeline's extent, stay):
        while keying, an edit then costs a strip of the timeline, not all of it."""
        if span == ():
            return
        if span is None:
            set_data()
            return
        with _Quiet(item):
            set_data()
        vb = self.getPlotItem().getViewBox()
        (x0, x1), _ = vb.viewRange()
        pad = 12.0 * (x1 - x0) / max(vb.width(), 1.0)     # pixels: pen and marker sizes
        box = item.boundingRect()
        item.update(QRectF(span[0] - pad, box.top(), span[1] - span[0] + 2 * pad,
                           box.height()))

    def set_loop(self, loop) -> None:
        """Show the transport's loop (in, out) as the band, or hide it."""
        band = self.loop_band
        if loop is None:
            band.setVisible(False)
            return
        if tuple(band.getRegion()) != tuple(loop):
            band.blockSignals(True)
            band.setRegion(loop)
            band.blockSignals(False)
        band.setVisible(True)

    def set_playhead(self, t: float):
        """Move the line when it moves on screen: each move repaints every
        item under it, and playing at 60 Hz moves it a third of a pixel."""
        vb = self.getPlotItem().getViewBox()
        x0, x1 = vb.viewRange()[0]
        px_per_s = max(vb.width(), 1.0) / max(x1 - x0, 1e-9)
        if abs(t - self.playhead.value()) * px_per_s >= 0.5:
            self.playhead.blockSignals(True)
            self.playhead.setValue(t)
            self.playhead.blockSignals(False)
        if not (x0 <= t <= x1) and not self._follow.isActive():  # keep it in view
            self._follow.start()

    def _follow_playhead(self):
        """The view moves to the playhead FOLLOW_MS after it left the view:
        the scroll (every curve set again and the whole timeline repainted,
        the costliest thing the window draws) then runs on its own, not in
        one stretch with the seek or tick that moved the playhead and the
        rest of the window's repaint, and input is served in between (the
        bench's seeks under Xvfb for 2 minutes, longest UI gap: 54 ms
        before, 44 ms after, with the workers at nice 10)."""
        t = self.playhead.value()
        vb = self.getPlotItem().getViewBox()
        x0, x1 = vb.viewRange()[0]
        if not (x0 <= t <= x1):
            w = x1 - x0
            vb.setXRange(t - 0.2 * w, t + 0.8 * w, padding=0)

    # -- interaction ------------------------------------------------------------
    def reset_view(self):
        """The whole video on the time axis and 0-1 on the intensity axis."""
        p = self.getPlotItem()
        p.setYRange(-0.02, 1.05, padding=0)
        p.setXRange(0, self.duration, padding=0)

    def keys_under(self, scene_pos) -> list[tuple[str, float]]:
        """The keys under a point of the scene, (channel, time), nearest first."""
        hits = []
        for cid, item in self.keys.items():
            if not item.isVisible():
                continue
            pos = item.mapFromScene(scene_pos)
            for t in item.keys_at(pos):
                px, py = item.pixelWidth() or 1, item.pixelHeight() or 1
                i = int(np.searchsorted(item.x, t))
                d = np.hypot((t - pos.x()) / px, (item.y[i] - pos.y()) / py)
                hits.append((d, cid, float(t)))
        return [(c, t) for _, c, t in sorted(hits)]

    def _clicked(self, ev):
        vb = self.getPlotItem().getViewBox()
        if ev.button() == Qt.MouseButton.RightButton and not ev.isAccepted():
            if vb.sceneBoundingRect().contains(ev.scenePos()):
                t = float(np.clip(vb.mapSceneToView(ev.scenePos()).x(), 0, self.duration))
                ev.accept()
                self.menu_requested.emit(ev.screenPos().toPoint(), t,
                                         self.keys_under(ev.scenePos()))
            return
        if ev.isAccepted() or ev.button() != Qt.MouseButton.LeftButton:
            return
        ruler = self.getPlotItem().getAxis("bottom").sceneBoundingRect()
        if not (vb.sceneBoundingRect().contains(ev.scenePos()) or ruler.contains(ev.scenePos())):
            return                         # the plot and its time ruler seek
        t = vb.mapSceneToView(ev.scenePos()).x()
        if not ev.modifiers() & Qt.KeyboardModifier.ShiftModifier:
            self.clear_selection()
        self.seek_requested.emit(float(np.clip(t, 0, self.duration)))

    def select_key(self, channel: str, t: float, add: bool = False):
        if not add:
            self.selection = set()
        self.selection ^= {(channel, t)}
        self._show_selection()
        self.selection_changed.emit()

    def clear_selection(self):
        if self.selection:
            self.selection = set()
            self._show_selection()
            self.selection_changed.emit()

    def _show_selection(self, dt: float = 0.0, dv: float = 0.0):
        pts = []
        for c, t in self.selection:
            tr = self._tracks.get(c)
            if tr is None:
                continue
            pts.append((t + dt, float(np.clip(tr.value_at(t) + dv, 0, 1))))
        if pts or len(self.selected_item.data):    # none shown and none to show: no repaint
            self.selected_item.setData([p[0] for p in pts], [p[1] for p in pts])

    def _limit_move(self, dt: float) -> tuple[float, bool]:
        """``dt`` on frames, limited so that no selected key passes a key of
        its channel that is not moved (it stops a frame short); and whether
        it was limited."""
        dt = round(dt * self.fps) / self.fps
        f = 1.0 / self.fps
        lo, hi = -np.inf, np.inf
        for c, moved in self._selected_by_channel().items():
            tr = self._tracks.get(c)
            if tr is None or not len(tr):
                continue
            times = tr.times
            sel = np.isin(np.round(times * self.fps), np.round(np.asarray(moved) * self.fps))
            idx = np.arange(len(times))
            # for each key, the nearest key not moved before and after it
            before = np.maximum.accumulate(np.where(~sel, idx, -1))
            after = np.minimum.accumulate(np.where(~sel, idx, len(times))[::-1])[::-1]
            i = np.flatnonzero(sel)
            b, a = before[i], after[i]
            if np.any(b >= 0):
                lo = max(lo, float(np.max(times[b[b >= 0]] + f - times[i[b >= 0]])))
            if np.any(a < len(times)):
                hi = min(hi, float(np.min(times[a[a < len(times)]] - f
                                          - times[i[a < len(times)]])))
        limited = float(np.clip(dt, lo, hi)) if lo <= hi else 0.0
        return round(limited * self.fps) / self.fps, abs(limited - dt) > 1e-9

    def preview_move(self, dt: float, dv: float):
        """While a key is dragged: the keys and their curves where the drop
        would put them."""
        dt, limited = self._limit_move(dt)
        self._show_selection(dt, dv)
        x0, x1 = self.getPlotItem().getViewBox().viewRange()[0]
        for c, times in self._selected_by_channel().items():
            tr = self._tracks.get(c)
            if tr is None or c not in self.curves:
                continue
            moved = _moved(tr, times, dt, dv)
            x = np.union1d(np.linspace(x0, x1, 400), moved.times[(moved.times >= x0)
                                                                  & (moved.times <= x1)])
            self.curves[c].setData(x, moved.sample(x), pen=self._pen_of(c))
            self._drawn.pop(c, None)           # drawn anew from the keys after the drop
        if limited:
            self.said.emit("a key stops a frame before its neighbour: keys keep their order")

    def _selected_by_channel(self) -> dict[str, list[float]]:
        by_channel: dict[str, list[float]] = {}
        for c, t in self.selection:
            by_channel.setdefault(c, []).append(t)
        return by_channel

    def finish_move(self, dt: float, dv: float):
        dt, _ = self._limit_move(dt)
        moved = set()
        for c, times in self._selected_by_channel().items():
            self.move_requested.emit(c, times, dt, dv)
            moved |= {(c, round((t + dt) * self.fps) / self.fps) for t in times}
        self.selection = moved
        self._show_selection()
