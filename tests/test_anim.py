"""``exertion anim``: keyed and predicted curves as animation files
(issue 17, part 4), checked by reading the files back, by the Khronos
validator where it is installed, and against the curves they came from."""

import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib as g
import pytest

from exertion.arkit import ALL
from exertion.interpolation import sample
from exertion.io.session_file import load_session
from exertion.io.store import AnnotationStore
from exertion.keyframes import combine, hermite
from exertion.track import Track
from conftest import ROOT, shared
from helpers import keyed_session, make_session

VALIDATOR = Path(os.environ.get("EXERTION_GLTF_VALIDATOR",
                                ROOT / ".ci" / "node" / "node_modules" / "gltf-validator"))


def run(*args, cwd=None):
    env = {k: v for k, v in os.environ.items() if k != "EXERTION_BLENDER"}
    return subprocess.run([sys.executable, "-m", "exertion", *map(str, args)],
                          capture_output=True, text=True, timeout=300, cwd=cwd, env=env)


def test_curves_keyed_apart_combine_exactly():
    a = Track([0, 1, 2.5, 4], [0, 0.8, 0.3, 0.9], "monotone")
    b = Track([0.5, 3], [0.2, 0.7], "linear")
    t = np.linspace(-1, 5, 3001)
    truth = sample(a.times, a.values, t, "monotone") + 0.5 * sample(b.times, b.values, t)
    ks = combine({"a": a, "b": b}, {"x": [("a", 1.0), ("b", 0.5)]})
    assert ks.interpolation == "CUBICSPLINE" and len(ks.times) == 6
    assert np.abs(hermite(ks, "x", t) - truth).max() < 1e-12
    lin = combine({"b": b, "c": Track([1, 2], [0.3, 0.1])}, {"y": [("b", 1), ("c", 2)]})
    assert lin.interpolation == "LINEAR" and lin.times.tolist() == [0.5, 1, 2, 3]
    step = Track([0, 2], [0.1, 0.9], "step")
    assert combine({"s": step}, {"s": [("s", 1)]}).interpolation == "STEP"
    mixed = combine({"s": step, "b": b}, {"z": [("s", 1), ("b", 1)]}, fps=30)
    frames = np.arange(0, 3.0001, 1 / 30)
    want = sample(step.times, step.values, frames, "step") + sample(b.times, b.values, frames)
    assert mixed.interpolation == "LINEAR" and "every frame" in mixed.note
    assert np.abs(hermite(mixed, "z", frames) - want).max() < 1e-12


@pytest.fixture(scope="module")
def keyed(tmp_path_factory):
    """A session keyed by one annotator: mouth_open monotone, brows linear."""
    return keyed_session(tmp_path_factory.mktemp("anim") / "s")


def _animation(path):
    """(times, interpolation, targetNames, values per key x target [x 3])."""
    gl = g.GLTF2().load(str(path))
    blob = gl.binary_blob()

    def acc(i):
        a = gl.accessors[i]
        v = gl.bufferViews[a.bufferView]
        return np.frombuffer(blob, np.float32, a.count * {"SCALAR": 1}[a.type],
                             v.byteOffset + (a.byteOffset or 0))
    s = gl.animations[0].samplers[0]
    names = gl.meshes[0].extras["targetNames"]
    return acc(s.input), s.interpolation, names, acc(s.output), gl


