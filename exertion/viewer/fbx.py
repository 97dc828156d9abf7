"""FBX through Blender: the one format Maya, MotionBuilder, Unreal and Unity
all import with blend-shape curves, and without the Autodesk SDK Blender's
exporter is the practical writer. The animated head is written as glTF,
imported by Blender's own importer (shape keys with F-curves) and exported
by its FBX exporter (BlendShape deformers, DeformPercent animated).

Blender is found as: ``bpy`` in this Python; else ``$EXERTION_BLENDER``
(a ``blender`` executable, or a Python that has ``bpy``, such as a venv
with PyPI ``bpy`` on Python 3.11); else ``blender`` on the PATH. Without
any, one line says so.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from exertion.errors import ExertionError, InputError
from exertion.io.atomic import atomic_write_bytes
from exertion.viewer.gltf_write import write_animation

# bpy as a module can crash while the interpreter shuts down, after its work
# is done: scripts end with os._exit
SCRIPT = """
import math, os, sys, bpy
glb, fbx, fps = sys.argv[-3], sys.argv[-2], float(sys.argv[-1])
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = round(fps), round(fps) / fps
bpy.ops.import_scene.gltf(filepath=glb)
ranges = [o.data.shape_keys.animation_data.action.frame_range for o in bpy.data.objects
          if o.type == "MESH" and o.data.shape_keys and o.data.shape_keys.animation_data
          and o.data.shape_keys.animation_data.action]
if ranges:
    scene.frame_start = math.floor(min(r[0] for r in ranges))
    scene.frame_end = math.ceil(max(r[1] for r in ranges))
# the scene's timeline baked on every frame: the shape-key action is not an
# object's, so "all actions" and NLA strips would leave it out
# images embedded (COPY + embed: the file names them by their own names, no
# folder of this run), every image with a file name a reader can show
for i, im in enumerate(bpy.data.images):
    if im.source == "FILE":
        ext = ".jpg" if im.file_format == "JPEG" else ".png"
        stem = bpy.path.clean_name(im.name) or f"texture{i}"
        im.filepath_raw = im.filepath = stem if stem.lower().endswith(ext) else stem + ext
# FBX names each image twice, FileName absolute (here, a folder of this run)
# and RelativeFilename: both are given the relative one, <name>.fbm/<image>,
# where the FBX SDK unpacks embedded media
from io_scene_fbx import export_fbx_bin
_video_path = export_fbx_bin._gen_vid_path
export_fbx_bin._gen_vid_path = lambda img, data: (_video_path(img, data)[1],) * 2
bpy.ops.export_scene.fbx(filepath=fbx, bake_anim=True, add_leaf_bones=False,
                         bake_anim_use_all_actions=False, bake_anim_use_nla_strips=False,
                         bake_anim_simplify_factor=0.0, path_mode="COPY", embed_textures=True)
sys.stdout.flush()
os._exit(0)
"""


def blender_command() -> list[str] | None:
    """How to run a script in Blender's Python here (None: no Blender)."""
    try:
        import bpy  # noqa: F401
        return [sys.executable]
    except ImportError:
        pass
    for exe in (os.environ.get("EXERTION_BLENDER"), shutil.which("blender")):
        if not exe:
            continue
        name = Path(exe).name.lower()
        if name.startswith("python"):
            return [exe]
        return [exe, "--background", "--factory-startup", "--python"]
    return None


def run_in_blender(script: str, *args: str, timeout: float = 600) -> str:
    """Run ``script`` (Python source) in Blender with ``args`` after it; its
    standard output."""
    cmd = blender_command()
    if cmd is None:
        raise InputError("writing .fbx needs Blender: PyPI bpy (Python 3.11), a blender on "
                         "the PATH, or EXERTION_BLENDER naming one; .glb holds the same "
                         "animation")
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "script.py"
        path.write_text(script)
        full = cmd + [str(path)] + (["--"] if "--python" in cmd else []) + list(args)
        r = subprocess.run(full, capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["no message"])[-1]
        raise ExertionError(f"Blender failed ({' '.join(cmd[:1])}): {last[:160]}")
    return r.stdout


def write_fbx(head, keys, path, name: str = "exertion", fps: float = 30.0) -> Path:
    """The head animated by ``keys``, baked on every frame at ``fps``."""
    path = Path(path)
    with tempfile.TemporaryDirectory() as d:
        glb = write_animation(head, keys, Path(d) / "head.glb", name)
        out = Path(d) / f"{path.stem or 'head'}.fbx"     # its media folder: <stem>.fbm
        run_in_blender(SCRIPT, str(glb), str(out), f"{fps:g}")
        if not out.is_file():
            raise ExertionError("Blender wrote no FBX file")
        atomic_write_bytes(path, out.read_bytes())
    return path
