"""The actions only a window has (dialogs, zoom, views shown or hidden),
added to the Qt-free ``exertion.controller.Controller`` that does the rest.
"""

from __future__ import annotations

from pathlib import Path


class ViewActions:
    def __init__(self, window):
        self.w = window
        c = window.controller
        for name, fn in {
            "delete_key": self.delete_key,
            "save": self.save,
            "quit": lambda: self.w.close(),
            "open_session": self.open_session,
            "choose_avatar": self.choose_avatar,
            "builtin_avatar": self.builtin_avatar,
            "switch_camera": lambda: self.w.switch_camera(),
            "export_table": self.export_table,
            "zoom_in": lambda: self.zoom(0.5),
            "zoom_out": lambda: self.zoom(2.0),
            "zoom_all": lambda: self.zoom(None),
            "devices_status": self.devices_status,
            "midi_learn": lambda: self.say(self.w.device_input.start_learn(), 0),
            "cancel": self.cancel,
            "about": self.about,
            "toggle_ghost": self.toggle_ghost,
            "toggle_proposals": self.toggle_proposals,
            "accept_proposal": lambda: self.accept([c.keying.active_channel]),
            "accept_proposal_unsure": lambda: self.accept([c.keying.active_channel], True),
            "accept_proposals_all": lambda: self.accept(list(c.channel_ids)),
            "accept_proposals_all_unsure": lambda: self.accept(list(c.channel_ids), True),
            "refit_proposals": self.refit,
            "help": lambda: self.w.help.setVisible(not self.w.help.isVisible()),
        }.items():
            c.add(name, fn)

    @property
    def tr(self):
        return self.w.transport

    def say(self, text: str, ms: int = 4000):
        self.w.say(text, ms)

    def delete_key(self):
        """The keys selected on the timeline, else the key at the playhead."""
        tl = self.w.timeline
        self.w.controller.delete_key(set(tl.selection))
        tl.clear_selection()

    def save(self):
        self.w.store.save()
        self.w.save_proposals()
        self.say(self.w.store.save_error or f"saved {self.w.store.path}")

    def open_session(self):
        from PySide6.QtWidgets import QFileDialog

        folder = QFileDialog.getExistingDirectory(self.w, "Open a session folder",
                                                  str(self.w.session.folder.parent))
        if folder:
            self.w.open_session.emit(folder)

    def choose_avatar(self, path: str | None = None):
        """File > Avatar...: another head for this session, remembered in
        its session.toml; a file that cannot be read changes nothing."""
        from PySide6.QtCore import Qt
        from PySide6.QtWidgets import QApplication, QFileDialog

        from exertion.annotator.avatar import remember_avatar
        from exertion.errors import InputError
        from exertion.viewer.load import open_head

        if path is None:
            start = self.w.session.avatar_head or self.w.session.folder
            path, _ = QFileDialog.getOpenFileName(
                self.w, "Choose the avatar", str(Path(start).parent if Path(start).is_file()
                                                  else start),
                "Avatars (*.glb *.gltf *.vrm);;All files (*)")
            if not path:
                return
        QApplication.setOverrideCursor(Qt.CursorShape.WaitCursor)
        try:
            head = open_head(path)
        except InputError as e:
            self.w.show_banner(f"avatar not changed: {e}")
            return
        finally:
            QApplication.restoreOverrideCursor()
        self.w.set_head(head)
        problem = remember_avatar(self.w.session, path)
        if problem:
            self.w.show_banner(problem)
        else:
            self.say(f"avatar: {head.name} ({head.vertex_count} vertices), remembered for "
                     "this session")

    def builtin_avatar(self):
        """File > Built-in head: back to exertion's own head, remembered."""
        from exertion.annotator.avatar import forget_avatar
        from exertion.viewer.load import default_head

        self.w.set_head(default_head())
        problem = forget_avatar(self.w.session)
        if problem:
            self.w.show_banner(problem)
        else:
            self.say("avatar: the built-in head, remembered for this session")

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
            self.w.timeline.reset_view()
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
        """Devices > Status: each device's state, and what to do about one
        that is not working."""
        from PySide6.QtWidgets import QMessageBox

        from exertion.devices.howto import howto

        d = self.w.device_input.devices
        text = (howto(d.midi.status.text, d.mouse.status.text) if d is not None
                else "devices are off in this window (tests, --no-devices)")
        self.w.last_devices_text = text          # what a test or screenshot reads
        QMessageBox.information(self.w, "exertion: devices", text)

    def about(self):
        from PySide6.QtWidgets import QMessageBox

        from exertion.annotator.menus import ABOUT

        QMessageBox.about(self.w, "About exertion", ABOUT)

    def accept(self, channels, unsure=False):
        self.w.statusBar().showMessage(self.w.accept_proposals(channels, unsure), 6000)

    def refit(self):
        self.w.refit_proposals()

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
