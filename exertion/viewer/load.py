"""Open a head by file name (or the embedded default)."""

from __future__ import annotations

from pathlib import Path

from exertion.errors import InputError
from exertion.viewer.gltf import load_gltf
from exertion.viewer.head import Head, HeadError


HEAD_SUFFIXES = (".glb", ".gltf", ".vrm")
DEFAULT_HEAD = Path(__file__).with_name("data") / "default_head.glb"


def default_head(mapping: str | Path | None = None) -> Head:
    """The built-in head: MakeHuman's base head with the Face Units pack's
    ARKit targets (both CC0), built by tools/build_default_head.py."""
    if not DEFAULT_HEAD.exists():
        raise HeadError(f"{DEFAULT_HEAD}: the built-in head is missing (a broken install: "
                        "reinstall exertion)")
    head = load_gltf(DEFAULT_HEAD, mapping)
    head.name = "default head"
    head.source = "built-in head (MakeHuman, CC0)"
    return head


def open_head(path: str | Path | None = None, mapping: str | Path | None = None) -> Head:
    if path is None:
        return default_head(mapping)
    path = Path(path)
    if path.suffix.lower() in HEAD_SUFFIXES:
        return load_gltf(path, mapping)
    if path.suffix.lower() == ".fbx":
        from exertion.viewer.fbx import read_fbx_head

        return read_fbx_head(path, mapping)
    raise HeadError(f"{path}: heads are read from glTF 2.0 files (.glb, .gltf or .vrm) or, "
                    "through Blender, from .fbx")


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
