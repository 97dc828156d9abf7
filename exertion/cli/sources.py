"""Where commands take an annotator's keys from."""

from __future__ import annotations

from pathlib import Path

from exertion.errors import InputError


def session_tracks(folder: Path, annotator: str | None):
    """(tracks, frame rate, a name for messages, notes, annotator) of an annotator's
    keys, unsaved journal edits included; the only annotator when none is
    named."""
    from exertion.io.session_file import load_session
    from exertion.io.store import current_keys

    session = load_session(folder)
    names = session.annotators()
    if annotator is None:
        if not names:
            raise InputError(f"{folder}: no annotator has keyed this session yet")
        if len(names) > 1:
            raise InputError(f"{folder}: keyed by {', '.join(names)}; say whose keys with "
                             "--annotator NAME")
        annotator = names[0]
    elif annotator not in names:
        raise InputError(f"{folder}: no keys of annotator {annotator!r} (keyed by "
                         f"{', '.join(names) or 'nobody'})")
    keys = current_keys(session, annotator)
    fps = keys.annotation.frame_rate or 30.0
    return keys.annotation.tracks, fps, f"{folder.name} ({annotator})", keys.notes, annotator