def _khronos(path):
    if not (VALIDATOR / "index.js").exists() or shutil.which("node") is None:
        pytest.skip(f"the Khronos glTF validator is not installed at {VALIDATOR} "
                    "(.ci/run installs it with npm)")
    script = ("const v=require(process.argv[1]);const fs=require('fs');"
              "v.validateBytes(new Uint8Array(fs.readFileSync(process.argv[2])),"
              "{maxIssues:0}).then(r=>console.log(JSON.stringify(r.issues)))"
              ".catch(e=>{console.error(String(e));process.exit(2)})")
    r = subprocess.run(["node", "-e", script, str(VALIDATOR), str(path)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_a_keyed_session_becomes_a_valid_animated_head(keyed, tmp_path, suffix):
    folder, tracks = keyed
    out = tmp_path / f"face{suffix}"
    r = run("anim", folder, "-o", out)
    assert r.returncode == 0, r.stderr
    assert "cubicspline" in r.stdout
    if suffix == ".glb":
        times, kind, names, values, _ = _animation(out)
        assert kind == "CUBICSPLINE" and len(names) == 52      # the head's every target
        v = values.reshape(len(times), 3, len(names))[:, 1, :]
        want_t = np.unique(np.concatenate([tracks[c].times for c in ("mouth_open", "brows")]))
        assert np.allclose(times, want_t)
        jaw = v[:, names.index("jawOpen")]
        mo = tracks["mouth_open"]
        assert np.allclose(jaw, sample(mo.times, mo.values, want_t, "monotone"), atol=1e-6)
        brow = v[:, names.index("browDownLeft")]
        assert np.allclose(brow, np.interp(want_t, tracks["brows"].times,
                                           tracks["brows"].values), atol=1e-6)
    issues = _khronos(out)          # last: it skips where the validator is not installed
    assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), issues["messages"][:5]


def _accessor(gl, i):
    """An accessor's floats as pygltflib's file holds them (dense, float32)."""
    a = gl.accessors[i]
    v = gl.bufferViews[a.bufferView]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[a.type]
    return np.frombuffer(gl.binary_blob(), np.float32, a.count * width,
                         (v.byteOffset or 0) + (a.byteOffset or 0))


def _json(path):
    gl = g.GLTF2().load(str(path))
    return json.loads(gl.to_json()), gl


def test_the_users_avatar_comes_back_whole_with_the_animation_on_its_own_meshes(keyed,
                                                                                 tmp_path):
    """Rocketbox-style: 121 nodes, 7 skinned meshes, 96 targets; all of it in
    the output, names kept, and the animation drives its own meshes."""
    from exertion.cli.anim import target_weights
    from exertion.viewer.load import open_head

    folder, tracks = keyed
    src = shared("head/rocketbox-style-asian-f1.glb")
    out = tmp_path / "rb.glb"
    r = run("anim", folder, "-o", out, "--head", src, "--every-frame")
    assert r.returncode == 0, r.stderr
    before, _ = _json(src)
    after, gl = _json(out)
    for key in ("scene", "scenes", "nodes", "meshes", "skins", "materials", "textures",
                "samplers", "asset"):
        assert after.get(key) == before.get(key), key
    # its meshopt-compressed views come out decoded (Blender 4.2 reads no meshopt)
    assert after["extensionsUsed"] == [e for e in before["extensionsUsed"]
                                       if e != "EXT_meshopt_compression"]
    assert not any("extensions" in v for v in after["bufferViews"])
    assert len(after["images"]) == len(before["images"]) == 2
    assert sum(len(p.get("targets", [])) for m in after["meshes"]
               for p in m["primitives"][:1]) == 96
    anim = after["animations"][-1]
    head = open_head(src)
    want = combine(tracks, {t: e for t, e in target_weights(head).items()}, 30.0)
    frames = np.arange(round(want.times[-1] * 30) + 1) / 30.0 + want.times[0]
    driven = set()
    for ch in anim["channels"]:
        node = after["nodes"][ch["target"]["node"]]
        mesh = after["meshes"][node["mesh"]]
        names = mesh["extras"]["targetNames"]
        s = anim["samplers"][ch["sampler"]]
        times = _accessor(gl, s["input"])
        w = _accessor(gl, s["output"]).reshape(len(times), len(names))
        assert ch["target"]["path"] == "weights" and s["interpolation"] == "LINEAR"
        for i, name in enumerate(names):
            if name in want.values:
                driven.add(name)
                assert np.allclose(w[:, i], hermite(want, name, times), atol=1e-6), name
            else:
                assert not np.any(w[:, i]), name         # held at its rest weight
    assert driven == set(want.values) and {"h_expressions.MouthOpen_h",
                                           "t_MouthOpen_h"} <= driven
    assert len(times) >= len(frames) - 1
    import trimesh                  # another reader: every mesh of the rig, by its name
    scene = trimesh.load(out, force="scene")
    assert sorted(scene.geometry) == sorted(m["name"] for m in before["meshes"])
    # The validator's warnings on the user's own asset (its skinned nodes carry
    # a scale, its normal-mapped materials no tangents) are the user's to keep:
    # the output adds no error and no warning the source does not have.
    issues, own = _khronos(out), _khronos(src)
    assert issues["numErrors"] == 0, issues["messages"][:5]
    added = _warnings(issues) - _warnings(own)
    assert not added, sorted(added)[:5]


def _warnings(issues):
    return {(m["code"], m.get("pointer")) for m in issues["messages"] if m["severity"] <= 1}


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_an_avatar_with_files_beside_it_comes_out_standing_alone(keyed, tmp_path, suffix):
    """Khronos MorphStressTest: a .gltf with its .bin and PNGs beside it;
    the output embeds them, byte for byte."""
    folder = shared("head/khronos-morphstresstest")
    out = tmp_path / ("moved" + suffix)
    r = run("anim", keyed[0], "-o", out, "--head", folder / "MorphStressTest.gltf")
    assert r.returncode == 0, r.stderr
    text = out.read_bytes()
    assert b"MorphStressTest.bin" not in text and b".png" not in text
    src = json.loads((folder / "MorphStressTest.gltf").read_text())
    gl = g.GLTF2().load(str(out))
    if suffix == ".gltf":
        assert all(b.uri.startswith("data:") for b in gl.buffers)
        gl.convert_buffers(g.BufferFormat.BINARYBLOB)
    for before, image in zip(src["images"], gl.images):
        v = gl.bufferViews[image.bufferView]
        raw = gl.binary_blob()[v.byteOffset:v.byteOffset + v.byteLength]
        assert raw == (folder / before["uri"]).read_bytes() and image.mimeType == "image/png"
    assert [m.name for m in gl.meshes] == [m.get("name") for m in src["meshes"]]
    pos = src["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    a = gl.accessors[pos]
    assert (a.count, a.min, a.max) == tuple(src["accessors"][pos][k]
                                            for k in ("count", "min", "max"))
    assert len(gl.animations) == len(src.get("animations", [])) + 1


@pytest.mark.parametrize("version", [0, 1])
def test_a_vrm_avatar_moves_the_targets_its_expressions_bind(keyed, tmp_path, version):
    from test_gltf import _vrm

    folder, tracks = keyed
    out = tmp_path / "avatar.glb"
    r = run("anim", folder, "-o", out, "--head", _vrm(tmp_path / "a.vrm", version),
            "--every-frame")
    assert r.returncode == 0, r.stderr
    after, gl = _json(out)
    assert ("VRM" if version == 0 else "VRMC_vrm") in after["extensions"]   # still a VRM
    s = after["animations"][0]["samplers"][0]
    times = _accessor(gl, s["input"])
    w = _accessor(gl, s["output"]).reshape(len(times), 2)
    mo = tracks["mouth_open"]
    assert np.allclose(w[:, 0], sample(mo.times, mo.values, times, "monotone"), atol=1e-6)
    assert not np.any(w[:, 1])                                  # blink: nothing keys it


def test_live_link_face_csv_rows_follow_the_curves(keyed, tmp_path):
    folder, tracks = keyed
    out = tmp_path / "take.csv"
    r = run("anim", folder, "-o", out, "--fps", 60)
    assert r.returncode == 0, r.stderr
    lines = out.read_text().splitlines()
    assert lines[0] == "Timecode,BlendShapeCount," + ",".join(ALL)
    rows = [line.split(",") for line in lines[1:]]
    assert all(len(row) == 2 + 61 and row[1] == "61" for row in rows)
    assert rows[0][0] == "00:00:00:00.000" and rows[60][0] == "00:00:01:00.000"
    assert rows[1][0] == "00:00:00:01.000" and rows[59][0] == "00:00:00:59.000"
    t = np.arange(len(rows)) / 60.0
    jaw = np.array([float(row[2 + ALL.index("JawOpen")]) for row in rows])
    mo = tracks["mouth_open"]
    assert np.allclose(jaw, sample(mo.times, mo.values, t, "monotone"), atol=1e-5)
    blink = {row[2 + ALL.index("EyeBlinkLeft")] for row in rows}
    assert blink == {"0"}


def _unreal_now(stamps):
    """Unreal 5's LiveLinkFaceImporterFactory: hh:mm:ss:frame.zzz, the rate 60
    when any frame field exceeds 30, else 30; time = h:m:s + frame / rate."""
    parts = [[float(x) for x in s.split(":")] for s in stamps]
    rate = 60 if any(p[3] > 30 for p in parts) else 30
    return np.array([p[0] * 3600 + p[1] * 60 + p[2] + p[3] / rate for p in parts])


def _at_sixty(stamps):
    """The older Unreal importer and Maya's Live Link CSV plug-in: the frame
    field is in sixtieths."""
    parts = [[float(x) for x in s.split(":")] for s in stamps]
    return np.array([p[0] * 3600 + p[1] * 60 + p[2] + p[3] / 60 for p in parts])


@pytest.mark.parametrize("fps", [24, 25, 29.97, 30, 60])
def test_live_link_face_csv_rows_land_at_their_times_in_every_importer(keyed, tmp_path, fps):
    out = tmp_path / "take.csv"
    assert run("anim", keyed[0], "-o", out, "--fps", fps).returncode == 0
    stamps = [line.split(",", 1)[0] for line in out.read_text().splitlines()[1:]]
    want = np.arange(len(stamps)) / fps
    assert len(stamps) > 2 * fps                      # long enough to drift if it would
    for placed in (_unreal_now(stamps), _at_sixty(stamps)):
        assert np.max(np.abs(placed - want)) < 1e-4    # a tenth of a millisecond; a frame is 17-42
    assert 30 < max(float(s.split(":")[3]) for s in stamps) < 60     # sixtieths


def test_maya_anim_keys_are_the_keys(keyed, tmp_path):
    folder, tracks = keyed
    out = tmp_path / "face.anim"
    r = run("anim", folder, "-o", out)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    assert "timeUnit ntsc;" in text
    block = text.split("anim jawOpen jawOpen blendShape1 0 0 ")[1].split("}")[0]
    keys = [line.split() for line in block.splitlines() if line.strip().endswith("1 1 0;")]
    frames = [float(k[0]) for k in keys]
    assert frames == [30 * t for t in tracks["mouth_open"].times]      # 0 s: frame 0, as FBX
    assert [float(k[1]) for k in keys] == pytest.approx(list(tracks["mouth_open"].values))
    assert all(k[2] == "auto" for k in keys)
    brow = text.split("anim browDownLeft browDownLeft blendShape1")[1].split("}")[0]
    assert "linear linear" in brow


def test_predicted_curves_become_files_too(tmp_path):
    t = np.arange(90) / 30.0
    mouth = 0.5 + 0.4 * np.sin(t)
    rows = ["time_s,frame,mouth_open,brows,hr,rcn"] + [
        f"{a:.6f},{i},{m:.6f},0.2,120,0.3" for i, (a, m) in enumerate(zip(t, mouth))]
    src = tmp_path / "curves.csv"
    src.write_text("\n".join(rows) + "\n")
    r = run("anim", src, "-o", tmp_path / "p.glb")
    assert r.returncode == 0, r.stderr
    times, kind, names, values, _ = _animation(tmp_path / "p.glb")
    assert kind == "LINEAR" and len(times) == 90 and "browDownLeft" in names
    assert np.allclose(values.reshape(90, -1)[:, names.index("jawOpen")], mouth, atol=1e-6)
    r = run("anim", src, "-o", tmp_path / "p.csv")
    assert r.returncode == 0 and len((tmp_path / "p.csv").read_text().splitlines()) == 91


def test_bad_sources_and_outputs_say_why_in_one_line(keyed, tmp_path):
    folder, _ = keyed
    cases = [] if shutil.which("blender") else [
        (["anim", folder, "-o", tmp_path / "x.fbx"], "needs Blender")]
    cases += [
        (["anim", folder, "-o", tmp_path / "x.glb", "--annotator", "nobody"], "no keys of"),
        (["anim", folder, "-o", tmp_path / "x.mp4"], "writes"),
        (["anim", folder, "-o", tmp_path / "x.anim", "--fps", 29], "Maya's .anim takes"),
        (["anim", tmp_path / "nothing.csv", "-o", tmp_path / "x.glb"], "nothing.csv"),
    ]
    (tmp_path / "nothing.csv").write_text("a,b\n1,2\n")
    for args, words in cases:
        r = run(*args)
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        assert words in r.stderr and "Traceback" not in r.stderr, r.stderr
    two = make_session(tmp_path / "two")
    for name in ("amy", "ben"):
        st = AnnotationStore.open(load_session(two), name, frame_rate=30, autosave_s=1e9)
        st.editor.set_key("brows", 1.0, 0.5)
        st.save()
        st.close()
    r = run("anim", two, "-o", tmp_path / "x.glb")
    assert r.returncode == 2 and "amy, ben" in r.stderr and "--annotator" in r.stderr
    assert not (tmp_path / "x.glb").exists()


@pytest.mark.skipif(shutil.which("blender") is not None, reason="a blender is on the PATH")
def test_an_fbx_head_without_blender_is_one_line_saying_what_it_needs(keyed, tmp_path):
    fbx = tmp_path / "character.fbx"
    fbx.write_bytes(b"Kaydara FBX Binary  \x00")
    r = run("anim", keyed[0], "-o", tmp_path / "x.glb", "--head", fbx)
    assert r.returncode == 2 and "FBX needs Blender" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_glb_chunks_are_aligned(keyed, tmp_path):
    out = tmp_path / "a.glb"
    assert run("anim", keyed[0], "-o", out).returncode == 0
    data = out.read_bytes()
    magic, version, length = struct.unpack("<4sII", data[:12])
    json_len, kind = struct.unpack("<I4s", data[12:20])
    assert (magic, version, length, kind) == (b"glTF", 2, len(data), b"JSON")
    assert json_len % 4 == 0 and data[20 + json_len + 4:20 + json_len + 8] == b"BIN\0"


def _curves(tmp_path, text, name="c.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("text,words", [
    ("time_s,brows\n0,0.1\n0.1,nan\n0.2,0.3\n", "brows, line 3: nan is not a weight from 0 to 1"),
    ("time_s,brows\n0,0.1\n0.1,1.5\n", "brows, line 3: 1.5 is not a weight"),
    ("time_s,brows\n-5,0.1\n0.1,0.2\n", "time_s, line 2: -5 is not a time from 0"),
    ("time_s,brows\n0,0.1\n0.000000001,0.2\n", "at most 1000 rows a second"),
    ("time_s,brows\n0,0.1\n10000000,0.2\n", "is not a time from 0 to 86400 s"),
    ("time_s,brows\n0,0.1\n0,0.2\n", "not after the one before"),
    ('{"frames": {"time_s": [0, 1], "brows": [0.1, NaN]}}', "brows, frame 1"),
    ("[" * 100000 + "]" * 100000, "not a curves file"),
])
def test_a_bad_curves_file_is_one_line_naming_what_and_where(tmp_path, text, words):
    name = "c.json" if text.startswith(("{", "[")) else "c.csv"
    r = run("anim", _curves(tmp_path, text, name), "-o", tmp_path / "out.csv")
    assert r.returncode == 2, r.stderr
    assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "out.csv").exists()


