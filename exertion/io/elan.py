"""ELAN (.eaf) files: a session's keys, exercises and pose sets as tiers,
and ELAN tiers back as exercises (pympi-ling reads and writes them).

ELAN annotations are spans in whole milliseconds, so a channel's keys
become one tier of spans, each from its key to the next (the last one a
frame long), holding the key's value ("0.42"): ELAN shows the curve as
steps and every key keeps its time and value. Exercises are spans named
as in session.toml; each pose set is a tier of one-frame spans
("pose 3"). The session's video is the linked media.
"""

from __future__ import annotations

import os
import unicodedata
from pathlib import Path

from exertion.errors import InputError
from exertion.io.session_file import MAX_SESSION_S
from exertion.session import Exercise


def plain(text: str) -> str:
    """``text`` with the characters XML 1.0 cannot hold (control characters)
    as spaces: an .eaf stays well-formed whatever a session's names hold."""
    return "".join(" " if (unicodedata.category(c) == "Cc" and c not in "\t\n\r")
                   or unicodedata.category(c) == "Cs" else c for c in text)


def _ms(t: float) -> int:
    return int(round(t * 1000.0))


def write_eaf(path, session, tracks: dict, annotator: str, frame_rate: float,
              pose_sets: dict[str, list[float]] | None = None) -> Path:
    """The tiers: exercises, poses (one per pose set), then one per channel
    (``ANNOTATOR:channel``)."""
    from pympi import Eaf

    frame_ms = max(1, _ms(1.0 / (frame_rate or 30.0)))
    eaf = Eaf(author="exertion")
    eaf.remove_tier("default")
    if session.video is not None:
        # ELAN finds the video by MEDIA_URL (an absolute file URL) or, when
        # the folders moved together, by RELATIVE_MEDIA_URL from the .eaf
        video = Path(session.video).resolve()
        rel = os.path.relpath(video, Path(path).resolve().parent)
        rel = rel if rel.startswith("..") else f"./{rel}"
        eaf.add_linked_file(video.as_uri(), relpath=Path(rel).as_posix(),
                            mimetype="video/mp4")
    eaf.add_tier("exercises")
    for e in session.exercises:
        eaf.add_annotation("exercises", _ms(e.start_s), _ms(e.end_s), plain(e.name))
    for name, times in (pose_sets or {}).items():
        tier = f"poses:{name}"
        eaf.add_tier(tier)
        for i, t in enumerate(times):
            eaf.add_annotation(tier, _ms(t), _ms(t) + frame_ms, f"pose {i + 1}")
    for channel, tr in tracks.items():
        tier = f"{annotator}:{channel}"
        eaf.add_tier(tier)
        times = [_ms(t) for t in tr.times]
        for k, (start, value) in enumerate(zip(times, tr.values)):
            end = times[k + 1] if k + 1 < len(times) else start + frame_ms
            if end <= start:
                end = start + 1
            eaf.add_annotation(tier, start, end, f"{float(value):.4f}")
    _in_time_order(eaf)
    from exertion.io.atomic import atomic_output

    with atomic_output(path) as tmp:        # a crash leaves the old .eaf whole
        eaf.to_file(str(tmp))
    return Path(path)


def _in_time_order(eaf) -> None:
    """Time slots numbered in time order, as ELAN writes them (pympi numbers
    them as annotations are added, tier by tier, and writes them by number)."""
    order = sorted(eaf.timeslots, key=lambda k: (eaf.timeslots[k], int(k[2:])))
    new = {old: f"ts{i + 1}" for i, old in enumerate(order)}
    eaf.timeslots = {new[k]: eaf.timeslots[k] for k in order}
    for aligned, *_ in eaf.tiers.values():
        for aid, (begin, end, value, svg) in list(aligned.items()):
            aligned[aid] = (new[begin], new[end], value, svg)


MAX_MS = int(MAX_SESSION_S * 1000)      # as session.toml's exercises


def _shown_ms(t: int) -> str:
    text = str(t)
    return f"{text[:12]}... ms ({len(text)} digits)" if len(text) > 15 else f"{t} ms"


def read_tier_as_exercises(path, tier: str | None, kind: str,
                           notes: list | None = None) -> list[Exercise]:
    """An ELAN tier's spans as exercises (their values are the names). With
    no tier named, the file's only tier, or one called ``exercises``. A
    span that ends before it starts, lies beyond a day, or is named with a
    control character is refused in one line; a span of no length is left
    out, said in ``notes``."""
    from pympi import Eaf

    import warnings

    path = Path(path)
    try:
        with warnings.catch_warnings():       # pympi's notes on odd versions; errors are ours
            warnings.simplefilter("ignore")
            eaf = Eaf(str(path))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except Exception as e:   # pympi parses XML and raises many kinds on a damaged file
        raise InputError(f"{path}: not a readable ELAN file ({type(e).__name__}: "
                         f"{str(e)[:80]})") from None
    try:
        tiers = [str(t) for t in eaf.get_tier_names()]
    except Exception as e:
        raise InputError(f"{path}: not a readable ELAN file ({type(e).__name__})") from None
    if tier is None:
        tier = "exercises" if "exercises" in tiers else (tiers[0] if len(tiers) == 1 else None)
        if tier is None:
            raise InputError(f"{path}: say which tier holds the exercises with --tier "
                             f"(tiers: {', '.join(tiers) or 'none'})")
    if tier not in tiers:
        raise InputError(f"{path}: no tier {tier!r} (tiers: {', '.join(tiers) or 'none'})")
    out = []
    try:
        spans = sorted((int(a[0]), int(a[1]), str(a[2] or ""))
                       for a in eaf.get_annotation_data_for_tier(tier))
    except Exception as e:   # time slots without times, references to nowhere ...
        raise InputError(f"{path}: tier {tier!r} cannot be read ({type(e).__name__}: "
                         f"{str(e)[:80]})") from None
    empty = []
    for start, end, value in spans:
        where = f"{path}: tier {tier!r}, {value.strip()[:40]!r}"
        for t in (start, end):
            if not 0 <= t <= MAX_MS:
                raise InputError(f"{where}: a time of {_shown_ms(t)}: spans lie from 0 to "
                                 f"{MAX_MS // 3_600_000} h")
        if end < start:
            raise InputError(f"{where}: ends ({end / 1000:g} s) before it starts "
                             f"({start / 1000:g} s)")
        bad = next((c for c in value if unicodedata.category(c) in ("Cc", "Cs", "Co", "Cn")
                    and c not in "\t\n"), None)
        if bad is not None:
            raise InputError(f"{where}: its name holds a control character "
                             f"(U+{ord(bad):04X}); name exercises in plain text")
        name = " ".join(value.split()) or f"exercise {len(out) + 1}"
        if end == start:
            empty.append(start)
            continue
        out.append(Exercise(start / 1000.0, end / 1000.0, name, kind))
    if empty and notes is not None:
        notes.append(f"{path.name}: {len(empty)} span{'s' if len(empty) != 1 else ''} of no "
                     f"length left out (the first at {empty[0] / 1000:g} s)")
    if not out:
        raise InputError(f"{path}: tier {tier!r} holds no spans")
    for a, b in zip(out, out[1:]):
        if b.start_s < a.end_s:
            raise InputError(f"{path}: tier {tier!r}: {a.name!r} and {b.name!r} overlap "
                             f"({b.start_s:g} s < {a.end_s:g} s); exercises may not")
    return out
