"""FBX through Blender: the one format Maya, MotionBuilder, Unreal and Unity
all import with blend-shape curves, and without the Autodesk SDK Blender's
exporter is the practical writer. The animated head is written as glTF
(a glTF head's own file, whole), imported by Blender's own importer (shape
keys with F-curves) and exported by its FBX exporter (BlendShape deformers,
DeformPercent animated). An FBX head (a character from the user's tools)
is read by converting it to glTF in Blender, and animated in its own file:
Blender imports it, adds a shape-key action per mesh and exports it.

Blender is found as: ``bpy`` in this Python; else ``$EXERTION_BLENDER``
(a ``blender`` executable, or a Python that has ``bpy``, such as a venv
with PyPI ``bpy`` on Python 3.11); else ``blender`` on the PATH. Without
any, one line says so.
"""

from __future__ import annotations

import atexit
import json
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
_START = """
import json, math, os, sys, bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
"""

# the FBX export every script ends with: the timeline baked on every frame
# (a shape-key action is not an object's, so "all actions" and NLA strips
# would leave it out); images embedded (COPY + embed), each named by its
# own name: FBX names an image twice, FileName absolute (a folder of this
# run) and RelativeFilename, and both get the relative <name>.fbm/<image>,
# where the FBX SDK unpacks embedded media
_EXPORT = """
ranges = [o.data.shape_keys.animation_data.action.frame_range for o in bpy.data.objects
          if o.type == "MESH" and o.data.shape_keys and o.data.shape_keys.animation_data
          and o.data.shape_keys.animation_data.action]
if ranges:
    scene.frame_start = math.floor(min(r[0] for r in ranges))
    scene.frame_end = math.ceil(max(r[1] for r in ranges))
for i, im in enumerate(bpy.data.images):
    if im.source == "FILE":
        ext = ".jpg" if im.file_format == "JPEG" else ".png"
        stem = bpy.path.clean_name(im.name) or f"texture{i}"
        im.filepath_raw = im.filepath = stem if stem.lower().endswith(ext) else stem + ext
from io_scene_fbx import export_fbx_bin
_video_path = export_fbx_bin._gen_vid_path
export_fbx_bin._gen_vid_path = lambda img, data: (_video_path(img, data)[1],) * 2
bpy.ops.export_scene.fbx(filepath=fbx, bake_anim=True, add_leaf_bones=False,
                         bake_anim_use_all_actions=False, bake_anim_use_nla_strips=False,
                         bake_anim_simplify_factor=0.0, path_mode="COPY", embed_textures=True)
sys.stdout.flush()
os._exit(0)
"""

# the animated glTF (the user's asset whole, or the built-in head) to FBX
SCRIPT = _START + """
glb, fbx, fps = sys.argv[-3], sys.argv[-2], float(sys.argv[-1])
scene.render.fps, scene.render.fps_base = round(fps), round(fps) / fps
try:        # no bone display shape (an Icosphere mesh the FBX would carry as the asset's)
    bpy.ops.import_scene.gltf(filepath=glb, disable_bone_shape=True)
except TypeError:                              # a Blender before 4.1: no such option
    bpy.ops.import_scene.gltf(filepath=glb)
""" + _EXPORT

# the user's own FBX with shape-key actions added: per mesh, the keys of the
# targets it has (by shape-key name), linear between frames
ONTO = _START + """
src, fbx, fps, table = sys.argv[-4], sys.argv[-3], float(sys.argv[-2]), sys.argv[-1]
scene.render.fps, scene.render.fps_base = round(fps), round(fps) / fps
bpy.ops.import_scene.fbx(filepath=src, anim_offset=0.0)
with open(table) as f:
    curves = json.load(f)
frames = curves["frames"]
for o in bpy.data.objects:
    keys = o.data.shape_keys if o.type == "MESH" else None
    hit = [n for n in curves["targets"] if keys and n in keys.key_blocks]
    if not hit:
        continue
    keys.animation_data_create()
    action = bpy.data.actions.new(name=f"{o.name} {curves['name']}")
    keys.animation_data.action = action
    for n in hit:
        fc = action.fcurves.new(data_path=f'key_blocks["{n}"].value')
        fc.keyframe_points.add(len(frames))
        fc.keyframe_points.foreach_set("co", [x for fv in zip(frames, curves["targets"][n])
                                              for x in fv])
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"
        fc.update()
""" + _EXPORT

# an FBX character as glTF, for exertion to read its meshes and shape keys
AS_GLTF = _START + """
src, glb = sys.argv[-2], sys.argv[-1]
bpy.ops.import_scene.fbx(filepath=src)
bpy.ops.export_scene.gltf(filepath=glb, export_format="GLB", export_morph=True,
                          export_skins=True, export_animations=False)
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
        raise InputError("FBX needs Blender: PyPI bpy (Python 3.11), a blender on "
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


def read_fbx_head(path, mapping=None):
    """An FBX character as a Head (Blender converts it to glTF: its meshes,
    skins and shape keys); the Head keeps the FBX as its ``source``, so an
    FBX export adds the animation to that file itself."""
    from exertion.viewer.gltf import load_gltf

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    folder = tempfile.mkdtemp(prefix="exertion-fbx-")
    atexit.register(shutil.rmtree, folder, True)
    glb = Path(folder) / f"{path.stem or 'head'}.glb"
    try:
        run_in_blender(AS_GLTF, str(path.resolve()), str(glb))
    except InputError:
        raise                                   # no Blender here: its own line
    except ExertionError as e:
        raise InputError(f"{path}: Blender could not read it as FBX ({e})") from None
    if not glb.is_file():
        raise InputError(f"{path}: Blender read no meshes from it")
    head = load_gltf(glb, mapping)
    head.name, head.source = path.stem, str(path)
    return head


def write_fbx(head, keys, path, name: str = "exertion", fps: float = 30.0) -> Path:
    """The head animated by ``keys``, baked on every frame at ``fps``: an
    FBX head's own file with shape-key actions added, else the animated
    glTF (the head's file whole) through Blender's importer."""
    path = Path(path)
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / f"{path.stem or 'head'}.fbx"     # its media folder: <stem>.fbm
        if Path(head.source).suffix.lower() == ".fbx":
            table = Path(d) / "curves.json"
            table.write_text(json.dumps({"name": name, "frames": [
                float(t) * fps for t in keys.times], "targets": {
                t: [float(v) for v in vs] for t, vs in keys.values.items()}}))
            run_in_blender(ONTO, str(Path(head.source).resolve()), str(out), f"{fps:g}",
                           str(table))
        else:
            glb = write_animation(head, keys, Path(d) / "head.glb", name)
            run_in_blender(SCRIPT, str(glb), str(out), f"{fps:g}")
        if not out.is_file():
            raise ExertionError("Blender wrote no FBX file")
        atomic_write_bytes(path, out.read_bytes())
    return path
