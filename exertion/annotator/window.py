"""The annotator's main window: participant video next to the avatar, the
timeline, the channel sliders and the transport, wired to the Qt-free core.

Data flows one way: input (sliders, keys, devices) -> Keying/Editor ->
views redraw from the model on the next tick.
"""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QEvent, QObject, Qt, QTimer, Signal
from PySide6.QtGui import QKeySequence
from PySide6.QtWidgets import (QDoubleSpinBox, QFrame, QHBoxLayout, QLabel, QMainWindow,
                               QPushButton, QSpinBox, QSplitter, QTextBrowser, QVBoxLayout,
                               QWidget)

from exertion.annotator.bindings import help_rows, normalise
from exertion.annotator.controls import ChannelPanel
from exertion.annotator.images import ImageView
from exertion.annotator.syncpanel import SyncPanel
from exertion.annotator.timeline import Timeline
from exertion.annotator.workers import AvatarWorker, FrameWorker, now
from exertion.keying import Keying
from exertion.transport import Transport, format_time


class _Keys(QObject):
    """Application-wide key handling, so that keys work whatever has focus."""

    def __init__(self, window):
        super().__init__(window)
        self.window = window

    def eventFilter(self, obj, ev):
        if ev.type() == QEvent.Type.KeyPress and self.window.isActiveWindow():
            return self.window.handle_key(ev, True)
        if ev.type() == QEvent.Type.KeyRelease and self.window.isActiveWindow():
            return self.window.handle_key(ev, False)
        return False


