"""Open a head by file name (or the embedded default)."""

from __future__ import annotations

from pathlib import Path

from exertion.errors import InputError
from exertion.viewer.gltf import load_gltf
from exertion.viewer.head import Head, HeadError, load_mapping
from exertion.viewer.procedural import build_head


HEAD_SUFFIXES = (".glb", ".gltf", ".vrm")


def open_head(path: str | Path | None = None, mapping: str | Path | None = None) -> Head:
    if path is None:
        head = build_head()
        if mapping is not None:
            head.mapping = load_mapping(mapping, head)
        return head
    path = Path(path)
    if path.suffix.lower() in HEAD_SUFFIXES:
        return load_gltf(path, mapping)
    raise HeadError(f"{path}: heads are read from glTF 2.0 files (.glb, .gltf or .vrm)")


def parse_settings(items) -> dict[str, float]:
    """``["mouth_open=0.8", "brows=1"]`` -> {"mouth_open": 0.8, "brows": 1.0}."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            v = float(value)
        except ValueError:
            v = None
        if not sep or not name or v is None or not 0.0 <= v <= 1.0:
            raise InputError(f"--set {item}: expected CHANNEL=VALUE with a value from 0 to 1")
        out[name.strip()] = v
    return out
