"""The annotator's main window: participant video next to the avatar, the
timeline, the channel sliders and the transport, wired to the Qt-free core.

Data flows one way: input (sliders, keys, devices) -> Keying/Editor ->
views redraw from the model on the next tick.
"""

from __future__ import annotations

import html
import math
from collections import deque

import numpy as np
from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtGui import QKeySequence
from PySide6.QtWidgets import (QDoubleSpinBox, QFrame, QHBoxLayout, QLabel, QMainWindow,
                               QPushButton, QSpinBox, QSplitter, QTextBrowser, QVBoxLayout,
                               QWidget)

from exertion.annotator.actions import ViewActions
from exertion.annotator.banner import Banner
from exertion.annotator.bindings import help_rows, normalise
from exertion.annotator.controls import ChannelPanel
from exertion.annotator.device_input import DeviceInput
from exertion.annotator.images import ImageView
from exertion.annotator.keyboard import KeyingSurface, close_keys, focus_ring_css
from exertion.annotator.menus import build_menus
from exertion.annotator.refit import ProposalRefit
from exertion.annotator.syncpanel import SyncPanel
from exertion.annotator.timeline import Timeline, legend_html
from exertion.annotator.timeline_menu import show_menu
from exertion.annotator.workers import AvatarWorker, FrameWorker, now
from exertion.controller import Controller
from exertion.devices.clock import StampClock
from exertion.errors import InputError
from exertion.keying import Keying
from exertion.session_undo import SessionUndo
from exertion.trainer.ghost import session_ghost
from exertion.transport import Transport, format_time


TICK_MS = 15                     # the UI tick: transport, keying, autosave, redraw
IDLE_TICK_MS = 200               # ... while paused with nothing moving
TRACKS_REDRAW_PLAYING_S = 0.25   # the timeline's curves redraw at most this often playing
TRACKS_REDRAW_PAUSED_S = 0.08    # ... and paused
STEP_FRAMES = 30                 # moves back up to this far are steps (prefetched backwards)
AVATAR_PLAYING_HZ = 40           # playing, the avatar is drawn at most this often (once a frame)
LATENCY_SAMPLES = 10_000         # change -> picture times kept for the benchmarks
WINDOW_SIZE = (1280, 900)        # the first size, where the screen has room


