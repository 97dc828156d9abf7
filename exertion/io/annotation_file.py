"""``annotations/<annotator>.json``: one annotator's keys, read and written.

Reading reports precise problems (file, field, what is wrong); older
schemas migrate (``exertion.io.compat``); newer ones are refused.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from exertion.annotation import Annotation
from exertion.channels import Channel, channel_for
from exertion.errors import InputError, SessionError
from exertion.interpolation import Interpolation
from exertion.io.atomic import atomic_write_text
from exertion.io.checks import (Checker, channel_entries, check_schema_version, key_arrays,
                                read_json, shown)
from exertion.io.compat import ANNOTATION_SCHEMA, migrate_annotation
from exertion.track import Track

SCHEMA_NAME = "exertion-annotation"
ANNOTATOR_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def check_annotator_name(name: str) -> str:
    if not ANNOTATOR_NAME.match(name or "") or name.endswith((".json", ".journal", ".lock")):
        raise InputError(f"annotator name {name!r}: use 1-64 letters, digits, '_', '-' or '.', "
                         "starting with a letter or digit")
    return name


def annotation_to_json(a: Annotation, journal_generation: int = 0, journal_seq: int = 0) -> dict:
    """The file's content; each track's times and values as numpy copies
    (cheap to take while keying: ``record_text`` turns them into JSON later,
    on the autosave thread)."""
    return {
        "schema": SCHEMA_NAME,
        "schema_version": ANNOTATION_SCHEMA,
        "annotator": a.annotator,
        "created": a.created,
        "modified": a.modified,
        "tool_version": a.tool_version,
        "frame_rate": a.frame_rate,
        "journal_generation": journal_generation,
        "journal_seq": journal_seq,
        "channels": [
            {"id": c.id, "label": c.label, "colour": c.colour,
             "interpolation": a.tracks[c.id].interpolation.value,
             "times": a.tracks[c.id].times.copy(),
             "values": a.tracks[c.id].values.copy()}
            for c in a.channels
        ],
    }


TEXT_CHUNK = 2_000      # numbers made into JSON per call (see record_text)


def record_text(record: dict) -> str:
    """``annotation_to_json``'s record as the file's text: what ``json.dumps``
    makes of it with lists, made in pieces of TEXT_CHUNK numbers. The JSON
    encoder holds the interpreter lock for a whole call, so one call over a
    long keying held the UI thread up for tens of milliseconds, whichever
    thread made it."""
    def dumps(o):
        return json.dumps(o, separators=(",", ":"))

    def numbers(a):
        return ",".join(dumps(a[i:i + TEXT_CHUNK].tolist())[1:-1]
                        for i in range(0, len(a), TEXT_CHUNK))

    out = [dumps({k: v for k, v in record.items() if k != "channels"})[:-1], ',"channels":[']
    for i, c in enumerate(record["channels"]):
        meta = {k: v for k, v in c.items() if k not in ("times", "values")}
        out.append(("," if i else "") + dumps(meta)[:-1])
        out.append(f',"times":[{numbers(c["times"])}],"values":[{numbers(c["values"])}]}}')
    out.append("]}\n")
    return "".join(out)


def annotation_text(a: Annotation, journal_generation: int = 0, journal_seq: int = 0) -> str:
    return record_text(annotation_to_json(a, journal_generation, journal_seq))


def write_annotation(path: str | Path, a: Annotation, journal_generation: int = 0,
                     journal_seq: int = 0) -> None:
    atomic_write_text(path, annotation_text(a, journal_generation, journal_seq))


def read_annotation(path: str | Path, channels: tuple[Channel, ...] | None = None,
                    frame_rate: float | None = None,
                    label: str | None = None) -> tuple[Annotation, int, list[str]]:
    """Read an annotation file -> (annotation, journal generation, notes).

    ``channels`` are the session's: they come first, in the session's order;
    channels found only in the file are kept after them (no keys are lost).
    """
    path = Path(path)
    label = label or f"annotations/{path.name}"
    data = read_json(path, label)
    return parse_annotation(data, label, channels, frame_rate)


def parse_annotation(data, label: str, channels=None, frame_rate=None):
    c = Checker(label)
    if not isinstance(data, dict):
        raise SessionError(f"{label}: expected a JSON object, got {shown(data)}")
    check_schema_version(data, label, ANNOTATION_SCHEMA)
    try:
        data, notes = migrate_annotation(data)
    except ValueError as e:
        raise SessionError(f"{label}: {e}") from None
    annotator = c.string(data, "annotator", "annotator")
    created = c.string(data, "created", "created", required=False, default="")
    modified = c.string(data, "modified", "modified", required=False, default="")
    tool = c.string(data, "tool_version", "tool_version", required=False, default="")
    generation = c.number(data, "journal_generation", "journal_generation", lo=0,
                          integer=True, required=False, default=0)
    journal_seq = c.number(data, "journal_seq", "journal_seq", lo=0, integer=True,
                           required=False, default=0)
    file_rate = data.get("frame_rate")
    if not isinstance(file_rate, (int, float)) or isinstance(file_rate, bool) or file_rate <= 0:
        file_rate = None
    rate = frame_rate or file_rate
    by_id: dict[str, tuple[Channel, Track]] = {}
    for i, f, ch, cid in channel_entries(c, data):
        mode = ch.get("interpolation", "linear")
        try:
            mode = Interpolation(mode)
        except ValueError:
            c.problem(f + ".interpolation", "expected one of "
                      + ", ".join(m.value for m in Interpolation) + f", got {shown(mode)}")
            continue
        keys = key_arrays(c, ch, f)
        if keys is None:
            continue
        t, v = keys
        if np.any(t < 0):
            # only a key dragged past the start by exertion before 0.1.0's fix
            # gets there: the one nearest 0 s moves to 0 s (unless a key is
            # there already), the rest before it go; said, never silent
            neg = int(np.sum(t < 0))
            at_zero = neg < len(t) and t[neg] == 0
            keep = slice(neg, None) if at_zero else slice(neg - 1, None)
            t, v = t[keep].copy(), v[keep].copy()
            if not at_zero:
                t[0] = 0.0
            what = f"{cid}: {neg} key{'s' if neg != 1 else ''} before 0 s (dragged past the start)"
            if at_zero:
                notes.append(f"{what} dropped: a key is at 0 s")
            else:
                notes.append(f"{what}: the nearest moved to 0 s"
                             + (f", {neg - 1} dropped" if neg > 1 else ""))
        if np.any((v < 0) | (v > 1)):
            j = int(np.flatnonzero((v < 0) | (v > 1))[0])
            c.problem(f + f".values[{j}]", f"expected a number from 0 to 1, got {v[j]:g}")
            continue
        try:
            channel = channel_for(cid, ch.get("label"), ch.get("colour"), index=i)
        except ValueError as e:
            c.problem(f, str(e))
            continue
        track = Track(t, v, mode, rate)
        if len(track) != len(t):
            notes.append(f"{cid}: {len(t) - len(track)} keys merged onto shared frames")
        by_id[cid] = (channel, track)
    if c.problems:
        raise SessionError(c.problems)
    # The session's channel definitions win; channels only in the file follow.
    ordered = list(channels or ())
    ordered += [by_id[k][0] for k in by_id if k not in {ch.id for ch in ordered}]
    tracks = {k: tr for k, (_, tr) in by_id.items()}
    a = Annotation(annotator=annotator, channels=tuple(ordered), tracks=tracks,
                   frame_rate=rate, created=created, modified=modified, tool_version=tool)
    a.journal_seq = journal_seq  # the last journal entry this save contains
    return a, generation, notes
