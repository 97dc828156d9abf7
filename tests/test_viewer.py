import subprocess
import sys

import numpy as np
import pytest

from exertion.viewer.head import HeadError, canonical
from exertion.viewer.procedural import Identity, build_head
from exertion.viewer.render import HeadRenderer
from conftest import shared


@pytest.fixture(scope="module")
def head():
    return build_head()


@pytest.fixture(scope="module")
def renderer(head):
    r = HeadRenderer(head, 256, 256)
    yield r
    r.close()


def _skin(head):
    return next(p for p in head.parts if p.name == "skin")


def test_default_head_has_the_arkit_targets_and_mapping(head):
    for t in ("jawOpen", "mouthStretch_L", "mouthStretch_R", "eyeSquint_L", "eyeSquint_R",
              "browDown_L", "browDown_R"):
        assert t in head.target_names
    assert head.mapping["mouth_open"] == [("jawOpen", 1.0)]
    assert {t for t, _ in head.mapping["brows"]} == {"browDown_L", "browDown_R"}


def test_each_channel_deforms_its_own_region_the_right_way(head):
    skin = _skin(head)
    v0 = skin.vertices
    y_mouth = v0[:, 1][np.argmax(v0[:, 2] * (v0[:, 1] < -0.03))]

    def moved(channel):
        v = skin.deform(head.target_weights({channel: 1.0}))
        return v - v0, np.linalg.norm(v - v0, axis=1) > 5e-4

    d, m = moved("mouth_open")
    assert np.median(v0[m, 1]) < y_mouth and d[m, 1].mean() < -0.003  # lower face goes down
    d, m = moved("mouth_stretch")
    right = m & (v0[:, 0] > 0.01)
    assert d[right, 0].mean() > 0  # the corners are pulled outward
    assert np.abs(v0[m, 1] - y_mouth).max() < 0.06
    d, m = moved("brows")
    assert v0[m, 1].mean() > 0.0 and d[m, 1].mean() < 0  # above the eyes, downward
    d, m = moved("eye_squint")
    assert 0.0 < np.median(v0[m, 1]) + 0.03 < 0.08  # around the eyes and cheeks
    regions = {c: moved(c)[1] for c in ("mouth_open", "mouth_stretch", "brows", "eye_squint")}
    assert (regions["brows"] & regions["mouth_open"]).sum() == 0


def test_the_jaw_moves_the_lower_teeth_too(head):
    lower = next(p for p in head.parts if p.name == "teeth_lower")
    upper = next(p for p in head.parts if p.name == "teeth_upper")
    w = head.target_weights({"mouth_open": 1})
    assert np.abs(lower.deform(w) - lower.vertices).max() > 0.005
    assert np.array_equal(upper.deform(w), upper.vertices)


def _region_change(a, b):
    diff = np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > 30
    ys, xs = np.nonzero(diff)
    return diff.sum(), (ys.mean() / a.shape[0] if len(ys) else None)


def test_render_shows_each_channel_where_it_belongs(renderer):
    rest = renderer.render({})
    assert rest.shape == (256, 256, 3) and rest.dtype == np.uint8
    assert rest.std() > 20  # a face, not a blank frame
    changes = {}
    for ch in ("mouth_open", "mouth_stretch", "eye_squint", "brows"):
        img = renderer.render({ch: 1.0})
        changes[ch] = _region_change(rest, img)
        assert changes[ch][0] > 40, ch
    assert changes["mouth_open"][1] > changes["eye_squint"][1] > changes["brows"][1] - 0.05
    assert changes["brows"][1] < 0.5 < changes["mouth_open"][1]
    again = renderer.render({})
    assert np.array_equal(again, rest)


def test_pose_updates_do_not_rebuild_the_scene(renderer):
    renderer.render({})
    vaos = [prim._vaid for _, prim, _ in renderer._prims]
    nodes = len(renderer.scene.nodes)
    for v in np.linspace(0, 1, 5):
        renderer.render({"mouth_open": v, "brows": 1 - v})
    assert [prim._vaid for _, prim, _ in renderer._prims] == vaos
    assert len(renderer.scene.nodes) == nodes


POSES = [{"mouth_open": 0.9, "mouth_stretch": 0.3}, {"eye_squint": 1.0, "brows": 0.6},
         {"mouth_open": 0.4, "mouth_stretch": 1.0, "eye_squint": 0.2, "brows": 1.0}]