class AnnotatorWindow(QMainWindow):
    # a device thread says "events are waiting": queued to the UI thread, so
    # a fader move is applied at once rather than at the next timer tick
    device_event = Signal()
    open_session = Signal(str)      # File > Open: the app swaps the window for that session

    def __init__(self, session, store, video, head, bindings: dict[str, str],
                 hr_log=None, jump_frames: int = 10, reaction_delay_ms: int = 0,
                 avatar_size: int = 512, poses: list[float] | None = None, devices=None,
                 keys_path=None):
        super().__init__()
        if poses:
            hr_log = None               # blind: no cue of effort (heart rate, exercises)
        self.session = session
        self.store = store
        self.video = video
        self.bindings = bindings
        self.keys_path = keys_path
        self.jump_frames = jump_frames
        self.channel_ids = [c.id for c in session.channels]
        self.transport = Transport(fps=video.fps, duration=video.frame_count / video.fps)
        self.keying = Keying(store.editor, self.transport, self.channel_ids,
                             reaction_delay_s=reaction_delay_ms / 1000.0, only_at=poses)
        self.poses = poses
        self._shown_frame = None
        self._asked_frame = None
        self._travel = 1                # which way the playhead last moved (prefetch)
        self._key_clock = StampClock()  # key presses keyed when they arrived
        self._avatar_values = None
        self._avatar_frame, self._avatar_asked = None, float("-inf")   # the last asked for
        self._tracks_dirty = True
        self._last_tracks_draw = 0.0
        # the latest change -> picture times (bench/annotator_latency.py reads them)
        self.latencies = {"avatar": deque(maxlen=LATENCY_SAMPLES),
                          "frame": deque(maxlen=LATENCY_SAMPLES)}
        self._pending_value_time = None
        self._closed = False

        self.video_view = ImageView("loading video…")
        self.avatar_view = ImageView("rendering avatar…")
        # under the avatar: what the head cannot show (a channel it has nothing for)
        self.avatar_note = QLabel()
        self.avatar_note.setWordWrap(True)
        self.avatar_note.setStyleSheet("QLabel { color: #f5c26b; padding: 2px 6px; }")
        avatar_box = QWidget()
        ab = QVBoxLayout(avatar_box)
        ab.setContentsMargins(0, 0, 0, 0)
        ab.setSpacing(0)
        ab.addWidget(self.avatar_view, 1)
        ab.addWidget(self.avatar_note)
        top = QSplitter(Qt.Orientation.Horizontal)
        top.addWidget(self.video_view)
        top.addWidget(avatar_box)
        top.setSizes([1, 1])
        self.timeline = Timeline(session.channels, self.transport.duration, video.fps)
        if poses:
            self.timeline.set_poses(poses)
        else:
            self.timeline.set_exercises(session.exercises)
        self.timeline.seek_requested.connect(self.seek)
        self.timeline.move_requested.connect(self._move_keys)
        self.timeline.rescale_requested.connect(self._rescale_proposal)
        self.timeline.loop_requested.connect(self._loop_dragged)
        self.timeline.said.connect(lambda text: self.say(text, 2500))
        self.timeline.menu_requested.connect(
            lambda where, t, under: show_menu(self, where, t, under))
        self.last_menu = None
        self.proposals = None           # a ProposalLayer, and the file it came from
        self.proposals_path = None
        self._proposals_dirty = False  # a range dragged, not yet written (save_proposals)
        self._proposals_at = 0.0
        self.panel = ChannelPanel(session.channels)
        for s in self.panel.sliders.values():
            s.moved.connect(self._slider_moved)
            s.released.connect(self.keying.release)
            s.picked.connect(self._pick)
        self.banner = Banner()
        self.help = QTextBrowser()
        self.help.setHtml(self._help_html())
        self.help.setWindowTitle("exertion: keys")
        self.help.resize(520, 640)
        close_keys(self.help)

        self.time_label = QLabel()
        self.time_label.setStyleSheet("font-family: monospace; font-size: 15px;")
        self.speed_label = QLabel()
        self.mode_label = QLabel()
        self.mode_label.setStyleSheet("color: #f0c000; font-weight: bold;")
        play = QPushButton("▶ / ❚❚")
        play.clicked.connect(lambda: self.act("play_pause"))
        back = QPushButton("◀◀")
        back.clicked.connect(lambda: self.act("shuttle_back"))
        fwd = QPushButton("▶▶")
        fwd.clicked.connect(lambda: self.act("shuttle_forward"))
        for b in (play, back, fwd):
            b.setFocusPolicy(Qt.FocusPolicy.NoFocus)
        self.jump_box = QSpinBox()
        self.jump_box.setRange(1, 10000)
        self.jump_box.setValue(jump_frames)
        self.jump_box.setPrefix("jump ")
        self.jump_box.setSuffix(" frames")
        self.delay_box = QDoubleSpinBox()
        self.delay_box.setRange(0, 2000)
        self.delay_box.setDecimals(0)
        self.delay_box.setValue(reaction_delay_ms)
        self.delay_box.setPrefix("reaction delay ")
        self.delay_box.setSuffix(" ms")
        self.delay_box.valueChanged.connect(
            lambda v: setattr(self.keying, "reaction_delay_s", v / 1000.0))
        bar = QHBoxLayout()
        for w in (back, play, fwd, self.time_label, self.speed_label, self.mode_label):
            bar.addWidget(w)
        bar.addStretch()
        bar.addWidget(self.jump_box)
        bar.addWidget(self.delay_box)
        self.hr_log = hr_log
        self.sync_panel = SyncPanel(session, video.fps)
        self.sync_panel.changed.connect(lambda _s: self._show_heart_rate())
        self.history = SessionUndo(store.editor, self._apply_setting)
        self.sync_panel.recorded.connect(
            lambda before, after, what: self.history.record_setting("sync", before, after, what,
                                                                    now()))
        self.sync_panel.setVisible(hr_log is not None)
        bottom = QWidget()
        bl = QVBoxLayout(bottom)
        bl.setContentsMargins(0, 0, 0, 0)
        bl.addLayout(bar)
        bl.addWidget(self.sync_panel)
        from exertion.annotator.cameras import CameraNudge, CameraSet

        self.cameras = CameraSet(session, video)      # V shows the next one
        for problem in self.cameras.problems:
            self.show_banner(problem)
        self.camera_nudge = CameraNudge(self.cameras, lambda: self._refresh(force=True))
        bl.addWidget(self.camera_nudge)
        bl.addWidget(self.panel)
        self.legend = QLabel(legend_html(session.channels, blind=bool(poses)))
        self.legend.setStyleSheet("font-size: 11px; padding: 0 4px;")
        timeline_box = QWidget()
        tl = QVBoxLayout(timeline_box)
        tl.setContentsMargins(0, 0, 0, 0)
        tl.setSpacing(0)
        tl.addWidget(self.legend)
        tl.addWidget(self.timeline, 1)
        self.timeline.setMinimumHeight(120)
        top.setMinimumHeight(140)
        main = QSplitter(Qt.Orientation.Vertical)
        main.setChildrenCollapsible(False)
        main.addWidget(top)
        main.addWidget(timeline_box)
        main.addWidget(bottom)
        # shares of the height: pictures, timeline (>= 35 %), controls
        main.setStretchFactor(0, 40)
        main.setStretchFactor(1, 40)
        main.setStretchFactor(2, 0)
        main.setSizes([400, 400, 10])
        self.splitter = main
        central = QWidget()
        cl = QVBoxLayout(central)
        cl.setContentsMargins(2, 2, 2, 2)
        cl.addWidget(self.banner)
        cl.addWidget(main, 1)
        self.setCentralWidget(central)

        self.status_annotator = QLabel(f"annotator: {store.annotator}")
        self.status_save = QLabel()
        self.status_devices = QLabel("no MIDI surface · no 3D mouse")
        sb = self.statusBar()
        sb.addWidget(self.status_annotator)
        sb.addWidget(self._sep())
        sb.addWidget(self.status_save)
        sb.addPermanentWidget(self.status_devices)

        self._show_heart_rate()
        if hr_log is not None and session.sync.hr_offset_s is None:
            self.show_banner("The heart-rate log is not synced to the video yet: "
                             "'find the beep' below (or exertion sync) places its curve.")

        self.frames = FrameWorker(video, self.video_view.target_size)
        self.frames.ready.connect(self._frame_ready)
        self.frames.failed.connect(lambda m: self.show_banner(f"video: {m}"))
        self.head = head
        self._note_avatar()
        self.avatar = AvatarWorker(head, avatar_size, self.avatar_view.target_size)
        self.avatar.ready.connect(self._avatar_ready)
        self.avatar.failed.connect(lambda m: self.show_banner(f"avatar: {m}"))
        self.frames.start()
        self.avatar.start()
        self.refit = ProposalRefit(self)
        store.editor.subscribe(self._edited)

        self.controller = Controller(self.transport, self.keying, store.editor, self.history,
                                     session.channels, poses, clock=now)
        self.controller.jump_frames = jump_frames
        self.jump_box.valueChanged.connect(lambda n: setattr(self.controller, "jump_frames", n))
        self.controller.on_say = self.say
        self.controller.on_status = self.device_status
        self.controller.on_change = self._changed
        self.view_actions = ViewActions(self)
        self.menu_actions = build_menus(self)
        self.device_input = DeviceInput(self, devices)
        self._setup_keyboard()
        self.timer = QTimer(self)
        self.timer.setInterval(TICK_MS)
        self.timer.timeout.connect(self._tick)
        self.timer.start()
        self.resize(*self._fitting_size())
        if self.poses:
            self.transport.seek(self.poses[0])
        self._return_to_last_place()
        self._refresh(force=True)

    @staticmethod
    def _fitting_size() -> tuple[int, int]:
        """1280 x 900, or less on a smaller screen (a 1366 x 768 laptop): the
        window never opens larger than the screen's free area."""
        from PySide6.QtGui import QGuiApplication

        w, h = WINDOW_SIZE
        screen = QGuiApplication.primaryScreen()
        if screen is None or QGuiApplication.platformName() in ("offscreen", "minimal"):
            return w, h
        free = screen.availableGeometry()
        return min(w, free.width()), min(h, free.height() - 40)   # room for the title bar

    def set_model(self, model, label: str = "model") -> str:
        """Show ``model``'s prediction for this session as dashed ghost curves;
        returns a status line (or raises InputError saying why it cannot)."""
        if self.hr_log is None:

            raise InputError("no heart-rate log: the model's inputs come from it")
        g = session_ghost(self.session, self.store.annotation, self.hr_log, self.video.fps,
                          self.video.frame_count, model)
        self.timeline.set_ghost(g)
        self.timeline.show_ghost(True)
        return f"dashed curves: {label}'s prediction (G hides them)" + \
            (f"; {g.note}" if g.note else "")

    def set_proposals(self, layer, path) -> str:
        """Show a proposal layer (exertion assist) as dash-dotted curves; its keys
        enter this annotator's only by accepting (T, Ctrl+T; with Shift over unsure spans)."""
        self.proposals, self.proposals_path = layer, path
        self.timeline.set_proposals(layer)
        self.timeline.show_proposals(True)
        labels = {c.id: c.label for c in self.session.channels}
        weak = [labels.get(cid, cid) for cid, info in layer.provenance.get("scaling", {}).items()
                if isinstance(info, dict) and info.get("note")]
        return (f"dash-dotted: proposals {layer.name!r}. T accepts the active channel's over "
                "the loop (or all), Ctrl+T every channel's, not where faint (unsure; Shift: "
                "there too); drag to rescale; P hides"
                + (f"; weak measure: {', '.join(weak)}" if weak else ""))

    def accept_proposals(self, channels: list[str], unsure: bool = False) -> str:
        """The proposals of ``channels`` replace their keys over the loop span
        (or the whole video): one undo step. Over a span the proposals are
        unsure of, the keys stay unless ``unsure`` (Shift). Returns the
        status line."""
        layer = self.proposals
        if layer is None:
            return "no proposals: run exertion assist on this session first"
        span = self.transport.loop or (0.0, self.transport.duration)
        fps = self.transport.fps
        keys = {c: layer.channels[c].accepted(*span, self.store.annotation.track(c), fps, unsure)
                for c in channels if c in layer.channels}
        held = 0.0 if unsure else max((layer.channels[c].unsure_within(*span) for c in keys),
                                      default=0.0)
        if not keys:
            return "the proposal layer has none of these channels"
        if not any(len(t) for t, _ in keys.values()):
            return ("nothing proposed in the loop (no face found there?): nothing accepted"
                    if self.transport.loop else "nothing proposed: nothing accepted")
        if self.transport.loop:
            keys, span = self._anchored(keys, span)
        self.keying.release_all()
        before = {c: len(self.store.annotation.track(c).between(*span)) for c in keys}
        if not self.store.editor.replace_spans(keys, *span):
            return "the proposals are already the keys there"
        added = sum(len(t) for t, _ in keys.values())
        where = "over the loop" if self.transport.loop else "over the whole video"
        names = ", ".join(self.session.channels[self.channel_ids.index(c)].label for c in keys)
        but = f" but {held:.0f} s unsure (Shift: that too)" if held > 0 else ""
        return (f"accepted {names}{but} {where}: {added} keys (replacing "
                f"{sum(before.values())}); Ctrl+Z undoes")

    def refit_proposals(self) -> None:
        """Ctrl+R: the proposals refitted to this annotator's keys (off the UI thread)."""
        self.say(self.refit.start(), 4000)

    def _anchored(self, keys: dict, span):
        """Proposals for a loop, with a key on the frame just outside each of
        its ends holding the curve as it was there, so that accepting
        changes nothing outside the loop (a channel with no keys yet has no
        curve outside to keep)."""
        fps, end = self.transport.fps, self.transport.last_time
        lo, hi = span[0] - 1 / fps, span[1] + 1 / fps
        out = {}
        for c, (t, v) in keys.items():
            tr = self.store.annotation.track(c)
            t, v = list(t), list(v)
            if len(tr):
                if lo >= 0:
                    t.insert(0, lo)
                    v.insert(0, float(tr.value_at(lo)))
                if hi <= end:
                    t.append(hi)
                    v.append(float(tr.value_at(hi)))
            out[c] = (np.asarray(t), np.asarray(v))
        return out, (max(lo, 0.0), min(hi, end))

    def _loop_dragged(self, t0: float, t1: float) -> None:
        """The loop band's handles (or the band) dragged: the loop, on frames."""
        fps = self.transport.fps
        t0, t1 = (round(t * fps) / fps for t in (t0, t1))
        self.transport.set_loop(t0, t1)
        self.controller.loop_in, self.controller.loop_out = t0, t1
        if self.transport.loop is None:
            self.say("the loop needs two different frames: drag its ends apart, or I and O")
        else:
            self.say(f"loop {format_time(t0, fps)} to {format_time(t1, fps)}", 2500)
        self._refresh()

    def _rescale_proposal(self, cid: str, lo: float, hi: float):
        """A proposal curve dragged to a new range: one undo step, written
        to the layer file with the session's other edits (``save_proposals``)."""
        pc = self.proposals.channels[cid]
        label = self._label(cid)
        self.history.record_setting(f"proposal:{cid}", (pc.lo, pc.hi), (lo, hi),
                                    f"rescale {label} proposals", now(), merge_s=0.0)
        self._set_proposal_range(cid, (lo, hi))
        self.statusBar().showMessage(f"{label} proposals now span {lo:.2f}-{hi:.2f}", 3000)

    def _set_proposal_range(self, cid: str, lo_hi) -> None:
        from exertion.annotation import now_iso

        layer = self.proposals
        layer.channels[cid] = layer.channels[cid].rescaled(*lo_hi)
        layer.modified = now_iso()
        self.timeline.set_proposals(layer)
        self._proposals_dirty, self._proposals_at = True, now()

    def save_proposals(self) -> None:
        """Write the proposal layer's ranges if they changed (with a save of
        the keys: Ctrl+S, autosave, closing)."""
        from exertion.io.proposal_file import write_layer

        if not self._proposals_dirty or self.proposals_path is None:
            return
        try:
            write_layer(self.proposals_path, self.proposals)
            self._proposals_dirty = False
        except (OSError, InputError) as e:
            self.show_banner(f"proposal ranges not saved: {e}")

    def _label(self, cid: str) -> str:
        return next(c.label for c in self.session.channels if c.id == cid)

    # what the device router needs of the window
    def say(self, text: str, ms: int = 4000):
        self.statusBar().showMessage(text, ms)

    def device_status(self, text: str):
        self.status_devices.setText(text)

    def _apply_setting(self, name: str, value):
        if name == "sync":
            self.sync_panel.restore(value)
        elif name.startswith("proposal:") and self.proposals is not None:
            self._set_proposal_range(name.split(":", 1)[1], value)

    def _show_heart_rate(self):
        s, log = self.session.sync, self.hr_log
        if log is None or s.hr_offset_s is None:
            self.timeline.set_heart_rate([], [])
            return
        self.timeline.set_heart_rate(s.log_to_video(log.hr.times), log.hr.values)

    @staticmethod
    def _sep():
        f = QFrame()
        f.setFrameShape(QFrame.Shape.VLine)
        return f

    # -- where the annotator left off -------------------------------------------------
    def _return_to_last_place(self) -> None:
        """Reopened, the session shows the time and zoom it was left at."""
        from exertion.annotator.settings import last_place

        place = last_place(self.session.folder, self.store.annotator, self.store.pose_set)
        if place is None:
            return
        t, (x0, x1) = place
        d = self.transport.duration
        self.transport.seek(min(max(t, 0.0), d))
        if 0 <= x0 < x1 <= d + 1:
            self.timeline.getPlotItem().setXRange(x0, min(x1, d), padding=0)

    def _remember_place(self) -> None:
        from exertion.annotator.settings import remember_place

        try:
            view = self.timeline.getPlotItem().getViewBox().viewRange()[0]
            remember_place(self.session.folder, self.store.annotator, self.store.pose_set,
                           self.transport.time, view)
        except OSError:
            pass                # a read-only config folder: nothing to keep, nothing lost

    # -- lifecycle -----------------------------------------------------------------
    def _setup_keyboard(self) -> None:
        """Keys go where the person looks (``keyboard.py``): the keying
        surface starts with them; fields keep theirs until Esc or Enter."""
        self.jump_box.setAccessibleName("the jump box")
        self.delay_box.setAccessibleName("the reaction delay")
        self.sync_panel.offset.setAccessibleName("the heart-rate sync offset")
        self.camera_nudge.offset.setAccessibleName("the camera offset")
        self.keyboard = KeyingSurface(self, self.handle_key)
        for view in (self.video_view, self.avatar_view):
            view.setStyleSheet(view.styleSheet() + focus_ring_css("ImageView"))
        self.timeline.setStyleSheet(focus_ring_css("Timeline"))
        self.timeline.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.keyboard.add(self.timeline, home=True)
        self.keyboard.add(self.video_view, self.avatar_view, self.panel, self.legend)
        self.keyboard.add_fields()
        self.status_keys = QLabel(self.keyboard.where())
        self.statusBar().addPermanentWidget(self.status_keys)
        self.keyboard.focus_moved.connect(self.status_keys.setText)

    def showEvent(self, ev):
        super().showEvent(ev)
        if self.focusWidget() is None:
            self.keyboard.focus()

    def closeEvent(self, ev):
        self.shutdown()
        super().closeEvent(ev)

    @property
    def closed(self) -> bool:
        return self._closed

    def workers_ready(self) -> bool:
        """The first video frame and avatar image are on screen: the workers
        have set up."""
        return bool(self.video_view.shown and self.avatar_view.shown)

    def shutdown(self):
        if self._closed:
            return
        self._closed = True
        self.timer.stop()
        self._remember_place()
        self.keying.release_all()
        self.device_input.stop()
        self.frames.stop()
        self.avatar.stop()
        self.refit.stop()
        self.sync_panel.close_panel()
        self.save_proposals()
        self.store.close()
        self.video.close()
        self.cameras.close()
        self.help.close()

    def show_banner(self, text: str):
        self.banner.add(text)

    # -- input -----------------------------------------------------------------------
    def handle_key(self, ev, pressed: bool) -> bool:
        if ev.key() == Qt.Key.Key_K and not ev.modifiers():
            self.controller.k_held = pressed
        if not pressed:
            return False
        name = normalise(QKeySequence(ev.keyCombination()).toString())
        action = self.bindings.get(name)
        if action is None and ev.text() and ev.text() in self.bindings:
            action = self.bindings[ev.text()]
        if action is None:
            return False
        self.act(action, self._key_clock.arrival(ev.timestamp(), now()))
        return True

    def act(self, action: str, at: float | None = None):
        """Do a named action (exertion/controller.py, and the window's own in
        exertion/annotator/actions.py), then redraw. ``at``: when the key
        press that asked for it arrived."""
        self.controller.run(action, at)
        if self._closed:                # quit (or open another session): nothing to draw
            return
        self._refresh()
        self._retime()

    def _pick(self, channel: str):
        if not self.keying.pass_mode:
            self.keying.select(channel)

    def _slider_moved(self, channel: str, value: float):
        self.change(channel, value, now())

    def change(self, channel: str, value: float, t: float, refresh: bool = True) -> bool:
        """A control set a channel's value at ``t``, its arrival (the
        controller keys it or says why not)."""
        return self.controller.change(channel, value, t, refresh)

    def _changed(self, t: float | None, refresh: bool):
        """After a change: the avatar's latency counts from its arrival."""
        if t is not None and self._pending_value_time is None:
            self._pending_value_time = t
        if refresh:
            self._refresh()
        self._retime()

    def _move_keys(self, channel, times, dt, dv):
        try:
            self.store.editor.move_keys(channel, times, dt, dv)
        except ValueError as e:
            self.statusBar().showMessage(str(e), 3000)

    def seek(self, t: float):
        self.controller.seek(t)
        self._refresh()

    # -- model -> views ---------------------------------------------------------------
    def _edited(self, changes):
        self._tracks_dirty = True

    def _tick(self):
        t = now()
        self.transport.tick(t)
        self.keying.tick(t)
        self.device_input.upkeep(t)
        saved = self.store.maybe_autosave()
        if self._proposals_dirty and (saved or t - self._proposals_at >= self.store.autosave_s):
            self.save_proposals()           # at the keys' autosave pace
        self._refresh()
        self._retime()

    def _retime(self):
        """The tick runs every 15 ms while something moves (playing, a control
        held, curves to redraw), else every 200 ms: paused and idle, the window
        costs next to nothing."""
        busy = (self.transport.playing or self.keying.busy or self._tracks_dirty)
        want = TICK_MS if busy else IDLE_TICK_MS
        if self.timer.interval() != want:
            self.timer.setInterval(want)

    def _refresh(self, force: bool = False):
        tr, k = self.transport, self.keying
        frame = tr.frame
        if frame != self._asked_frame or force:
            # the way the playhead travels, playing or stepping: the
            # prefetcher decodes ahead that way. A jump further back than a
            # step is a seek, not travel: decoding whole groups behind it
            # would only slow the next seek.
            if tr.playing:
                self._travel = -1 if tr.speed < 0 else 1
            elif self._asked_frame is not None and frame != self._asked_frame:
                self._travel = -1 if -STEP_FRAMES <= frame - self._asked_frame < 0 else 1
            self._asked_frame = frame
            if self.cameras.current == 0:
                self.frames.request((frame, self._travel, now()))
            else:
                cam = self.cameras
                self.frames.request((cam.frame_for(tr.time), self._travel, now(),
                                     cam.sources[cam.current]))
        self.timeline.set_active(k.active_channel)
        values = k.values()
        t = now()
        # playing, the pose changes on every tick; the avatar is drawn once per
        # video frame (at most AVATAR_PLAYING_HZ), with the values of that tick
        playing_on = (tr.playing and (frame == self._avatar_frame or
                                      t - self._avatar_asked < 1 / AVATAR_PLAYING_HZ))
        if (values != self._avatar_values and not playing_on) or force:
            self._avatar_values = values
            self._avatar_frame, self._avatar_asked = frame, t
            asked = self._pending_value_time or t
            self._pending_value_time = None
            self.avatar.request((values, asked))
        self.timeline.set_playhead(tr.time)
        self.timeline.set_loop(tr.loop)
        throttle = TRACKS_REDRAW_PLAYING_S if tr.playing else TRACKS_REDRAW_PAUSED_S
        if self._tracks_dirty and t - self._last_tracks_draw > throttle:
            if self.poses:
                self.timeline.mark_poses(self._rated())
            else:
                self.timeline.set_tracks(self.store.annotation.tracks)
            self._tracks_dirty = False
            self._last_tracks_draw = t
        for i, cid in enumerate(self.channel_ids):
            s = self.panel.sliders[cid]
            s.show_state(values[cid], k.key_here(cid), i == k.active, k.accepts(cid),
                         k.progress(cid), self.device_input.positions.get(cid))
        self.time_label.setText(format_time(tr.time, tr.fps))
        speed = f"{tr.speed:+g}x" if tr.playing else "paused"
        loop = f"  loop {tr.loop[0]:.2f}-{tr.loop[1]:.2f} s" if tr.loop else ""
        self.speed_label.setText(speed + loop)
        mode = []
        if k.pass_mode:
            mode.append(f"PASS: {self.session.channels[k.active].label}")
        if self.poses:
            mode.append(self._pose_text())
        self.mode_label.setText("   ".join(mode))
        dirty = self.store.dirty
        self.status_save.setText(self.store.save_error or self.store.journal.sync_error or
                                 ("unsaved edits (safe in the journal)" if dirty else "saved"))
        name = self.session.title or self.session.folder.name
        self.setWindowTitle(f"{'* ' if dirty else ''}{name} — {self.store.annotator} — exertion")

    # -- blind mode ----------------------------------------------------------------
    def pose_index(self) -> int | None:
        """The pose at the playhead (0-based), None between poses."""
        t, half = self.transport.time, 0.5 / self.transport.fps
        for i, p in enumerate(self.poses or ()):
            if abs(t - p) < half:
                return i
        return None

    def _rated(self) -> list[bool]:
        """Per pose: rated on every channel."""
        tracks = self.store.annotation.tracks
        fps = self.transport.fps
        on_frame = [math.floor(p * fps + 1e-6) / fps for p in self.poses]   # where seek lands
        return [all(tracks[c].has_key(f) or tracks[c].has_key(p) for c in self.channel_ids)
                for p, f in zip(self.poses, on_frame)]

    def _pose_text(self) -> str:
        i, n = self.pose_index(), len(self.poses)
        done = sum(self.timeline.pose_rated)
        if i is None:
            return f"BLIND: between poses ({done} of {n} rated; , and . go to a pose)"
        return f"BLIND: pose {i + 1} of {n} ({done} rated)"

    def _frame_ready(self, index, img, asked):
        self.video_view.show_image(img)
        self._shown_frame = index
        self.latencies["frame"].append(now() - asked)

    def switch_camera(self) -> None:
        """V: the next camera of the session (the main video after the last)."""
        if len(self.cameras) < 2:
            self.say("this session has no other cameras ([[media.cameras]] in session.toml)")
            return
        k = self.cameras.next()
        self.camera_nudge.show_camera()
        self.say(f"showing {'the main video' if k == 0 else 'camera ' + self.cameras.names[k]}")
        self._refresh(force=True)

    def set_head(self, head) -> None:
        """Show another avatar (File > Avatar...): drawn from the next pose on."""
        self.head = head
        self.avatar.set_head(head)
        self._note_avatar()
        self._avatar_values = None          # ask for the current pose again
        self._refresh()

    def _note_avatar(self) -> None:
        from exertion.annotator.avatar import unmapped_note

        note = unmapped_note(self.head, self.session.channels)
        self.avatar_note.setText(note or "")
        self.avatar_note.setVisible(note is not None)
        self.avatar_note.setToolTip(self.head.mapping_report())
        self.avatar_view.setToolTip(f"{self.head.name}: {self.head.source}")

    def _avatar_ready(self, img, asked):
        self.avatar_view.show_image(img)
        if asked == asked:                      # NaN: the settled pose at full detail
            self.latencies["avatar"].append(now() - asked)

    def _help_html(self) -> str:
        rows = "".join(f"<tr><td><b>{html.escape(k)}</b></td><td>{html.escape(d)}</td></tr>"
                       for k, d in help_rows(self.bindings, len(self.channel_ids)))
        where = html.escape(str(self.keys_path)) if self.keys_path else "keys.toml"
        return ("<h3>Keys</h3><p>Change them in <code>" + where + "</code> "
                "(<code>[keys]</code>, then for example <code>undo = \"Ctrl+Z\"</code>).</p>"
                f"<table cellpadding='3'>{rows}</table>"
                "<p>Mouse: click the timeline to seek, drag the yellow playhead to scrub, "
                "wheel to zoom; click keys to select (Shift adds) and drag them; the wheel "
                "over a slider changes its channel.</p>")
