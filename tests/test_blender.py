"""A real client opens exertion's animation files (issue 17, part 5):
Blender imports the GLB headless (and the FBX exertion writes through it)
and its shape-key F-curves equal the curves. Runs where a Python with PyPI
``bpy`` is found: ``$EXERTION_BLENDER``, or ``.ci/bpy`` (``.ci/run``
installs bpy there when the machine's Python is 3.11)."""

import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest

from exertion.interpolation import sample
from conftest import ROOT
from helpers import keyed_session

BLENDER = os.environ.get("EXERTION_BLENDER") or str(ROOT / ".ci" / "bpy" / "bin" / "python")
pytestmark = pytest.mark.skipif(not Path(BLENDER).exists(),
                                reason=f"no Python with Blender's bpy at {BLENDER} (.ci/run "
                                       "installs one where the machine has Python 3.11)")

READ = """
import json, os, sys, bpy
path, frames = sys.argv[-2], json.loads(sys.argv[-1])
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = 30, 1.0
(bpy.ops.import_scene.fbx if path.endswith(".fbx") else bpy.ops.import_scene.gltf)(filepath=path)
out = {}
for o in bpy.data.objects:
    sk = o.data.shape_keys if o.type == "MESH" else None
    if not (sk and sk.animation_data and sk.animation_data.action):
        continue
    for fc in sk.animation_data.action.fcurves:
        name = fc.data_path.split('"')[1]
        first = fc.keyframe_points[0].co.x
        out[name] = {"first": first, "at": [fc.evaluate(first + f) for f in frames],
                     "keys": len(fc.keyframe_points)}
print("RESULT" + json.dumps(out))
sys.stdout.flush()
os._exit(0)
"""


def _blender_curves(path, frames):
    script = Path(path).with_suffix(".read.py")
    script.write_text(READ)
    r = subprocess.run([BLENDER, str(script), str(path),
                        json.dumps([float(f) for f in frames])],
                       capture_output=True, text=True, timeout=600)
    line = next((x for x in r.stdout.splitlines() if x.startswith("RESULT")), None)
    assert line, r.stderr[-2000:]
    return json.loads(line[6:])


@pytest.fixture(scope="module")
def keyed(tmp_path_factory):
    folder, tracks = keyed_session(tmp_path_factory.mktemp("blender") / "s")
    return folder, {c: (tr.times, tr.values, tr.interpolation) for c, tr in tracks.items()}


def _anim(folder, out, *flags, **env):
    r = subprocess.run([sys.executable, "-m", "exertion", "anim", str(folder), "-o", str(out),
                        *flags],
                       capture_output=True, text=True, timeout=600,
                       env={**os.environ, **env})
    assert r.returncode == 0, r.stderr


def test_blender_imports_the_glb_with_the_curves_as_shape_key_fcurves(keyed, tmp_path):
    """Equal at every key; between keys too with --every-frame (Blender's
    importer gives cubic glTF keys its own handles)."""
    folder, tracks = keyed
    t_mo, v_mo, _ = tracks["mouth_open"]
    t_br, v_br, _ = tracks["brows"]
    keys = np.unique(np.concatenate([t_mo, t_br]))
    for flags, frames in (([], keys * 30), (["--every-frame"], np.arange(0, 61))):
        out = tmp_path / f"face{len(flags)}.glb"
        _anim(folder, out, *flags)
        got = _blender_curves(out, frames)
        times = frames / 30.0
        want_jaw = sample(t_mo, v_mo, times, "monotone")
        want_brow = sample(t_br, v_br, times, "linear")
        assert np.abs(np.array(got["jawOpen"]["at"]) - want_jaw).max() < 1e-3, flags
        assert np.abs(np.array(got["browDownLeft"]["at"]) - want_brow).max() < 1e-3, flags