def test_gpu_morphing_draws_what_numpy_deforming_draws(head):
    """The vertex shader blends the same deltas the numpy path adds: the
    images agree (a few edge pixels may round differently)."""
    with HeadRenderer(head, 192, 192, light_triangles=None) as gpu, \
            HeadRenderer(head, 192, 192, gpu_morph=False, light_triangles=None) as cpu:
        gpu.render({})
        assert gpu.gpu_morph and gpu._morphs           # really on the GPU side here
        rest = gpu.render({}).copy()
        for pose in POSES:
            a, b = gpu.render(pose).astype(int), cpu.render(pose).astype(int)
            assert np.abs(a - rest).max() > 40                # the pose shows
            assert (np.abs(a - b) > 8).mean() < 0.002, pose
        # the vertex buffer still holds the rest pose: nothing was uploaded
        assert not gpu._deformed


def _many_target_head(n_targets):
    """A head with more targets than the shader blends at once (a bump each)."""
    from exertion.viewer.head import Head, Part

    base = build_head()
    skin = _skin(base)
    rng = np.random.default_rng(3)
    targets = {f"t{i}": (rng.normal(0, 0.0004, skin.vertices.shape)).astype(np.float32)
               for i in range(n_targets)}
    targets["jawOpen"] = skin.targets["jawOpen"]
    part = Part("skin", skin.vertices, skin.faces, skin.colours, targets=targets)
    mapping = {"mouth_open": [("jawOpen", 1.0)] + [(f"t{i}", 1.0) for i in range(n_targets)]}
    return Head([part], mapping, name="many")


def test_a_pose_with_more_targets_than_the_shader_holds_is_deformed_in_numpy():
    from exertion.viewer.morph import MAX_ACTIVE

    head = _many_target_head(MAX_ACTIVE + 6)
    with HeadRenderer(head, 128, 128, light_triangles=None) as gpu, \
            HeadRenderer(head, 128, 128, gpu_morph=False, light_triangles=None) as cpu:
        rest = gpu.render({}).copy()
        a = gpu.render({"mouth_open": 1.0}).astype(int)
        assert gpu._deformed                              # this pose went through numpy
        assert (np.abs(a - cpu.render({"mouth_open": 1.0}).astype(int)) > 8).mean() < 0.002
        # and back to the shader: the buffer returns to the rest pose
        assert np.array_equal(gpu.render({}), rest) and not gpu._deformed


