"""What each named action does (keys, buttons and the MIDI surface's
transport all name one): one small method per action, looked up by name.

An action changes the core model (transport, keying, editor) or a view's
visibility; the window redraws afterwards.
"""

from __future__ import annotations

from exertion.annotator.workers import now

KEY_STEP = 0.05          # Up/Down and Q/A ... change a channel by this
FINE_STEP = 0.01         # with Shift


class Actions:
    def __init__(self, window):
        self.w = window
        self.loop_in = 0.0
        self.loop_out: float | None = None
        self.table = {
            "play_pause": lambda: self.tr.toggle(),
            "shuttle_back": lambda: self.tr.step_frames(-1) if self.w.k_held
            else self.tr.press_j(),
            "shuttle_forward": lambda: self.tr.step_frames(1) if self.w.k_held
            else self.tr.press_l(),
            "pause": lambda: self.tr.press_k(),
            "frame_back": lambda: self.tr.step_frames(-1),
            "frame_forward": lambda: self.tr.step_frames(1),
            "second_back": lambda: self.tr.step_seconds(-1),
            "second_forward": lambda: self.tr.step_seconds(1),
            "jump_back": lambda: self.tr.step_frames(-self.w.jump_box.value()),
            "jump_forward": lambda: self.tr.step_frames(self.w.jump_box.value()),
            "home": self.home, "end": self.end,
            "prev_key": lambda: self.jump_key(-1, False),
            "next_key": lambda: self.jump_key(+1, False),
            "prev_key_any": lambda: self.jump_key(-1, True),
            "next_key_any": lambda: self.jump_key(+1, True),
            "loop_in": self.set_loop_in, "loop_out": self.set_loop_out,
            "loop_clear": lambda: self.tr.set_loop(None),
            "next_channel": lambda: self.k.next_channel(),
            "active_up": lambda: self.step_active(KEY_STEP),
            "active_down": lambda: self.step_active(-KEY_STEP),
            "active_up_fine": lambda: self.step_active(FINE_STEP),
            "active_down_fine": lambda: self.step_active(-FINE_STEP),
            "delete_key": self.delete_key,
            "delete_key_all": lambda: self.w.store.editor.delete_keys(self.tr.time,
                                                                      self.tr.time),
            "undo": lambda: self.undo(False),
            "redo": lambda: self.undo(True),
            "save": self.save,
            "quit": lambda: self.w.close(),
            "open_session": self.open_session,
            "export_table": self.export_table,
            "zoom_in": lambda: self.zoom(0.5),
            "zoom_out": lambda: self.zoom(2.0),
            "zoom_all": lambda: self.zoom(None),
            "devices_status": self.devices_status,
            "midi_learn": lambda: self.say(self.w.device_input.start_learn(), 0),
            "cancel": self.cancel,
            "about": self.about,
            "pass_mode": self.toggle_pass_mode,
            "toggle_ghost": self.toggle_ghost,
            "toggle_proposals": self.toggle_proposals,
            "accept_proposal": lambda: self.accept([self.k.active_channel]),
            "accept_proposals_all": lambda: self.accept(list(self.w.channel_ids)),
            "help": lambda: self.w.help.setVisible(not self.w.help.isVisible()),
        }

    @property
    def tr(self):
        return self.w.transport

    @property
    def k(self):
        return self.w.keying

    def run(self, action: str) -> bool:
        """Do a named action; False if the name means nothing here."""
        fn = self.table.get(action)
        if fn is not None:
            fn()
            return True
        if action.startswith("channel_") and action[8:].isdigit():
            i = int(action[8:]) - 1
            if i < len(self.w.channel_ids):
                self.k.select(i)
            return True
        if action.startswith("ch") and len(action) > 2 and action[2].isdigit():
            i = int(action[2]) - 1           # ch1_up, ch3_down ...
            if i < len(self.w.channel_ids):
                ch = self.w.channel_ids[i]
                self.w.change(ch, self.k.value(ch) + (KEY_STEP if action.endswith("up")
                                                      else -KEY_STEP), now())
            return True
        return False

    # -- the actions with more than one step ---------------------------------------
    def home(self):
        self.tr.pause()
        self.tr.home()

    def end(self):
        self.tr.pause()
        self.tr.end()

    def set_loop_in(self):
        self.loop_in = self.tr.time
        self.tr.set_loop(self.loop_in, self.loop_out if self.loop_out is not None
                         else self.tr.last_time)

    def set_loop_out(self):
        self.loop_out = self.tr.time
        self.tr.set_loop(self.loop_in, self.loop_out)

    def step_active(self, step: float):
        ch = self.k.active_channel
        self.w.change(ch, self.k.value(ch) + step, now())

    def delete_key(self):
        ed, tl = self.w.store.editor, self.w.timeline
        if tl.selection:
            for c, t in sorted(tl.selection):
                ed.delete_key_at(c, t, gesture="delete-selection")
            ed.end_gesture("delete-selection")
            tl.clear_selection()
        else:
            ed.delete_key_at(self.k.active_channel, self.tr.time)

    def jump_key(self, direction: int, any_channel: bool):
        """To the previous or next key of the active channel (or of any); in
        blind mode, to the previous or next pose."""
        t = self.tr.time
        chans = self.w.channel_ids if any_channel else [self.k.active_channel]
        tracks = self.w.store.annotation.tracks
        cands = [tracks[c].neighbour_key(t, direction) for c in chans]
        cands = [c for c in cands if c is not None]
        if self.w.poses:
            cands = [p for p in self.w.poses if (p - t) * direction > 1e-6] or cands
        if cands:
            self.tr.pause()
            self.tr.seek(min(cands) if direction > 0 else max(cands))

    def toggle_pass_mode(self):
        self.k.pass_mode = not self.k.pass_mode

    def say(self, text: str, ms: int = 4000):
        self.w.say(text, ms)

    def undo(self, redo: bool):
        """Undo (or redo) the newest step, keys or sync, and say which."""
        self.k.release_all()
        label = self.w.history.redo() if redo else self.w.history.undo()
        if label is None:
            self.say(f"nothing to {'redo' if redo else 'undo'}")
            return
        self.say(f"{'redone' if redo else 'undone'}: {label}")

    def save(self):
        self.w.store.save()
        self.say(self.w.store.save_error or f"saved {self.w.store.path}")

    def open_session(self):
        from PySide6.QtWidgets import QFileDialog

        folder = QFileDialog.getExistingDirectory(self.w, "Open a session folder",
                                                  str(self.w.session.folder.parent))
        if folder:
            self.w.open_session.emit(folder)

    def export_table(self):
        """This annotator's keys of this session as a training table (unsaved
        journal edits included), to a file the user names."""
        from PySide6.QtWidgets import QFileDialog

        from exertion.errors import ExertionError
        from exertion.io.guard import check_output
        from exertion.io.tables import write_table
        from exertion.trainer.export import export_tables, plan_export

        name = f"{self.w.session.folder.name}-{self.w.store.annotator}.csv"
        path, _ = QFileDialog.getSaveFileName(
            self.w, "Export a training table", str(self.w.session.folder.parent / name),
            "CSV (*.csv);;Parquet (*.parquet);;ARFF (*.arff)")
        if not path:
            return
        try:
            check_output(path, sessions=[self.w.session])
            self.w.store.save()
            plan = plan_export([str(self.w.session.folder)], self.w.store.annotator)
            table, _ = export_tables(plan)
            write_table(table, path)
        except ExertionError as e:
            self.w.show_banner(f"export: {e}")
            return
        self.say(f"{path}: {table.rows} rows", 6000)

    def zoom(self, factor: float | None):
        vb = self.w.timeline.getPlotItem().getViewBox()
        if factor is None:
            vb.setXRange(0, self.w.transport.duration, padding=0)
            return
        x0, x1 = vb.viewRange()[0]
        half = max((x1 - x0) * factor / 2, 0.5)
        t = self.tr.time
        vb.setXRange(max(0.0, t - half), t + half, padding=0)

    def cancel(self):
        said = self.w.device_input.cancel_learn()
        if said:
            self.say(said)

    def devices_status(self):
        from PySide6.QtWidgets import QMessageBox

        QMessageBox.information(self.w, "exertion: devices", self.w.status_devices.text())

    def about(self):
        from PySide6.QtWidgets import QMessageBox

        from exertion.annotator.menus import ABOUT

        QMessageBox.about(self.w, "About exertion", ABOUT)

    def accept(self, channels):
        self.w.statusBar().showMessage(self.w.accept_proposals(channels), 6000)

    def toggle_proposals(self):
        tl = self.w.timeline
        if tl.has_proposals:
            tl.show_proposals(not tl.proposals_visible)
        else:
            self.w.show_banner("no proposals to show: exertion assist SESSION makes them")

    def toggle_ghost(self):
        tl = self.w.timeline
        if tl.has_ghost:
            tl.show_ghost(not tl.ghost_visible)
        else:
            self.w.show_banner("no model prediction to show: open the session with "
                               "exertion annotate --model DIR (or --model default)")
