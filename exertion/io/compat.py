"""Migration of older saved files, all in one place.

Annotation files:
- schema 1 (the first draft layout): ``channels`` is a table by channel id,
  each with ``interpolation`` and ``keys`` as a list of ``{"t": s, "v": x}``.
- schema 2 (current): ``channels`` is a list in display order, each with
  ``id``, ``label``, ``colour``, ``interpolation`` and columnar ``times`` /
  ``values`` arrays (ten thousand keys parse several times faster).
"""

from __future__ import annotations

ANNOTATION_SCHEMA = 2


def migrate_annotation(data: dict) -> tuple[dict, list[str]]:
    """Bring an annotation document to the current schema; returns the
    document and a note per step taken."""
    notes = []
    version = data.get("schema_version")
    if version == 1:
        data = _annotation_1_to_2(data)
        notes.append("migrated from annotation schema 1 to 2")
    return data, notes


def _annotation_1_to_2(data: dict) -> dict:
    out = {k: v for k, v in data.items() if k != "channels"}
    out["schema"] = "exertion-annotation"
    out["schema_version"] = 2
    channels = []
    src = data.get("channels", {})
    if not isinstance(src, dict):
        raise ValueError("channels: expected a table by channel id (schema 1)")
    for cid, ch in src.items():
        keys = ch.get("keys", []) if isinstance(ch, dict) else None
        if not isinstance(keys, list):
            raise ValueError(f"channels.{cid}.keys: expected a list")
        channels.append({
            "id": cid,
            "interpolation": ch.get("interpolation", "linear"),
            "times": [k.get("t") if isinstance(k, dict) else None for k in keys],
            "values": [k.get("v") if isinstance(k, dict) else None for k in keys],
        })
    out["channels"] = channels
    return out
