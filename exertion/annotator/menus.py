"""The window's menu bar: every action is there to find, with its key.

Menu entries run the same named actions as the keys (``Actions``), and each
entry shows the key bound now (from the user's bindings, so a remapped key
and its menu entry never disagree). Commands whose key has Ctrl, Alt or an F
key (save, quit, undo, zoom...) are also the entry's Qt shortcut: they work
from a field too, where plain keys are the field's (``keyboard.py``).
Undo and Redo name the step they would take back.
"""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence

from exertion._version import __version__
from exertion.annotator.settings import recent_sessions

# menu -> entries: (action name or None for a separator, text)
MENUS: dict[str, list[tuple[str | None, str]]] = {
    "&File": [("open_session", "Open session…"), ("open_recent", "Open recent"),
              ("choose_avatar", "Avatar from a file…"), ("builtin_avatar", "Built-in head"),
              (None, ""),
              ("save", "Save"), ("export_table", "Export table…"), (None, ""),
              ("quit", "Quit")],
    "&Edit": [("undo", "Undo"), ("redo", "Redo"), (None, ""),
              ("accept_proposal", "Accept the active channel's proposals"),
              ("accept_proposal_unsure", "… where they are unsure too"),
              ("accept_proposals_all", "Accept every channel's proposals"),
              ("accept_proposals_all_unsure", "… where they are unsure too"),
              ("refit_proposals", "Refit proposals to my keys"), (None, ""),
              ("delete_key", "Delete key"), ("pass_mode", "Guided pass mode")],
    "&View": [("switch_camera", "Next camera"), (None, ""),
              ("zoom_in", "Zoom in"), ("zoom_out", "Zoom out"), ("zoom_all", "Whole video"),
              (None, ""), ("toggle_ghost", "Model prediction (dashed)"),
              ("toggle_proposals", "Proposals (dash-dotted)")],
    "&Devices": [("devices_status", "Status"), ("midi_learn", "MIDI learn…")],
    "&Help": [("help", "Keys"), ("about", "About exertion")],
}


def key_for(bindings: dict[str, str], action: str) -> str:
    keys = sorted(k for k, a in bindings.items() if a == action)
    return keys[0] if keys else ""


def build_menus(window) -> dict[str, QAction]:
    """The menu bar of ``window`` (an AnnotatorWindow); returns the QActions by name."""
    bar = window.menuBar()
    out: dict[str, QAction] = {}
    for title, entries in MENUS.items():
        menu = bar.addMenu(title)
        for name, text in entries:
            if name is None:
                menu.addSeparator()
                continue
            if name == "open_recent":
                out[name] = menu.addMenu(text).menuAction()
                continue
            act = QAction(text, window)
            act.triggered.connect(lambda _=False, n=name: window.act(n))
            menu.addAction(act)
            out[name] = act
        if title == "&Edit":
            menu.aboutToShow.connect(lambda: name_undo_steps(window, out))
        if title == "&File":
            menu.aboutToShow.connect(lambda: fill_recent(window, out["open_recent"].menu()))
    label_keys(window.bindings, out)
    return out


def is_command_key(key: str) -> bool:
    """A key with Ctrl, Alt or Meta, or an F key: never typed into a field,
    so it may act from anywhere in the window."""
    parts = key.split("+") if key != "+" else ["+"]
    mods = {p.lower() for p in parts[:-1]}
    last = parts[-1]
    return bool(mods & {"ctrl", "alt", "meta"}) or (
        last[:1] == "F" and last[1:].isdigit())


def label_keys(bindings: dict[str, str], actions: dict[str, QAction]) -> None:
    """Each entry's text with the key bound to it now (after a tab, as menus
    show keys); command keys are its shortcuts too."""
    for name, act in actions.items():
        base = act.text().split("\t")[0]
        key = key_for(bindings, name)
        act.setText(f"{base}\t{key}" if key else base)
        if name == "open_recent":
            continue
        keys = {QKeySequence(k).toString(): k for k, a in sorted(bindings.items())
                if a == name and is_command_key(k)}       # "Del" and "Delete" are one key
        act.setShortcuts([QKeySequence(k) for k in keys])
        act.setShortcutContext(Qt.ShortcutContext.WindowShortcut)


def name_undo_steps(window, actions: dict[str, QAction]) -> None:
    h = window.history
    undo, redo = actions["undo"], actions["redo"]
    u, r = h.undo_label(), h.redo_label()
    undo.setEnabled(u is not None)
    redo.setEnabled(r is not None)
    u, r = u or "", r or ""
    undo.setText(f"Undo {u}".strip() + f"\t{key_for(window.bindings, 'undo')}")
    redo.setText(f"Redo {r}".strip() + f"\t{key_for(window.bindings, 'redo')}")


def fill_recent(window, menu) -> None:
    menu.clear()
    recent = [p for p in recent_sessions() if p != str(window.session.folder.resolve())]
    if not recent:
        menu.addAction("(none yet)").setEnabled(False)
    for path in recent:
        act = menu.addAction(path)
        act.triggered.connect(lambda _=False, p=path: window.open_session.emit(p))


ABOUT = (f"<h3>exertion {__version__}</h3><p>Key, export and learn the facial expression of "
         "physical effort.</p><p>Keys are journaled edit by edit and autosaved; F1 lists "
         "every key.</p>")