def test_unknown_columns_are_left_out_and_said(tmp_path):
    p = _curves(tmp_path, "time_s,brows,my_notes\n0,0.1,7\n0.5,0.2,8\n")
    r = run("anim", p, "-o", tmp_path / "out.csv")
    assert r.returncode == 0, r.stderr
    assert "my_notes left out: not a channel exertion knows" in r.stderr + r.stdout


def test_predicts_own_long_take_at_120_fps_comes_back_exactly(tmp_path):
    """predict -> anim: times at full precision, so a 120 fps take longer
    than 100 s keeps 120 fps and no repeated times."""
    from conftest import shared

    bvh = shared("motion/cmu-01_01-jumps.bvh")
    r = run("predict", bvh, "--age", "30", "--sex", "m", "--height", "1.78", "--weight", "75",
            "--training-level", "5", "--repeat", "6", "-o", tmp_path / "curves.csv")
    assert r.returncode == 0, r.stderr
    import pandas as pd

    t = pd.read_csv(tmp_path / "curves.csv")["time_s"].to_numpy()
    assert t[-1] > 100 and np.all(np.diff(t) > 0)
    assert np.allclose(np.diff(t), 1 / 120, atol=1e-9)
    r = run("anim", tmp_path / "curves.csv", "-o", tmp_path / "take.csv")
    assert r.returncode == 0, r.stderr
    assert "at 120 fps" in r.stdout, r.stdout
