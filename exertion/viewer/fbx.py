"""FBX through Blender: the one format Maya, MotionBuilder, Unreal and Unity
all import with blend-shape curves, and without the Autodesk SDK Blender's
exporter is the practical writer. Needs PyPI ``bpy`` (Python 3.11 wheels);
without it, one line says so."""

from __future__ import annotations

import tempfile
from pathlib import Path

from exertion.errors import InputError
from exertion.io.atomic import atomic_write_bytes
from exertion.viewer.gltf_write import write_animation


def write_fbx(head, keys, path, name: str = "exertion") -> Path:
    try:
        import bpy
    except ImportError:
        raise InputError(f"{path}: writing .fbx needs Blender's Python module (pip install bpy, "
                         "on Python 3.11); .glb holds the same animation") from None
    path = Path(path)
    with tempfile.TemporaryDirectory() as d:
        glb = write_animation(head, keys, Path(d) / "head.glb", name)
        bpy.ops.wm.read_factory_settings(use_empty=True)
        bpy.ops.import_scene.gltf(filepath=str(glb))
        out = Path(d) / "head.fbx"
        bpy.ops.export_scene.fbx(filepath=str(out), bake_anim=True, add_leaf_bones=False)
        atomic_write_bytes(path, out.read_bytes())
    return path