def test_the_fbx_written_through_blender_carries_the_curves(keyed, tmp_path):
    folder, tracks = keyed
    out = tmp_path / "face.fbx"
    _anim(folder, out, EXERTION_BLENDER=BLENDER)
    frames = np.arange(0, 61)
    got = _blender_curves(out, frames)
    t_mo, v_mo, _ = tracks["mouth_open"]
    want = sample(t_mo, v_mo, frames / 30.0, "monotone")
    assert got["jawOpen"]["keys"] >= 60                 # baked on every frame
    assert np.abs(np.array(got["jawOpen"]["at"]) - want).max() < 1e-3


TEXTURES = """
import json, os, sys, bpy
path = sys.argv[-1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 30, 1.0
bpy.ops.import_scene.fbx(filepath=path, anim_offset=0.0)
images = [{"name": im.name, "size": list(im.size), "packed": im.packed_file is not None}
          for im in bpy.data.images if im.source == "FILE"]
used = sorted({n.image.name for m in bpy.data.materials if m.node_tree
               for n in m.node_tree.nodes if n.type == "TEX_IMAGE" and n.image})
first = {o.name: o.data.shape_keys.animation_data.action.frame_range[0]
         for o in bpy.data.objects if o.type == "MESH" and o.data.shape_keys
         and o.data.shape_keys.animation_data and o.data.shape_keys.animation_data.action}
print("RESULT" + json.dumps({"images": images, "used": used, "first": first}))
sys.stdout.flush()
os._exit(0)
"""


def test_a_textured_head_comes_into_blender_textured_from_the_fbx(keyed, tmp_path):
    """Its textures embedded (Blender sees each at its size, packed), no path of
    the exporting run in the file, and 0 s at frame 0 as in the .anim."""
    from PIL import Image

    from conftest import shared

    folder, tracks = keyed
    head = shared("head/rocketbox-style-asian-f1.glb")
    out = tmp_path / "face.fbx"
    _anim(folder, out, "--head", str(head), EXERTION_BLENDER=BLENDER, TMPDIR=str(tmp_path))
    raw = out.read_bytes()
    assert str(tmp_path).encode() not in raw and b"/tmp" not in raw
    script = tmp_path / "read.py"
    script.write_text(TEXTURES)
    r = subprocess.run([BLENDER, str(script), str(out)], capture_output=True, text=True,
                       timeout=600)
    line = next((x for x in r.stdout.splitlines() if x.startswith("RESULT")), None)
    assert line, r.stderr[-2000:]
    got = json.loads(line[6:])
    gl = pygltflib.GLTF2().load(str(head))
    views = [gl.bufferViews[im.bufferView] for im in gl.images]
    sizes = sorted(list(Image.open(io.BytesIO(gl.binary_blob()[
        v.byteOffset or 0:(v.byteOffset or 0) + v.byteLength])).size) for v in views)
    assert sorted(i["size"] for i in got["images"]) == sizes
    assert all(i["packed"] for i in got["images"]) and got["used"]
    start = min(tr[0][0] for tr in tracks.values() if len(tr[0]))
    assert got["first"] and set(got["first"].values()) == {round(start * 30)}


RIG = """
import json, os, sys, bpy
path, frames = sys.argv[-2], json.loads(sys.argv[-1])
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 30, 1.0
if path.endswith(".fbx"):
    bpy.ops.import_scene.fbx(filepath=path, anim_offset=0.0)
else:
    bpy.ops.import_scene.gltf(filepath=path)
meshes = {}
shapes = {b.custom_shape for a in bpy.data.objects if a.type == "ARMATURE" for b in a.pose.bones}
for o in bpy.data.objects:     # by mesh name: an animated skinned node's object is renamed
    if o.type != "MESH" or o in shapes:   # (its node becomes an empty parent); bone shapes
        continue                          # are the importer's, not the file's
    sk = o.data.shape_keys
    action = sk.animation_data.action if sk and sk.animation_data else None
    curves = {fc.data_path.split('"')[1]: [fc.evaluate(f) for f in frames]
              for fc in (action.fcurves if action else [])}
    meshes[o.data.name] = {"skinned": any(m.type == "ARMATURE" and m.object for m in o.modifiers),
                      "groups": len(o.vertex_groups),
                      "targets": len(sk.key_blocks) - 1 if sk else 0, "curves": curves}
bones = sum(len(a.data.bones) for a in bpy.data.objects if a.type == "ARMATURE")
print("RESULT" + json.dumps({"meshes": meshes, "bones": bones}))
sys.stdout.flush()
os._exit(0)
"""


