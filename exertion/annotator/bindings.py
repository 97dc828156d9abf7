"""Key bindings: actions to keys, the user's to change.

Defaults need no numpad. A user file (TOML, ``[keys]`` action = "key",
in the config folder; ``exertion annotate --help`` names it) overrides
any of them. Keys are Qt key-sequence strings ("Shift+Left", "Ctrl+Z").
"""

from __future__ import annotations

from pathlib import Path

from exertion.errors import InputError
from exertion.tomlfile import read_toml

# action: (default keys, description); several keys may share an action
DEFAULTS: dict[str, tuple[tuple[str, ...], str]] = {
    "play_pause": (("Space",), "play / pause"),
    "shuttle_back": (("J",), "play backward; again: faster (K held: one frame back)"),
    "pause": (("K",), "pause"),
    "shuttle_forward": (("L",), "play forward; again: faster (K held: one frame on)"),
    "frame_back": (("Left",), "one frame back"),
    "frame_forward": (("Right",), "one frame on"),
    "second_back": (("Shift+Left",), "one second back"),
    "second_forward": (("Shift+Right",), "one second on"),
    "jump_back": (("[",), "N frames back"),
    "jump_forward": (("]",), "N frames on"),
    "home": (("Home",), "to the start"),
    "end": (("End",), "to the end"),
    "prev_key": ((",",), "previous key (active channel)"),
    "next_key": ((".",), "next key (active channel)"),
    "prev_key_any": (("<", "Shift+,"), "previous key (any channel)"),
    "next_key_any": ((">", "Shift+."), "next key (any channel)"),
    "loop_in": (("I",), "loop from here"),
    "loop_out": (("O",), "loop to here"),
    "loop_clear": (("U",), "no loop"),
    "channel_1": (("1",), "make channel 1 active"),
    "channel_2": (("2",), "make channel 2 active"),
    "channel_3": (("3",), "make channel 3 active"),
    "channel_4": (("4",), "make channel 4 active"),
    "channel_5": (("5",), "make channel 5 active"),
    "next_channel": (("Tab",), "next channel"),
    "active_up": (("Up",), "active channel +0.05"),
    "active_down": (("Down",), "active channel -0.05"),
    "active_up_fine": (("Shift+Up",), "active channel +0.01"),
    "active_down_fine": (("Shift+Down",), "active channel -0.01"),
    "ch1_up": (("Q",), "channel 1 +0.05"), "ch1_down": (("A",), "channel 1 -0.05"),
    "ch2_up": (("W",), "channel 2 +0.05"), "ch2_down": (("S",), "channel 2 -0.05"),
    "ch3_up": (("E",), "channel 3 +0.05"), "ch3_down": (("D",), "channel 3 -0.05"),
    "ch4_up": (("R",), "channel 4 +0.05"), "ch4_down": (("F",), "channel 4 -0.05"),
    "delete_key": (("Delete", "Backspace"), "delete the selected keys, or the active "
                   "channel's key here"),
    "delete_key_all": (("Shift+Delete",), "delete every channel's key here"),
    "undo": (("Ctrl+Z",), "undo"),
    "redo": (("Ctrl+Shift+Z", "Ctrl+Y"), "redo"),
    "save": (("Ctrl+S",), "save now"),
    "quit": (("Ctrl+Q",), "quit (everything is saved)"),
    "open_session": (("Ctrl+O",), "open another session"),
    "export_table": (("Ctrl+E",), "export this keying as a training table"),
    "choose_avatar": ((), "choose the avatar (a glTF, GLB or VRM head) for this session"),
    "builtin_avatar": ((), "back to the built-in head for this session"),
    "switch_camera": (("V",), "show the session's next camera (all seek together)"),
    "zoom_in": (("Ctrl+=",), "zoom the timeline in (around the playhead)"),
    "zoom_out": (("Ctrl+-",), "zoom the timeline out"),
    "zoom_all": (("Ctrl+0",), "the whole video on the timeline"),
    "pass_mode": (("Ctrl+P",), "guided pass mode on / off"),
    "toggle_ghost": (("G",), "show / hide the model's prediction (dashed)"),
    "toggle_proposals": (("P",), "show / hide the proposals of exertion assist (dash-dotted)"),
    "accept_proposal": (("T",), "accept the active channel's proposals over the loop (or "
                        "all), but where they are unsure"),
    "accept_proposal_unsure": (("Shift+T",), "accept the active channel's proposals, where "
                               "they are unsure too"),
    "accept_proposals_all": (("Ctrl+T",), "accept every channel's proposals over the loop "
                             "(or all), but where they are unsure"),
    "accept_proposals_all_unsure": (("Ctrl+Shift+T",), "accept every channel's proposals, "
                                    "where they are unsure too"),
    "refit_proposals": (("Ctrl+R",), "refit the proposals to your keys so far (exertion "
                        "assist --calibrate)"),
    "help": (("F1", "?"), "this help"),
    "devices_status": ((), "the MIDI surface and 3D mouse: what is found"),
    "midi_learn": ((), "MIDI learn: move each channel's fader in turn"),
    "cancel": (("Escape",), "cancel MIDI learn"),
    "about": ((), "about exertion"),
}