def test_the_light_mesh_keeps_original_vertices_and_follows_the_pose(head):
    from exertion.viewer.lod import light_faces

    skin = _skin(head)
    faces = light_faces(skin.faces, skin.vertices, len(skin.faces) // 3)
    assert faces is not None and len(faces) <= len(skin.faces) // 3 * 1.05
    assert faces.max() < len(skin.vertices)       # indices into the same vertices
    assert light_faces(skin.faces, skin.vertices, len(skin.faces)) is None
    with HeadRenderer(head, 192, 192, light_triangles=len(skin.faces) // 3) as r:
        full_rest = r.render({}).copy()
        full_open = r.render({"mouth_open": 1.0}).copy()
        r.set_detail("light")
        assert r._meshes["light"] != r._meshes["full"]
        light_open = r.render().astype(int)
        # the same pose, drawn lighter: close to the full mesh, far from rest
        near = np.abs(light_open - full_open.astype(int)).mean()
        far = np.abs(light_open - full_rest.astype(int)).mean()
        assert near < far / 3, (near, far)
        r.set_detail("full")
        assert np.array_equal(r.render(), full_open)
        with pytest.raises(ValueError):
            r.set_detail("medium")
    # a smaller picture while moving, when asked (the annotator scales it up)
    with HeadRenderer(head, 192, 192, light_scale=0.5) as r:
        assert r.render({}).shape == (192, 192, 3)
        r.set_detail("light")
        small = r.render({"mouth_open": 1.0})
        assert small.shape == (96, 96, 3) and small.std() > 20
        r.set_detail("full")
        assert r.render().shape == (192, 192, 3)
        r.set_light_scale(0.75)                 # takes effect when drawn light
        assert r.render().shape == (192, 192, 3)
        r.set_detail("light")
        assert r.render().shape == (144, 144, 3)
        r.set_light_scale(0.25)                 # and at once while light
        assert r.render().shape == (48, 48, 3)


def test_the_light_budget_keeps_small_parts_whole():
    from exertion.viewer.lod import budgets

    # the built-in head: skin, and eyes, teeth and tongue in one group
    assert budgets([9388, 920], 5000) == [4080, 920]
    assert budgets([9388, 920], 20000) == [9388, 920]          # within it: all whole
    # small parts that would take most of the budget share it as the rest do
    assert budgets([6000, 1900, 1900], 3000) == [1836, 581, 581]


def test_parts_drawn_together_are_simplified_by_their_own_budgets(head):
    """The built-in head draws skin, eyes, teeth and tongue in one call: the
    small parts in that one index buffer stay whole, the skin is simplified."""
    from exertion.viewer.head import merge_parts
    from exertion.viewer.lod import light_parts

    skin, eye = _skin(head), next(p for p in head.parts if p.name == "eye_L")
    group = merge_parts([skin, eye])
    counts = [len(skin.faces), len(eye.faces)]
    light = light_parts(group.faces, counts, group.vertices, [counts[0] // 4, counts[1]])
    assert len(light) < counts[0] // 4 * 1.05 + counts[1]
    assert np.array_equal(light[-counts[1]:], group.faces[-counts[1]:])   # the eye whole
    assert light[:-counts[1]].max() < len(skin.vertices)                  # the rest: skin
    assert light_parts(group.faces, counts, group.vertices, counts) is None


def test_an_unchanged_pose_is_not_drawn_again(renderer):
    renderer.render({"brows": 0.3})
    calls = []
    inner = renderer.renderer.render
    renderer.renderer.render = lambda *a, **k: calls.append(1) or inner(*a, **k)
    try:
        renderer.render({"brows": 0.3})
        renderer.render()
        assert calls == []
        renderer.render({"brows": 0.4})
        assert calls == [1]
    finally:
        del renderer.renderer.render


def test_a_participant_identity_looks_different(head):
    other = build_head(Identity(skin=(0.5, 0.36, 0.28), jaw_width=1.1, face_length=0.95))
    with HeadRenderer(head, 128, 128) as a, HeadRenderer(other, 128, 128) as b:
        assert np.abs(a.render({}).astype(int) - b.render({}).astype(int)).mean() > 10


def test_target_names_compare_loosely():
    assert canonical("mouthStretchLeft") == canonical("mouthStretch_L") == canonical(
        "blendShape1.mouthStretch_L")
    assert canonical("browInnerUp") != canonical("browDown_R")


def test_ict_head_loads_maps_and_renders():
    from exertion.viewer.gltf import load_gltf

    h = load_gltf(shared("head/ict-face-arkit.glb"))
    assert h.vertex_count == 26719 and len(h.target_names) == 14
    assert h.mapping["mouth_open"] == [("jawOpen", 1.0)]
    assert ("cheekSquint_L", 0.5) in h.mapping["eye_squint"]
    with HeadRenderer(h, 200, 200) as r:
        rest, opened = r.render({}), r.render({"mouth_open": 1.0})
    n, y = _region_change(rest, opened)
    assert n > 200 and y > 0.5  # the mouth opens in the lower half


def _tiny_glb(path, names):
    """A one-triangle glTF with the given morph targets, written by pygltflib."""
    import pygltflib as g

    pos = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], np.float32)
    idx = np.array([0, 1, 2], np.uint32)
    deltas = [np.full((3, 3), 0.01 * (i + 1), np.float32) for i in range(len(names))]
    blob = pos.tobytes() + idx.tobytes() + b"".join(d.tobytes() for d in deltas)
    views = [g.BufferView(buffer=0, byteOffset=0, byteLength=36),
             g.BufferView(buffer=0, byteOffset=36, byteLength=12)]
    accs = [g.Accessor(bufferView=0, componentType=5126, count=3, type="VEC3",
                       min=[0, 0, 0], max=[0.1, 0.1, 0]),
            g.Accessor(bufferView=1, componentType=5125, count=3, type="SCALAR")]
    for i in range(len(names)):
        views.append(g.BufferView(buffer=0, byteOffset=48 + 36 * i, byteLength=36))
        accs.append(g.Accessor(bufferView=2 + i, componentType=5126, count=3, type="VEC3"))
    prim = g.Primitive(attributes=g.Attributes(POSITION=0), indices=1,
                       targets=[{"POSITION": 2 + i} for i in range(len(names))])
    gl = g.GLTF2(scenes=[g.Scene(nodes=[0])], nodes=[g.Node(mesh=0, name="face")],
                 meshes=[g.Mesh(primitives=[prim], extras={"targetNames": names})],
                 accessors=accs, bufferViews=views, buffers=[g.Buffer(byteLength=len(blob))])
    gl.set_binary_blob(blob)
    gl.save_binary(str(path))
    return path


def test_a_channel_the_head_lacks_is_reported_not_fatal(tmp_path):
    from exertion.viewer.gltf import load_gltf

    f = _tiny_glb(tmp_path / "h.glb", ["jawOpen", "eyeSquint_L", "eyeSquint_R", "browDown_L",
                                       "browDown_R"])
    h = load_gltf(f)
    assert h.unmapped == ["mouth_stretch"]
    assert h.mapping["mouth_open"] == [("jawOpen", 1.0)]
    report = h.mapping_report()
    assert "mouth_stretch: NOTHING FOUND" in report
    assert "mouth_open: ARKit" in report and "jawOpen x 1" in report
    mapping = tmp_path / "map.toml"
    mapping.write_text("[channels]\nmouth_open = { jawOpen = 1.0 }\n"
                       "mouth_stretch = { jawOpen = 0.3 }\n")
    h = load_gltf(f, mapping)
    assert h.mapping == {"mouth_open": [("jawOpen", 1.0)], "mouth_stretch": [("jawOpen", 0.3)]}
    mapping.write_text("[channels]\nbrows = { browRaise = 1.0 }\n")
    with pytest.raises(HeadError, match="no morph target 'browRaise'"):
        load_gltf(f, mapping)


def test_truncated_glb_is_a_clear_error(tmp_path):
    from exertion.viewer.gltf import load_gltf

    data = shared("head/ict-face-arkit.glb").read_bytes()
    cut = tmp_path / "cut.glb"
    cut.write_bytes(data[: len(data) // 3])
    with pytest.raises(HeadError, match="cut.glb"):
        load_gltf(cut)


def test_head_command_writes_a_preview(tmp_path):
    out = tmp_path / "p.png"
    r = subprocess.run([sys.executable, "-m", "exertion", "head", "--set", "mouth_open=0.8",
                        "--set", "brows=1", "--size", "128", "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    from PIL import Image

    img = np.asarray(Image.open(out))
    assert img.shape == (128, 128, 3) and img.std() > 20
    r = subprocess.run([sys.executable, "-m", "exertion", "head", "--set", "nose=1"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "unknown channel 'nose'" in r.stderr


def test_no_offscreen_opengl_is_one_line(tmp_path):
    """Without a usable GL platform (OSMesa is not installed here), `exertion
    head` says so in one line, no traceback."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYOPENGL_PLATFORM": "osmesa"}
    r = subprocess.run([sys.executable, "-m", "exertion", "head", "-o", str(tmp_path / "h.png")],
                       capture_output=True, text=True, env=env, timeout=120)
    if r.returncode == 0:      # a machine with OSMesa renders
        assert (tmp_path / "h.png").stat().st_size > 1000
        return
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1 and len(lines) == 1 and "Traceback" not in r.stderr
    assert lines[0].startswith(("error: cannot load pyrender/OpenGL",
                                "error: cannot open an offscreen OpenGL context"))


def test_the_depth_map_is_read_back_only_when_asked(head):
    """Images are read back without their depth map (it cost as much as the
    image); render_with_depth draws the pose again when its depth was not read."""
    with HeadRenderer(head, 96, 96) as r:
        img = r.render({"mouth_open": 0.5}).copy()
        assert r._last_depth is None
        again, depth = r.render_with_depth()
        assert np.array_equal(again, img)
        assert depth.shape == (96, 96) and depth[48, 48] > 0 and depth[0, 0] == 0
        # its depth: metres from the camera, as pyrender gives it
        assert abs(depth[48, 48] - r.camera_distance) < 0.1
        _, same = r.render_with_depth()
        assert same is depth                       # nothing changed: not drawn again