@pytest.mark.parametrize("suffix", [".glb", ".fbx"])
def test_blender_plays_the_animation_on_the_users_own_rig(keyed, tmp_path, suffix):
    """The Rocketbox-style avatar (7 skinned meshes, 65 + 31 targets on two
    of them) comes into Blender as it went out: every mesh skinned to its
    armature, every target a shape key, the driven ones keyed with the curve."""
    from exertion.cli.anim import target_weights
    from exertion.keyframes import combine, hermite
    from exertion.track import Track
    from exertion.viewer.load import open_head
    from conftest import shared

    folder, tracks = keyed
    src = shared("head/rocketbox-style-asian-f1.glb")
    out = tmp_path / f"rig{suffix}"
    _anim(folder, out, "--head", str(src), "--every-frame", EXERTION_BLENDER=BLENDER)
    head = open_head(src)
    want = combine({c: Track(*tr) for c, tr in tracks.items()}, target_weights(head), 30.0)
    frames = np.arange(round(want.times[0] * 30), round(want.times[-1] * 30) + 1)
    script = tmp_path / "rig.py"
    script.write_text(RIG)
    r = subprocess.run([BLENDER, str(script), str(out), json.dumps(frames.tolist())],
                       capture_output=True, text=True, timeout=600)
    line = next((x for x in r.stdout.splitlines() if x.startswith("RESULT")), None)
    assert line, r.stderr[-2000:]
    got = json.loads(line[6:])
    gl = pygltflib.GLTF2().load(str(src))
    named = {gl.meshes[n.mesh].name: n for n in gl.nodes if n.mesh is not None}
    assert set(got["meshes"]) == set(named) and len(named) == 7
    assert got["bones"] >= len(gl.skins[0].joints)
    for name, m in got["meshes"].items():
        assert m["skinned"] and m["groups"] > 0, name
        assert m["targets"] == len(gl.meshes[named[name].mesh].primitives[0].targets or [])
    assert sorted(m["targets"] for m in got["meshes"].values() if m["targets"]) == [31, 65]
    keyed_curves = {k: v for m in got["meshes"].values() for k, v in m["curves"].items()}
    assert set(want.values) <= set(keyed_curves)
    for name in want.values:
        truth = hermite(want, name, frames / 30.0)
        assert np.abs(np.array(keyed_curves[name]) - truth).max() < 1e-3, name


USERS_FBX = """
import os, sys, bpy
glb, fbx = sys.argv[-2], sys.argv[-1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=glb, disable_bone_shape=True)
for o in bpy.data.objects:
    if o.type == "MESH" and o.data.shape_keys:
        o.data.shape_keys.animation_data_clear()
hat = bpy.data.objects.new("Prop_Hat", None)       # something only the user's file has
bpy.context.scene.collection.objects.link(hat)
bpy.ops.export_scene.fbx(filepath=fbx, add_leaf_bones=False, bake_anim=False)
sys.stdout.flush()
os._exit(0)
"""


