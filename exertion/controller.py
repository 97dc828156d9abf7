"""The annotator's controller, Qt-free: what each named action does to the
core model (transport, keying, editor, undo), looked up by name.

Keys, buttons, menus and the MIDI surface's transport all name an action;
``run(name)`` does it. The window adds the actions that only a window has
(dialogs, zoom, views shown or hidden) with ``add``, and is told what to
say and when a change arrived through the ``on_*`` hooks. Device events
reach the same methods through ``devices.router.DeviceRouter``, so the
whole path from a fader to a key runs, and is tested, without Qt.
"""

from __future__ import annotations

import math

import time
from typing import Callable

KEY_STEP = 0.05          # Up/Down and Q/A ... change a channel by this
FINE_STEP = 0.01         # with Shift
FRAME = 1                # frame_back / frame_forward
SECOND = 1.0             # second_back / second_forward
JUMP_FRAMES = 10         # jump_back / jump_forward, until the user sets another


def _quiet(*_args) -> None:
    pass


class Controller:
    """Named actions and control changes on a session's core model.

    Parameters
    ----------
    transport, keying, editor
        The session's Transport, Keying and Editor.
    history
        A SessionUndo: undo and redo over keys and settings.
    channels
        The session's channels (ids and labels, in order).
    poses
        Blind mode's pose times, or None.
    clock
        The process clock (perf_counter) for changes made by actions.
    """

    def __init__(self, transport, keying, editor, history, channels, poses=None,
                 clock: Callable[[], float] = time.perf_counter):
        self.transport = transport
        self.keying = keying
        self.editor = editor
        self.history = history
        self.channel_ids = [c.id for c in channels]
        self.channel_labels = [c.label for c in channels]
        self.poses = poses
        self.clock = clock
        self.jump_frames = JUMP_FRAMES
        self.k_held = False                 # K held: J and L step single frames
        self.loop_in = 0.0
        self.loop_out: float | None = None
        self._at: float | None = None
        # hooks the window sets
        self.on_say: Callable[[str, int], None] = _quiet
        self.on_status: Callable[[str], None] = _quiet
        self.on_change: Callable[[float, bool], None] = _quiet   # (arrival, refresh)
        tr = transport
        self.table: dict[str, Callable[[], object]] = {
            "play_pause": tr.toggle,
            "pause": tr.press_k,
            "shuttle_back": lambda: tr.step_frames(-FRAME) if self.k_held else tr.press_j(),
            "shuttle_forward": lambda: tr.step_frames(FRAME) if self.k_held else tr.press_l(),
            "frame_back": lambda: tr.step_frames(-FRAME),
            "frame_forward": lambda: tr.step_frames(FRAME),
            "second_back": lambda: tr.step_seconds(-SECOND),
            "second_forward": lambda: tr.step_seconds(SECOND),
            "jump_back": lambda: tr.step_frames(-self.jump_frames),
            "jump_forward": lambda: tr.step_frames(self.jump_frames),
            "home": self.home, "end": self.end,
            "prev_key": lambda: self.jump_key(-1, False),
            "next_key": lambda: self.jump_key(+1, False),
            "prev_key_any": lambda: self.jump_key(-1, True),
            "next_key_any": lambda: self.jump_key(+1, True),
            "loop_in": self.set_loop_in, "loop_out": self.set_loop_out,
            "loop_clear": lambda: tr.set_loop(None),
            "next_channel": keying.next_channel,
            "active_up": lambda: self.step_active(KEY_STEP),
            "active_down": lambda: self.step_active(-KEY_STEP),
            "active_up_fine": lambda: self.step_active(FINE_STEP),
            "active_down_fine": lambda: self.step_active(-FINE_STEP),
            "delete_key": self.delete_key,
            "delete_key_all": lambda: editor.delete_keys(tr.time, tr.time),
            "undo": lambda: self.undo(False),
            "redo": lambda: self.undo(True),
            "pass_mode": self.toggle_pass_mode,
        }

    # -- the table -------------------------------------------------------------------
    def add(self, name: str, fn: Callable[[], object]) -> None:
        """An action only a view has (a dialog, a zoom, a view shown)."""
        self.table[name] = fn

    def run(self, action: str, at: float | None = None) -> bool:
        """Do a named action; False if the name means nothing here. ``at``:
        when its key press arrived (a change it makes is keyed then)."""
        self._at = at
        try:
            return self._run(action)
        finally:
            self._at = None

    def _now(self) -> float:
        return self._at if self._at is not None else self.clock()

    def _run(self, action: str) -> bool:
        fn = self.table.get(action)
        if fn is not None:
            fn()
            return True
        if action.startswith("channel_") and action[8:].isdigit():
            i = int(action[8:]) - 1
            if i < len(self.channel_ids):
                self.keying.select(i)
            return True
        if action.startswith("ch") and len(action) > 2 and action[2].isdigit():
            i = int(action[2]) - 1           # ch1_up, ch3_down ...
            if i < len(self.channel_ids):
                ch = self.channel_ids[i]
                step = KEY_STEP if action.endswith("up") else -KEY_STEP
                self.change(ch, self.keying.value(ch) + step, self._now())
            return True
        return False

    act = run          # the name device routers call

    # -- control changes -------------------------------------------------------------
    def change(self, channel: str, value: float, t: float, refresh: bool = True) -> bool:
        """A control (slider, key, fader) set a channel's value at ``t``, its
        arrival: a key through the keying, or the reason it cannot be said."""
        ok = self.keying.change(channel, value, t)
        if not ok:
            label = self.channel_labels[self.keying.active]
            self.on_say(f"pass mode: only {label} takes input now (Tab: the next channel, "
                        "Ctrl+P: every channel)" if self.keying.pass_mode
                        else "blind mode: keys only at the poses (, and . go to a pose)", 2000)
        self.on_change(t if ok else None, refresh)
        return ok

    def seek(self, t: float) -> None:
        self.transport.pause()
        self.keying.release_all()        # a seek ends every gesture
        self.transport.seek(t)

    def say(self, text: str, ms: int = 4000) -> None:
        self.on_say(text, ms)

    def device_status(self, text: str) -> None:
        self.on_status(text)

    # -- actions with more than one step ------------------------------------------------
    def home(self):
        self.transport.pause()
        self.transport.home()

    def end(self):
        self.transport.pause()
        self.transport.end()

    def set_loop_in(self):
        tr = self.transport
        self.loop_in = tr.time
        tr.set_loop(self.loop_in, self.loop_out if self.loop_out is not None else tr.last_time)
        if tr.loop is None:
            self.say("loop in on the loop's own end: a loop needs two different frames "
                     "(I here, O elsewhere); no loop now")

    def set_loop_out(self):
        self.loop_out = self.transport.time
        self.transport.set_loop(self.loop_in, self.loop_out)
        if self.transport.loop is None:
            self.say("loop out on the loop's own start: a loop needs two different frames "
                     "(I here, O elsewhere); no loop now")

    def step_active(self, step: float):
        ch = self.keying.active_channel
        self.change(ch, self.keying.value(ch) + step, self._now())

    def delete_key(self, selection=None):
        """The selected keys (one undo step), else the active channel's key
        at the playhead."""
        if selection:
            for c, t in sorted(selection):
                self.editor.delete_key_at(c, t, gesture="delete-selection")
            self.editor.end_gesture("delete-selection")
        else:
            self.editor.delete_key_at(self.keying.active_channel, self.transport.time)

    def jump_key(self, direction: int, any_channel: bool):
        """To the previous or next key of the active channel (or of any); in
        blind mode, to the previous or next pose."""
        t = self.transport.time
        chans = self.channel_ids if any_channel else [self.keying.active_channel]
        tracks = self.editor.annotation.tracks
        cands = [c for c in (tracks[ch].neighbour_key(t, direction) for ch in chans)
                 if c is not None]
        if self.poses:
            fps, here = self.transport.fps, self.transport.frame
            # by frame: a pose between two frames is keyed on the one before it
            cands = [p for p in self.poses
                     if (math.floor(p * fps + 1e-6) - here) * direction > 0] or cands
        if cands:
            self.transport.pause()
            self.keying.release_all()        # a seek ends every gesture
            self.transport.seek(min(cands) if direction > 0 else max(cands))

    def toggle_pass_mode(self):
        self.keying.pass_mode = not self.keying.pass_mode

    def undo(self, redo: bool):
        """Undo (or redo) the newest step, keys or a setting, and say which."""
        self.keying.release_all()
        label = self.history.redo() if redo else self.history.undo()
        if label is None:
            self.say(f"nothing to {'redo' if redo else 'undo'}")
        else:
            self.say(f"{'redone' if redo else 'undone'}: {label}")
