"""``annotations/<annotator>.json``: one annotator's keys, read and written.

Reading reports precise problems (file, field, what is wrong); older
schemas migrate (``exertion.io.compat``); newer ones are refused.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from exertion.annotation import Annotation
from exertion.channels import Channel, channel_for
from exertion.errors import InputError, SessionError
from exertion.interpolation import Interpolation
from exertion.io.atomic import atomic_write_text
from exertion.io.checks import Checker, shown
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
             "times": a.tracks[c.id].times.tolist(),
             "values": a.tracks[c.id].values.tolist()}
            for c in a.channels
        ],
    }


def annotation_text(a: Annotation, journal_generation: int = 0, journal_seq: int = 0) -> str:
    return json.dumps(annotation_to_json(a, journal_generation, journal_seq),
                      separators=(",", ":")) + "\n"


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
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise SessionError(f"{label}: not UTF-8 text (byte {e.start})") from None
    except OSError as e:
        raise InputError(f"{label}: cannot read ({e.strerror})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise SessionError(f"{label}: not valid JSON (line {e.lineno}, column {e.colno}): "
                           f"{e.msg}") from None
    return parse_annotation(data, label, channels, frame_rate)


def parse_annotation(data, label: str, channels=None, frame_rate=None):
    c = Checker(label)
    if not isinstance(data, dict):
        raise SessionError(f"{label}: expected a JSON object, got {shown(data)}")
    version = data.get("schema_version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise SessionError(f"{label}: schema_version: expected a whole number of at least 1, "
                           f"got {shown(version) if version is not None else 'nothing'}")
    if version > ANNOTATION_SCHEMA:
        raise SessionError(f"{label}: schema_version {version} is newer than this exertion "
                           f"understands ({ANNOTATION_SCHEMA}); update exertion")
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
    items = data.get("channels")
    if not isinstance(items, list):
        c.problem("channels", f"expected a list, got {shown(items)}")
        items = []
    by_id: dict[str, tuple[Channel, Track]] = {}
    for i, ch in enumerate(items):
        f = f"channels[{i}]"
        if not isinstance(ch, dict):
            c.problem(f, f"expected an object, got {shown(ch)}")
            continue
        cid = c.string(ch, "id", f + ".id")
        if cid is None:
            continue
        if cid in by_id:
            c.problem(f + ".id", f"duplicate channel {cid!r}")
            continue
        mode = ch.get("interpolation", "linear")
        try:
            mode = Interpolation(mode)
        except ValueError:
            c.problem(f + ".interpolation", "expected one of "
                      + ", ".join(m.value for m in Interpolation) + f", got {shown(mode)}")
            continue
        t = _numbers(c, ch.get("times"), f + ".times")
        v = _numbers(c, ch.get("values"), f + ".values")
        if t is None or v is None:
            continue
        if len(t) != len(v):
            c.problem(f, f"times has {len(t)} entries but values has {len(v)}")
            continue
        if len(t) > 1 and np.any(np.diff(t) <= 0):
            j = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
            c.problem(f + f".times[{j}]", f"times must increase, got {t[j]:g} after {t[j-1]:g}")
            continue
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


def _numbers(c: Checker, value, field: str):
    if not isinstance(value, list):
        c.problem(field, f"expected a list of numbers, got "
                  f"{shown(value) if value is not None else 'nothing'}")
        return None
    for j, x in enumerate(value):
        if not isinstance(x, (int, float)) or isinstance(x, bool) or not math.isfinite(x):
            c.problem(f"{field}[{j}]", f"expected a number, got {shown(x)}")
            return None
    return np.asarray(value, dtype=np.float64)