class AnnotatorWindow(QMainWindow):
    # a device thread says "events are waiting": queued to the UI thread, so
    # a fader move is applied at once rather than at the next timer tick
    device_event = Signal()

    def __init__(self, session, store, video, head, bindings: dict[str, str],
                 hr_log=None, jump_frames: int = 10, reaction_delay_ms: int = 0,
                 avatar_size: int = 512, poses: list[float] | None = None, devices=None):
        super().__init__()
        self.devices = devices
        self.session = session
        self.store = store
        self.video = video
        self.bindings = bindings
        self.jump_frames = jump_frames
        self.channel_ids = [c.id for c in session.channels]
        self.transport = Transport(fps=video.fps, duration=video.frame_count / video.fps)
        self.keying = Keying(store.editor, self.transport, self.channel_ids,
                             reaction_delay_s=reaction_delay_ms / 1000.0, only_at=poses)
        self.poses = poses
        self._k_held = False
        self._shown_frame = None
        self._asked_frame = None
        self._avatar_values = None
        self._tracks_dirty = True
        self._last_tracks_draw = 0.0
        self.latencies = {"avatar": [], "frame": []}
        self._pending_value_time = None

        self.video_view = ImageView("loading video…")
        self.avatar_view = ImageView("rendering avatar…")
        top = QSplitter(Qt.Orientation.Horizontal)
        top.addWidget(self.video_view)
        top.addWidget(self.avatar_view)
        top.setSizes([1, 1])
        self.timeline = Timeline(session.channels, self.transport.duration, video.fps)
        self.timeline.set_exercises(session.exercises)
        self.timeline.seek_requested.connect(self.seek)
        self.timeline.move_requested.connect(self._move_keys)
        self.panel = ChannelPanel(session.channels)
        for s in self.panel.sliders.values():
            s.moved.connect(self._slider_moved)
            s.released.connect(self.keying.release)
            s.picked.connect(self._pick)
        self.banner = QLabel("")
        self.banner.setWordWrap(True)
        self.banner.setStyleSheet("background: #3b3520; color: #f5e6a8; padding: 6px;")
        self.banner.hide()
        self.help = QTextBrowser()
        self.help.setHtml(self._help_html())
        self.help.setWindowTitle("exertion: keys")
        self.help.resize(520, 640)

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
        self.sync_panel.setVisible(hr_log is not None)
        bottom = QWidget()
        bl = QVBoxLayout(bottom)
        bl.setContentsMargins(0, 0, 0, 0)
        bl.addLayout(bar)
        bl.addWidget(self.sync_panel)
        bl.addWidget(self.panel)
        main = QSplitter(Qt.Orientation.Vertical)
        main.addWidget(top)
        main.addWidget(self.timeline)
        main.addWidget(bottom)
        main.setSizes([430, 220, 260])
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
        self.avatar = AvatarWorker(head, avatar_size, self.avatar_view.target_size)
        self.avatar.ready.connect(self._avatar_ready)
        self.avatar.failed.connect(lambda m: self.show_banner(f"avatar: {m}"))
        self.frames.start()
        self.avatar.start()
        store.editor.subscribe(self._edited)

        from exertion.devices.takeover import Takeover

        self._takeover = {c: Takeover() for c in self.channel_ids}
        self.device_positions: dict[str, float] = {}
        self._shuttling = False
        self._last_leds = 0.0
        self.device_latencies: list[float] = []
        if devices is not None:
            self.status_devices.setText(devices.status_text())
            self.device_timer = QTimer(self)
            self.device_timer.setInterval(20)
            self.device_timer.timeout.connect(self.drain_devices)
            self.device_timer.start()
            self.device_event.connect(self.drain_devices, Qt.ConnectionType.QueuedConnection)
            devices.notify = self.device_event.emit
        self._keys_filter = _Keys(self)
        self.timer = QTimer(self)
        self.timer.setInterval(15)
        self.timer.timeout.connect(self._tick)
        self.timer.start()
        self.resize(1280, 900)
        if self.poses:
            self.transport.seek(self.poses[0])
        self._refresh(force=True)

    def set_model(self, model, label: str = "model") -> str:
        """Show ``model``'s prediction for this session as dashed ghost curves;
        returns a status line (or raises InputError saying why it cannot)."""
        from exertion.trainer.ghost import session_ghost

        if self.hr_log is None:
            from exertion.errors import InputError

            raise InputError("no heart-rate log: the model's inputs come from it")
        g = session_ghost(self.session, self.store.annotation, self.hr_log, self.video.fps,
                          self.video.frame_count, model)
        self.timeline.set_ghost(g)
        self.timeline.show_ghost(True)
        return f"dashed curves: {label}'s prediction (G hides them)" + \
            (f"; {g.note}" if g.note else "")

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

    # -- lifecycle -----------------------------------------------------------------
    def showEvent(self, ev):
        super().showEvent(ev)
        from PySide6.QtWidgets import QApplication

        QApplication.instance().installEventFilter(self._keys_filter)

    def closeEvent(self, ev):
        self.shutdown()
        super().closeEvent(ev)

    def shutdown(self):
        if getattr(self, "_closed", False):
            return
        self._closed = True
        from PySide6.QtWidgets import QApplication

        self.timer.stop()
        QApplication.instance().removeEventFilter(self._keys_filter)
        for ch in list(self.keying._held):
            self.keying.release(ch)
        if self.devices is not None:
            self.device_timer.stop()
            self.devices.stop()
        self.frames.stop()
        self.avatar.stop()
        if self.sync_panel._save_timer.isActive():
            self.sync_panel._save_timer.stop()
            self.sync_panel.save()
        self.store.close()
        self.video.close()
        self.help.close()

    def show_banner(self, text: str):
        old = self.banner.text()
        self.banner.setText(text if not old else f"{old}\n{text}")
        self.banner.show()

    # -- input -----------------------------------------------------------------------
    def handle_key(self, ev, pressed: bool) -> bool:
        if ev.key() == Qt.Key.Key_K and not ev.modifiers():
            self._k_held = pressed
        if not pressed:
            return False
        focus = self.focusWidget()
        if isinstance(focus, (QSpinBox, QDoubleSpinBox)) and ev.key() not in (
                Qt.Key.Key_Space, Qt.Key.Key_Escape):
            return False
        name = normalise(QKeySequence(ev.keyCombination()).toString())
        action = self.bindings.get(name)
        if action is None and ev.text() and ev.text() in self.bindings:
            action = self.bindings[ev.text()]
        if action is None:
            return False
        self.act(action)
        return True

    def act(self, action: str):
        tr, k = self.transport, self.keying
        t = now()
        n = self.jump_box.value()
        if action == "play_pause":
            tr.toggle()
        elif action == "shuttle_back":
            tr.step_frames(-1) if self._k_held else tr.press_j()
        elif action == "shuttle_forward":
            tr.step_frames(1) if self._k_held else tr.press_l()
        elif action == "pause":
            tr.press_k()
        elif action == "frame_back":
            tr.step_frames(-1)
        elif action == "frame_forward":
            tr.step_frames(1)
        elif action == "second_back":
            tr.step_seconds(-1)
        elif action == "second_forward":
            tr.step_seconds(1)
        elif action == "jump_back":
            tr.step_frames(-n)
        elif action == "jump_forward":
            tr.step_frames(n)
        elif action == "home":
            tr.pause(); tr.home()
        elif action == "end":
            tr.pause(); tr.end()
        elif action in ("prev_key", "next_key", "prev_key_any", "next_key_any"):
            self._jump_key(+1 if action.startswith("next") else -1, action.endswith("any"))
        elif action == "loop_in":
            self._loop_in = tr.time
            tr.set_loop(self._loop_in, getattr(self, "_loop_out", tr.last_time))
        elif action == "loop_out":
            self._loop_out = tr.time
            tr.set_loop(getattr(self, "_loop_in", 0.0), self._loop_out)
        elif action == "loop_clear":
            tr.set_loop(None)
        elif action.startswith("channel_"):
            i = int(action.split("_")[1]) - 1
            if i < len(self.channel_ids):
                k.select(i)
        elif action == "next_channel":
            k.next_channel()
        elif action.startswith("active_"):
            step = {"active_up": 0.05, "active_down": -0.05, "active_up_fine": 0.01,
                    "active_down_fine": -0.01}[action]
            self._change(k.active_channel, k.value(k.active_channel) + step, t)
        elif action.startswith("ch") and action[2].isdigit():
            i = int(action[2]) - 1
            if i < len(self.channel_ids):
                ch = self.channel_ids[i]
                self._change(ch, k.value(ch) + (0.05 if action.endswith("up") else -0.05), t)
        elif action == "delete_key":
            if self.timeline.selection:
                for c, times in self._selection_by_channel().items():
                    for time_ in times:
                        self.store.editor.delete_key_at(c, time_, gesture="delete-selection")
                self.store.editor.end_gesture("delete-selection")
                self.timeline.clear_selection()
            else:
                self.store.editor.delete_key_at(k.active_channel, tr.time)
        elif action == "delete_key_all":
            self.store.editor.delete_keys(tr.time, tr.time)
        elif action == "undo":
            self.store.editor.undo()
        elif action == "redo":
            self.store.editor.redo()
        elif action == "save":
            self.store.save()
        elif action == "pass_mode":
            k.pass_mode = not k.pass_mode
        elif action == "toggle_ghost":
            if self.timeline._ghost is None:
                self.show_banner("no model prediction to show: open the session with "
                                 "exertion annotate --model DIR (or --model default)")
            else:
                self.timeline.show_ghost(not self.timeline.ghost_visible)
        elif action == "help":
            self.help.setVisible(not self.help.isVisible())
        self._refresh()

    def _selection_by_channel(self):
        out: dict[str, list[float]] = {}
        for c, t in self.timeline.selection:
            out.setdefault(c, []).append(t)
        return out

    def _jump_key(self, direction: int, any_channel: bool):
        t = self.transport.time
        chans = self.channel_ids if any_channel else [self.keying.active_channel]
        cands = [self.store.annotation.tracks[c].neighbour_key(t, direction) for c in chans]
        cands = [c for c in cands if c is not None]
        if self.poses:
            cands = [p for p in self.poses if (p - t) * direction > 1e-6] or cands
        if cands:
            self.transport.pause()
            self.transport.seek(min(cands) if direction > 0 else max(cands))

    def _pick(self, channel: str):
        if not self.keying.pass_mode:
            self.keying.select(channel)

    def _slider_moved(self, channel: str, value: float):
        self._change(channel, value, now())

    def _change(self, channel: str, value: float, t: float, refresh: bool = True) -> bool:
        ok = self.keying.change(channel, value, t)
        if not ok:
            why = (f"pass mode: only {self.keying.active_channel} takes input now"
                   if self.keying.pass_mode else "blind mode: keys only at the poses")
            self.statusBar().showMessage(why, 2000)
        elif self._pending_value_time is None:
            self._pending_value_time = t
        if refresh:
            self._refresh()
        return ok

    def apply_device_value(self, channel: str, value: float) -> bool:
        """Devices feed the same path as the sliders."""
        return self._change(channel, value, now())

    # -- devices -----------------------------------------------------------------------
    def drain_devices(self):
        from exertion.devices import events as ev

        got = self.devices.drain()
        if not got:
            self._device_upkeep()
            return
        tr, k = self.transport, self.keying
        for e in got:
            if isinstance(e, ev.Status):
                self.status_devices.setText(self.devices.status_text())
            elif isinstance(e, ev.ChannelValue):
                if e.index >= len(self.channel_ids):
                    continue
                ch = self.channel_ids[e.index]
                if self._takeover[ch].feed(e.value, k.value(ch)):
                    self.device_positions.pop(ch, None)
                    if self._change(ch, e.value, now(), refresh=False):
                        self.device_latencies.append(now() - e.time)
                else:
                    self.device_positions[ch] = e.value
            elif isinstance(e, ev.Transport):
                action = {"play": "play_pause", "stop": "pause", "rewind": "shuttle_back",
                          "fast_forward": "shuttle_forward", "previous": "prev_key",
                          "next": "next_key", "cycle": "loop_clear" if tr.loop else "loop_in",
                          "marker_set": "loop_out", "record": None}[e.action]
                if e.action == "record":
                    for c in self.channel_ids:
                        self._change(c, k.value(c), now())
                elif action:
                    self.act(action)
            elif isinstance(e, ev.Shuttle):
                if e.speed == 0:
                    if self._shuttling:
                        tr.pause()
                    self._shuttling = False
                else:
                    tr.play(e.speed)
                    self._shuttling = True
            elif isinstance(e, ev.Jog):
                tr.step_frames(e.frames)
            elif isinstance(e, ev.Button):
                ch = (self.channel_ids[e.index] if 0 <= e.index < len(self.channel_ids)
                      else k.active_channel)
                if e.name == "select" and not k.pass_mode:
                    k.select(ch)
                elif e.name == "key_here":
                    self._change(ch, k.value(ch), now())
                elif e.name == "delete_here":
                    self.store.editor.delete_key_at(ch, tr.time)
                elif e.name == "play_pause":
                    tr.toggle()
        self._device_upkeep()
        # views catch up on the next UI tick (15 ms): a burst of fader
        # messages is applied at once without redrawing after each

    def _device_upkeep(self):
        """Faders whose value moved under them (seek, undo) must pick it up again;
        the surface's LEDs follow play state and the pass's channel."""
        from exertion.devices.takeover import TOLERANCE

        k = self.keying
        for ch, to in self._takeover.items():
            if to.picked and to.position is not None and ch not in k._held \
                    and abs(k.value(ch) - to.position) > TOLERANCE:
                to.release()
                self.device_positions[ch] = to.position
        t = now()
        if t - self._last_leds > 0.1:
            self._last_leds = t
            self.devices.midi.show_state(self.transport.playing,
                                         k.active if k.pass_mode else None)

    def _move_keys(self, channel, times, dt, dv):
        try:
            self.store.editor.move_keys(channel, times, dt, dv)
        except ValueError as e:
            self.statusBar().showMessage(str(e), 3000)

    def seek(self, t: float):
        self.transport.pause()
        for ch in list(self.keying._held):  # a seek ends every gesture
            self.keying.release(ch)
        self.transport.seek(t)
        self._refresh()

    # -- model -> views ---------------------------------------------------------------
    def _edited(self, changes):
        self._tracks_dirty = True

    def _tick(self):
        t = now()
        self.transport.tick(t)
        self.keying.tick(t)
        self.store.maybe_autosave()
        self._refresh()

    def _refresh(self, force: bool = False):
        tr, k = self.transport, self.keying
        frame = tr.frame
        if frame != self._asked_frame or force:
            self._asked_frame = frame
            self.frames.request((frame, -1 if tr.playing and tr.speed < 0 else 1, now()))
        values = k.values()
        if values != self._avatar_values or force:
            self._avatar_values = values
            asked = self._pending_value_time or now()
            self._pending_value_time = None
            self.avatar.request((values, asked))
        self.timeline.set_playhead(tr.time)
        t = now()
        if self._tracks_dirty and t - self._last_tracks_draw > (0.25 if tr.playing else 0.08):
            self.timeline.set_tracks(self.store.annotation.tracks)
            self._tracks_dirty = False
            self._last_tracks_draw = t
        for i, cid in enumerate(self.channel_ids):
            s = self.panel.sliders[cid]
            s.show_state(values[cid], k.key_here(cid), i == k.active, k.accepts(cid),
                         k.progress(cid), getattr(self, "device_positions", {}).get(cid))
        self.time_label.setText(format_time(tr.time, tr.fps))
        speed = f"{tr.speed:+g}x" if tr.playing else "paused"
        loop = f"  loop {tr.loop[0]:.2f}-{tr.loop[1]:.2f} s" if tr.loop else ""
        self.speed_label.setText(speed + loop)
        mode = []
        if k.pass_mode:
            mode.append(f"PASS: {self.session.channels[k.active].label}")
        if self.poses:
            mode.append(f"BLIND: {len(self.poses)} poses")
        self.mode_label.setText("   ".join(mode))
        dirty = self.store.dirty
        self.status_save.setText(self.store.save_error or
                                 ("unsaved edits (safe in the journal)" if dirty else "saved"))
        name = self.session.title or self.session.folder.name
        self.setWindowTitle(f"{'* ' if dirty else ''}{name} — {self.store.annotator} — exertion")

    def _frame_ready(self, index, img, asked):
        self.video_view.show_image(img)
        self._shown_frame = index
        self.latencies["frame"].append(now() - asked)

    def _avatar_ready(self, img, asked):
        self.avatar_view.show_image(img)
        self.latencies["avatar"].append(now() - asked)

    def _help_html(self) -> str:
        rows = "".join(f"<tr><td><b>{k}</b></td><td>{d}</td></tr>"
                       for k, d in help_rows(self.bindings))
        return ("<h3>Keys</h3><p>Change them in the key file named by "
                "<code>exertion annotate --help</code>.</p>"
                f"<table cellpadding='3'>{rows}</table>"
                "<p>Mouse: click the timeline to seek, drag the yellow playhead to scrub, "
                "wheel to zoom; click keys to select (Shift adds) and drag them; the wheel "
                "over a slider changes its channel.</p>")
