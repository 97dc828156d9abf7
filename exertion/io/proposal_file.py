"""``annotations/<layer>.json`` of schema ``exertion-proposals``: a proposal
layer, read and written.

The schema comes first in the file, so that a listing tells layers from
annotators' files by their first bytes (``exertion.proposal``). Writing
never replaces an annotator's file; reading names every problem.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from exertion._version import __version__
from exertion.channels import channel_for
from exertion.errors import InputError, SessionError
from exertion.io.annotation_file import check_annotator_name
from exertion.io.atomic import atomic_write_text
from exertion.io.checks import (Checker, channel_entries, check_schema_version,
                                finite_number, key_arrays, read_json, shown)
from exertion.io.jsonsafe import finite
from exertion.proposal import (PROPOSAL_SCHEMA, PROPOSAL_SCHEMA_VERSION, ProposalLayer,
                               ProposedChannel, is_proposal_file)


def layer_to_json(layer: ProposalLayer) -> dict:
    return {
        "schema": PROPOSAL_SCHEMA,
        "schema_version": PROPOSAL_SCHEMA_VERSION,
        "layer": layer.name,
        "created": layer.created,
        "modified": layer.modified or layer.created,
        "tool_version": __version__,
        "frame_rate": layer.frame_rate,
        "provenance": finite(layer.provenance),
        "gaps": [[round(a, 6), round(b, 6)] for a, b in layer.gaps],
        "channels": [
            {"id": pc.channel.id, "label": pc.channel.label, "colour": pc.channel.colour,
             "lo": pc.lo, "hi": pc.hi,
             "times": np.round(pc.times, 6).tolist(), "values": np.round(pc.values, 5).tolist(),
             "unsure": [[round(a, 6), round(b, 6)] for a, b in pc.unsure]}
            for pc in layer.channels.values()
        ],
    }


def check_layer_path(path: str | Path) -> None:
    """A layer may go to ``path``: nothing there, or a layer; never an annotator's file."""
    path = Path(path)
    if path.exists() and not is_proposal_file(path):
        raise InputError(f"annotations/{path.name} holds an annotator's keys: a proposal layer "
                         "never replaces them (choose another --layer name)")


def write_layer(path: str | Path, layer: ProposalLayer) -> None:
    """Write (or replace) a layer; an annotator's file of that name is refused."""
    path = Path(path)
    check_annotator_name(layer.name)
    check_layer_path(path)
    atomic_write_text(path, json.dumps(layer_to_json(layer), separators=(",", ":"),
                                         allow_nan=False) + "\n")


def read_layer(path: str | Path, channels=None) -> ProposalLayer:
    path = Path(path)
    label = f"annotations/{path.name}"
    data = read_json(path, label)
    return parse_layer(data, label, channels)


def parse_layer(data, label: str, channels=None) -> ProposalLayer:
    if not isinstance(data, dict):
        raise SessionError(f"{label}: expected a JSON object, got {shown(data)}")
    c = Checker(label)
    if data.get("schema") != PROPOSAL_SCHEMA:
        raise SessionError(f"{label}: schema: expected {PROPOSAL_SCHEMA!r}, "
                           f"got {shown(data.get('schema'))}")
    check_schema_version(data, label, PROPOSAL_SCHEMA_VERSION)
    name = c.string(data, "layer", "layer")
    rate = c.number(data, "frame_rate", "frame_rate", lo=1e-3, hi=1e4)
    created = c.string(data, "created", "created", required=False, default="")
    modified = c.string(data, "modified", "modified", required=False, default="")
    provenance = data.get("provenance", {})
    if not isinstance(provenance, dict):
        c.problem("provenance", f"expected an object, got {shown(provenance)}")
        provenance = {}
    gaps = _spans(c, data, "gaps", "gaps")
    known = {ch.id: ch for ch in channels or ()}
    out: dict[str, ProposedChannel] = {}
    for i, f, ch, cid in channel_entries(c, data):
        lo = c.number(ch, "lo", f + ".lo", lo=0, hi=1, required=False, default=0.0)
        hi = c.number(ch, "hi", f + ".hi", lo=0, hi=1, required=False, default=1.0)
        keys = key_arrays(c, ch, f)
        if keys is None or lo is None or hi is None:
            continue
        t, v = keys
        if np.any(t < 0) or np.any((v < 0) | (v > 1)):
            c.problem(f, "times must be at or after 0 s and values from 0 to 1")
            continue
        if hi < lo:
            c.problem(f + ".hi", f"expected at least lo ({lo:g}), got {hi:g}")
            continue
        try:
            channel = known.get(cid) or channel_for(cid, ch.get("label"), ch.get("colour"),
                                                    index=i)
        except ValueError as e:
            c.problem(f, str(e))
            continue
        out[cid] = ProposedChannel(channel, t, v, float(lo), float(hi),
                                   _spans(c, ch, "unsure", f + ".unsure"))
    if c.problems:
        raise SessionError(c.problems)
    return ProposalLayer(name, out, float(rate), gaps, provenance, created, modified)


def _spans(c: Checker, data: dict, key: str, field: str) -> list[tuple[float, float]]:
    """An optional list of [start, end] seconds (start <= end)."""
    raw = data.get(key, [])
    if not isinstance(raw, list):
        c.problem(field, f"expected a list of [start, end] pairs, got {shown(raw)}")
        return []
    out = []
    for i, g in enumerate(raw):
        if (not isinstance(g, list) or len(g) != 2 or not all(finite_number(x) for x in g)
                or g[0] > g[1]):
            c.problem(f"{field}[{i}]", f"expected [start, end] seconds, got {shown(g)}")
            continue
        out.append((float(g[0]), float(g[1])))
    return out