def test_a_users_fbx_character_gets_the_animation_in_its_own_file(keyed, tmp_path,
                                                                   monkeypatch):
    """An FBX character (the Rocketbox-style avatar as an artist's tool would
    export it, with a prop of its own) as --head: the FBX written is that
    file with shape-key actions added."""
    from exertion.cli.anim import target_weights
    from exertion.keyframes import combine, hermite
    from exertion.track import Track
    from exertion.viewer.load import open_head
    from conftest import shared

    folder, tracks = keyed
    whole = tmp_path / "whole.glb"
    _anim(folder, whole, "--head", str(shared("head/rocketbox-style-asian-f1.glb")))
    users = tmp_path / "character.fbx"
    script = tmp_path / "make.py"
    script.write_text(USERS_FBX)
    r = subprocess.run([BLENDER, str(script), str(whole), str(users)], capture_output=True,
                       text=True, timeout=600)
    assert users.is_file(), r.stderr[-2000:]
    out = tmp_path / "animated.fbx"
    _anim(folder, out, "--head", str(users), EXERTION_BLENDER=BLENDER)
    monkeypatch.setenv("EXERTION_BLENDER", BLENDER)
    head = open_head(users)
    want = combine({c: Track(*tr) for c, tr in tracks.items()}, target_weights(head), 30.0)
    frames = np.arange(round(want.times[0] * 30), round(want.times[-1] * 30) + 1)
    script.write_text(RIG.replace("bones = ", "hat = 'Prop_Hat' in bpy.data.objects\nbones = ")
                      .replace('"bones": bones', '"bones": bones, "hat": hat'))
    got = []
    for path in (users, out):
        r = subprocess.run([BLENDER, str(script), str(path), json.dumps(frames.tolist())],
                           capture_output=True, text=True, timeout=600)
        line = next((x for x in r.stdout.splitlines() if x.startswith("RESULT")), None)
        assert line, r.stderr[-2000:]
        got.append(json.loads(line[6:]))
    before, after = got
    assert after["hat"] and after["bones"] == before["bones"] > 0
    assert {k: (m["skinned"], m["groups"], m["targets"]) for k, m in after["meshes"].items()} \
        == {k: (m["skinned"], m["groups"], m["targets"]) for k, m in before["meshes"].items()}
    assert not any(m["curves"] for m in before["meshes"].values())
    curves = {k: v for m in after["meshes"].values() for k, v in m["curves"].items()}
    assert set(want.values) <= set(curves)
    for name in want.values:
        truth = hermite(want, name, frames / 30.0)
        assert np.abs(np.array(curves[name]) - truth).max() < 1e-3, name


def test_an_fbx_head_blender_cannot_read_is_one_line_naming_it(keyed, tmp_path):
    bad = tmp_path / "broken.fbx"
    bad.write_bytes(b"Kaydara FBX Binary  \x00\x1a\x00" + bytes(range(256)) * 4)
    r = subprocess.run([sys.executable, "-m", "exertion", "anim", str(keyed[0]), "-o",
                        str(tmp_path / "x.glb"), "--head", str(bad)], capture_output=True,
                       text=True, timeout=600, env={**os.environ, "EXERTION_BLENDER": BLENDER})
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "broken.fbx" in r.stderr
    assert not (tmp_path / "x.glb").exists()


@pytest.mark.skipif(shutil.which("assimp") is None, reason="no assimp (Debian's assimp-utils; "
                                                           ".ci/run installs it)")
def test_assimp_reads_the_fbx_with_its_meshes_and_textures_embedded(keyed, tmp_path):
    """Open Asset Import's own reader (what many engines and converters use):
    every mesh of the rig, both textures embedded, named beside the file."""
    from conftest import shared

    folder, _ = keyed
    out = tmp_path / "rig.fbx"
    _anim(folder, out, "--head", str(shared("head/rocketbox-style-asian-f1.glb")),
          EXERTION_BLENDER=BLENDER)
    r = subprocess.run(["assimp", "info", str(out)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-500:]
    info = dict(line.split(":", 1) for line in r.stdout.splitlines()
                if ":" in line and not line.startswith(" "))
    assert int(info["Textures (embed.)"]) == 2 and int(info["Animations"]) == 1
    meshes = r.stdout.split("Meshes:  (name)")[1].split("\n\n")[0]
    names = {line.split("(")[1].split(")")[0] for line in meshes.splitlines()[1:]}
    assert names == {"H_DDS_HighRes", "h_L_eye", "h_L_gland", "h_R_eye", "h_R_gland",
                     "h_TeethDown", "h_TeethUp"}
    refs = r.stdout.split("Texture Refs:")[1].split("\n\n")[0].split()
    assert sorted(refs) == ["'rig.fbm/A_F_Casual_1_color.png'",
                            "'rig.fbm/A_F_Casual_1_high_nm.png'"]
