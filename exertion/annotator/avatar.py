"""Which avatar a session shows, and remembering it in session.toml.

The one asked for (``--head``, File > Avatar...), else the session's own
(``[avatar] head``), else the built-in head. A session's avatar that is
missing or unreadable never stops the session opening: the built-in head is
shown and a message says why.
"""

from __future__ import annotations

import os
from pathlib import Path

from exertion.errors import InputError
from exertion.io.session_file import update_session_file
from exertion.viewer.head import Head
from exertion.viewer.load import default_head, open_head


def session_head(session, fallback: Head | None = None) -> tuple[Head, str | None]:
    """(head to show, a message or None)."""
    if session.avatar_head is not None:
        try:
            return open_head(session.avatar_head, session.avatar_mapping), None
        except InputError as e:
            return (fallback or default_head(),
                    f"avatar not shown: {e} (session.toml [avatar]); showing the "
                    f"{'previous' if fallback else 'built-in'} head")
    return fallback or default_head(), None


def remember_avatar(session, path, mapping=None) -> str | None:
    """Write ``[avatar] head`` (relative to the folder when inside it);
    returns a message when session.toml cannot be written."""
    def shown(p):
        p = Path(p).resolve()
        folder = Path(session.folder).resolve()
        try:
            return p.relative_to(folder).as_posix()
        except ValueError:
            return str(p)

    values = {"head": shown(path), "mapping": shown(mapping) if mapping else None}
    try:
        update_session_file(session.folder, "avatar", values)
    except OSError as e:
        why = os.strerror(e.errno) if e.errno else str(e)
        return f"the avatar is not remembered: cannot write session.toml ({why})"
    session.avatar_head = Path(path)
    session.avatar_mapping = Path(mapping) if mapping else None
    return None


def unmapped_note(head: Head, channels) -> str | None:
    """One line for the window when the head drives nothing for a channel,
    or drives it by a guess (morph targets with no names, taken in order)."""
    labels = {c.id: c.label for c in channels}
    missing = [labels[c] for c in head.unmapped if c in labels]
    missing += [c.label for c in channels if c.id not in head.mapping and
                c.label not in missing]
    guessed = [labels[c] for c, why in getattr(head, "mapping_notes", {}).items()
               if c in labels and "guessed" in why and labels[c] not in missing]
    lines = []
    if missing:
        lines.append(f"This avatar cannot show {', '.join(missing)} (keys are still recorded; "
                     "exertion head FILE --mapping-report says why).")
    if guessed:
        lines.append(f"This avatar's morph targets have no names: {', '.join(guessed)} "
                     f"{'is' if len(guessed) == 1 else 'are'} driven by targets guessed by "
                     "their order; check the face moves as it should, or give a mapping "
                     "([avatar] mapping in session.toml).")
    return " ".join(lines) or None


def forget_avatar(session) -> str | None:
    """Back to the built-in head: ``[avatar]`` removed from session.toml;
    returns a message when it cannot be written."""
    try:
        update_session_file(session.folder, "avatar", {"head": None, "mapping": None})
    except OSError as e:
        why = os.strerror(e.errno) if e.errno else str(e)
        return f"the built-in head is not remembered: cannot write session.toml ({why})"
    session.avatar_head = None
    session.avatar_mapping = None
    return None
