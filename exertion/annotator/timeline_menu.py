"""The timeline's right-click menu: what can be done with the keys there.

Delete the key under the pointer (or the selected keys), change the
channel's interpolation, seek or set the loop at the time clicked, see the
whole video. Each entry runs through the window's named actions or the
Editor, so it is one undo step like its key.
"""

from __future__ import annotations

from PySide6.QtWidgets import QMenu

from exertion.interpolation import Interpolation
from exertion.transport import format_time

INTERPOLATIONS = {Interpolation.LINEAR: "Linear", Interpolation.MONOTONE: "Smooth (monotone)",
                  Interpolation.STEP: "Hold (step)"}


def build_menu(window, t: float, under: list[tuple[str, float]]) -> QMenu:
    """The menu for a right click at time ``t`` with ``under`` the keys
    under the pointer, nearest first."""
    tl, ed, fps = window.timeline, window.store.editor, window.video.fps
    labels = {c.id: c.label for c in window.session.channels}
    menu = QMenu(window)
    if under:
        cid, kt = under[0]
        menu.addAction(f"Delete the {labels[cid]} key at {format_time(kt, fps)}",
                       lambda: ed.delete_key_at(cid, kt))
        channel = cid
    else:
        channel = window.keying.active_channel
    if tl.selection and (not under or under[0] in tl.selection):
        n = len(tl.selection)
        menu.addAction(f"Delete the {n} selected key{'s' if n != 1 else ''}",
                       lambda: window.act("delete_key"))
    if menu.actions():
        menu.addSeparator()
    sub = menu.addMenu(f"Interpolation of {labels[channel]}")
    current = window.store.annotation.track(channel).interpolation
    for mode, text in INTERPOLATIONS.items():
        a = sub.addAction(text, lambda m=mode: ed.set_interpolation(channel, m))
        a.setCheckable(True)
        a.setChecked(mode == current)
    menu.addSeparator()
    menu.addAction(f"Go to {format_time(t, fps)}", lambda: window.seek(t))
    menu.addAction("Loop from here", lambda: _loop(window, t, "loop_in"))
    menu.addAction("Loop to here", lambda: _loop(window, t, "loop_out"))
    if window.transport.loop:
        menu.addAction("No loop", lambda: window.act("loop_clear"))
    menu.addSeparator()
    menu.addAction("Whole video", lambda: window.act("zoom_all"))
    return menu


def _loop(window, t: float, action: str) -> None:
    window.seek(t)
    window.act(action)


def show_menu(window, where, t: float, under) -> None:
    menu = build_menu(window, t, under)
    window.last_menu = menu            # tests and the screenshot read it
    menu.popup(where)