def canonical(key: str) -> str | None:
    """Qt's own spelling of a key ("Delete" -> "Del"), or None for a name Qt
    does not know ("Ctrl+Bogus")."""
    from PySide6.QtGui import QKeySequence

    seq = QKeySequence(key)
    text = seq.toString()
    return normalise(text) if text and seq.count() == 1 else None


def load_bindings(path: Path | None) -> dict[str, str]:
    """key string -> action, defaults overridden by the user's file.

    Every problem of the file is named: an unknown action, a key name Qt
    does not know, and a key that two actions would share."""
    actions = {a: list(keys) for a, (keys, _) in DEFAULTS.items()}
    problems = []
    user: set[str] = set()
    if path is not None and path.is_file():
        data = read_toml(path)
        table_ = data.get("keys") or {}
        if not isinstance(table_, dict):
            raise InputError(f"{path}: keys: expected a table of action = \"key\"")
        for action, keys in table_.items():
            if action not in DEFAULTS:
                problems.append(f"{path}: keys.{action}: unknown action (known: "
                                f"{', '.join(DEFAULTS)})")
                continue
            if isinstance(keys, str):
                keys = [keys]
            if not isinstance(keys, list) or not all(isinstance(k, str) for k in keys):
                problems.append(f"{path}: keys.{action}: expected a key or a list of keys")
                continue
            bad = [k for k in keys if canonical(k) is None]
            if bad:
                problems.append(f"{path}: keys.{action}: {', '.join(map(repr, bad))} "
                                "is not a key name (examples: \"Ctrl+Z\", \"Shift+Left\", "
                                "\"F2\", \"W\")")
                continue
            actions[action] = keys
            user.add(action)
    table: dict[str, str] = {}
    for action, keys in actions.items():
        for k in keys:
            for name in {normalise(k), canonical(k) or normalise(k)}:
                other = table.get(name)
                if other is not None and other != action and (action in user or other in user):
                    mine, theirs = (action, other) if action in user else (other, action)
                    problems.append(f"{path}: keys.{mine}: {k} is already the key of {theirs} "
                                    f"({DEFAULTS[theirs][1]}); give {theirs} another key in "
                                    "the same file, or choose another")
                table[name] = action
    if problems:
        raise InputError("\n".join(dict.fromkeys(problems)))
    return table


def normalise(key: str) -> str:
    parts = key.replace(" ", "").split("+") if key != "+" else ["+"]
    mods = sorted(p.capitalize() for p in parts[:-1])
    last = parts[-1]
    last = last.capitalize() if len(last) > 1 else last.upper()
    return "+".join(mods + [last])


def help_rows(table: dict[str, str], channels: int | None = None) -> list[tuple[str, str]]:
    """(keys, what they do) for the help, each key once in Qt's spelling
    ("Delete" and "Del" are one key); with ``channels``, only the channel
    actions a session of that many channels has."""
    by_action: dict[str, dict[str, None]] = {}
    for key, action in table.items():
        by_action.setdefault(action, {})[canonical(key) or key] = None
    rows = []
    for a, (_, desc) in DEFAULTS.items():
        if a not in by_action:
            continue
        n = _channel_number(a)
        if channels is not None and n is not None and n > channels:
            continue
        rows.append((", ".join(sorted(by_action[a])), desc))
    return rows


def _channel_number(action: str) -> int | None:
    """1 for channel_1 and ch1_up; None for other actions."""
    if action.startswith("channel_") and action[8:].isdigit():
        return int(action[8:])
    if action.startswith("ch") and action[2:3].isdigit():
        return int(action[2])
    return None
