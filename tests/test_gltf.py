"""Avatars as users bring them: textures, compressed and quantized
geometry, skins, VRM expressions, files from strangers (issue 19)."""

import base64
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pygltflib as g
import pytest
from hypothesis import given

from exertion.errors import ExertionError
from exertion.viewer.gltf import load_gltf
from exertion.viewer.head import HeadError
from exertion.viewer.load import open_head
from exertion.viewer.render import HeadRenderer
from conftest import SAMPLES, shared
from gltf_maker import FACES, JAW, QUAD, UV, Maker, image_bytes, textured_quad
from test_fuzz import FUZZ, mutated


def _render(head, size=96, **pose):
    with HeadRenderer(head, size, size, light_triangles=None) as r:
        return r.render(pose).astype(int)


def _where(img, colour):
    """Mask of pixels whose hue is ``colour`` (lit, so by channel ratios)."""
    r, gr, b = img[..., 0], img[..., 1], img[..., 2]
    top = np.maximum(np.maximum(r, gr), b)
    lit = top > 60
    low = 0.45 * top
    return lit & {
        "red": (r == top) & (gr < low) & (b < low),
        "green": (gr == top) & (r < low) & (b < low),
        "blue": (b == top) & (r < low) & (gr < low),
        "yellow": (r > 0.7 * top) & (gr > 0.7 * top) & (b < low),
    }[colour]


def _centre(mask):
    ys, xs = np.nonzero(mask)
    return xs.mean(), ys.mean()


def _quadrants_right(img, swapped=False):
    masks = {c: _where(img, c) for c in ("red", "green", "blue", "yellow")}
    for c, m in masks.items():
        assert m.mean() > 0.04, f"{c} covers {m.mean():.3f} of the image"
    red, green, blue = (_centre(masks[c]) for c in ("red", "green", "blue"))
    if swapped:        # offset by half in u: left and right change places
        red, green = green, red
    assert red[0] < green[0] and red[1] < blue[1]      # red top-left, blue below it


def test_a_textured_glb_shows_its_texture_colours_in_place(tmp_path):
    head = load_gltf(textured_quad(tmp_path / "t.glb"))
    assert head.parts[0].texture is not None
    _quadrants_right(_render(head))


def test_the_light_detail_is_lit_per_vertex_as_the_full_detail_per_pixel(tmp_path):
    """While the pose moves the lights are summed per vertex (VERTEX_LIT):
    a flat grey quad shades as it does lit per pixel, front and back (it is
    double-sided: seen from behind, its normal is reversed as per pixel)."""
    grey = image_bytes(np.full((2, 2, 3), 110, np.uint8))
    head = load_gltf(textured_quad(tmp_path / "q.glb", image=grey, normal=[0.0, 0.0, 1.0]))
    for turn in (0.0, 180.0):
        with HeadRenderer(head, 96, 96, turn_deg=turn) as r:
            full = r.render({}).astype(int)[30:66, 30:66]
            r.set_detail("light")
            light = r.render({}).astype(int)[30:66, 30:66]
            defines = {d for key in r._programs._program_cache for d in key[1:]}
        assert ("VERTEX_LIT", 1) in defines and ("TWO_SIDED", 1) in defines
        assert light.mean() > 60, turn
        assert np.abs(light - full).max() <= 3, (turn, np.abs(light - full).max())


def test_a_normal_map_shades_as_the_normals_it_encodes(tmp_path):
    """A normal map tilting the quad's normals up and to the left, towards
    the key light (tangent space: +x along u, +y up the image), shades it as
    the same tilt given as vertex normals does; tilted away, darker, again
    as vertex normals; a flat map changes nothing."""
    tilt = np.array([-0.5, 0.45, 0.0])
    tilt[2] = np.sqrt(1 - tilt @ tilt)
    grey = image_bytes(np.full((2, 2, 3), 110, np.uint8))      # no channel saturates

    def shade(name, **kw):
        head = load_gltf(textured_quad(tmp_path / f"{name}.glb", image=grey, **kw))
        with HeadRenderer(head, 96, 96, light_triangles=None) as r:
            return r.render({}).astype(int)[30:66, 30:66]

    def as_map(n):
        return image_bytes(np.full((4, 4, 3), np.round((n + 1) / 2 * 255), np.uint8))

    bumped = shade("bumped", normal_map=as_map(tilt))
    geometry = shade("geometry", normal=tilt)
    flat = shade("flat", normal_map=as_map(np.array([0.0, 0.0, 1.0])))
    plain = shade("plain")
    away = shade("away", normal_map=as_map(tilt * [-1, -1, 1]))
    assert bumped.mean() > plain.mean() + 4 > away.mean() + 30    # the map changes the shading
    assert np.abs(bumped - geometry).max() <= 3                   # ... as those normals would
    assert np.abs(away - shade("geometry2", normal=tilt * [-1, -1, 1])).max() <= 3
    assert np.abs(flat - plain).max() <= 2
    # and written back out, the tangents say the same: +u is +x, up the image is +y (w = 1)
    from exertion.viewer.gltf_write import tangents

    t = tangents(QUAD, np.tile([0.0, 0.0, 1.0], (4, 1)), UV, FACES)
    assert np.allclose(t, [[1, 0, 0, 1]] * 4)
    assert np.allclose(tangents(QUAD, np.tile([0.0, 0.0, 1.0], (4, 1)), UV * [1, -1] + [0, 1],
                                FACES)[:, 3], -1)          # the image flipped: the other side


@pytest.mark.parametrize("fmt, mime", [("JPEG", "image/jpeg"), ("WEBP", "image/webp")])
def test_jpeg_and_webp_images_decode(tmp_path, fmt, mime):
    big = np.repeat(np.repeat(np.array(
        [[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 0]]], np.uint8), 16, 0), 16, 1)
    f = textured_quad(tmp_path / "t.glb", image=image_bytes(big, fmt), mime=mime,
                      required=["EXT_texture_webp"] if fmt == "WEBP" else None)
    _quadrants_right(_render(load_gltf(f)))


def test_a_vroid_style_hair_keeps_its_colour_under_an_emissive_map(tmp_path):
    """VRoid's MToon materials come with an emissive factor of 1 and a mostly
    black emission map (WebP here, as optimised avatars carry): the hair is
    drawn in its base colour, not pure white; the glow is the map's."""
    brown = np.full((16, 16, 3), (167, 138, 113), np.uint8)
    black = np.zeros((16, 16, 3), np.uint8)
    mtoon = {"VRMC_materials_mtoon": {"specVersion": "1.0", "shadeColorFactor": [0.6, 0.5, 0.4]}}
    hair = textured_quad(tmp_path / "hair.glb", image=image_bytes(brown, "WEBP"),
                         mime="image/webp", required=["EXT_texture_webp"], material_ext=mtoon,
                         glow=([1.0, 1.0, 1.0], image_bytes(black, "WEBP")))
    img = _render(load_gltf(hair))
    middle = img[img.shape[0] // 2 - 5: img.shape[0] // 2 + 5,
                 img.shape[1] // 2 - 5: img.shape[1] // 2 + 5].reshape(-1, 3).mean(0)
    assert middle.min() < 200 and middle[0] > middle[1] > middle[2] + 10, middle   # brown
    lit = _render(load_gltf(textured_quad(
        tmp_path / "lit.glb", image=image_bytes(brown, "WEBP"), mime="image/webp",
        required=["EXT_texture_webp"], glow=([1.0, 0.5, 0.0], image_bytes(
            np.full((16, 16, 3), 255, np.uint8), "WEBP")))))
    glowing = lit[lit.shape[0] // 2, lit.shape[1] // 2].astype(int)
    assert glowing[0] > middle[0] + 40 and glowing[2] < glowing[0] - 60   # a white map glows


def test_images_beside_a_gltf_and_in_data_uris(tmp_path):
    (tmp_path / "skin.png").write_bytes(image_bytes())
    _quadrants_right(_render(load_gltf(textured_quad(tmp_path / "a.gltf", image_uri="skin.png",
                                                     save_json=True))))
    uri = "data:image/png;base64," + base64.b64encode(image_bytes()).decode()
    _quadrants_right(_render(load_gltf(textured_quad(tmp_path / "b.gltf", image_uri=uri,
                                                     save_json=True))))


def test_khr_texture_transform_moves_the_texture(tmp_path):
    f = textured_quad(tmp_path / "t.glb", transform={"offset": [0.5, 0.0]},
                      sampler={"magFilter": 9728, "minFilter": 9728, "wrapS": 10497})
    _quadrants_right(_render(load_gltf(f)), swapped=True)


def test_alpha_mask_cuts_and_blend_shows_through(tmp_path):
    rgba = np.dstack([np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 0]]],
                               np.uint8), np.array([[255, 0], [255, 255]], np.uint8)])
    masked = load_gltf(textured_quad(tmp_path / "m.glb", image=image_bytes(rgba),
                                     alpha_mode="MASK", cutoff=0.5))
    assert masked.parts[0].alpha_mode == "MASK"
    img = _render(masked)
    assert _where(img, "red").mean() > 0.04 and _where(img, "green").mean() == 0
    opaque = _render(load_gltf(textured_quad(tmp_path / "o.glb", image=image_bytes(rgba))))
    assert _where(opaque, "green").mean() > 0.04       # OPAQUE ignores the alpha
    half = load_gltf(textured_quad(tmp_path / "b.glb", alpha_mode="BLEND",
                                   base=[1, 1, 1, 0.5]))
    blended = _render(half)
    red = _where(opaque, "red")
    # half the background shows through: darker and greyer than the opaque red
    assert blended[red, 0].mean() < opaque[red, 0].mean() - 20


def test_external_uris_outside_the_folder_are_refused(tmp_path):
    inner = tmp_path / "avatar"
    inner.mkdir()
    (tmp_path / "secret.bin").write_bytes(b"\0" * 4096)
    for uri in ("../secret.bin", "/etc/passwd", "../../../etc/passwd", "file:///etc/passwd",
                "http://example.com/x.bin", "%2e%2e/secret.bin"):
        f = textured_quad(inner / "h.gltf", buffer_uri=uri)
        with pytest.raises(HeadError, match="refused") as e:
            load_gltf(f)
        assert "\n" not in str(e.value) and str(f) in str(e.value)
    f = textured_quad(inner / "i.gltf", image_uri="../secret.png", save_json=True)
    with pytest.raises(HeadError, match="image 0 URI.*refused"):
        load_gltf(f)


def test_an_unsupported_required_extension_is_named(tmp_path):
    f = textured_quad(tmp_path / "b.glb", required=["KHR_texture_basisu"])
    with pytest.raises(HeadError, match="requires the glTF extension KHR_texture_basisu"):
        load_gltf(f)


def _one_primitive(path, attrs, indices, targets=(), names=(), node=None, extra=None,
                   maker=None):
    m = maker
    prim = g.Primitive(attributes=g.Attributes(**attrs), indices=indices,
                       targets=[{"POSITION": t} for t in targets])
    gl = m.gltf(scenes=[g.Scene(nodes=[0])], nodes=[node or g.Node(mesh=0)],
                meshes=[g.Mesh(primitives=[prim], extras={"targetNames": list(names)})],
                **(extra or {}))
    gl.save_binary(str(path))
    return path


@pytest.mark.parametrize("index_type", [np.uint8, np.uint16, np.uint32, None])
def test_index_sizes_and_unindexed(tmp_path, index_type):
    m = Maker()
    if index_type is None:
        pos = m.accessor(QUAD[FACES.ravel()], "VEC3")
        idx = None
    else:
        pos = m.accessor(QUAD, "VEC3")
        idx = m.accessor(FACES.ravel().astype(index_type), "SCALAR")
    h = load_gltf(_one_primitive(tmp_path / "q.glb", {"POSITION": pos}, idx, maker=m))
    p = h.parts[0]
    assert len(p.faces) == 2
    assert np.allclose(p.vertices[p.faces].reshape(-1, 3), QUAD[FACES.ravel()])


def test_quantized_positions_and_sparse_targets(tmp_path):
    """KHR_mesh_quantization: normalized int16 positions scaled by the node;
    a sparse target that moves two vertices."""
    m = Maker()
    q = np.round(QUAD / 0.1 * 32767).astype(np.int16)
    pos = m.accessor(q, "VEC3", normalized=True)
    idx = m.accessor(FACES.ravel().astype(np.uint16), "SCALAR")
    sidx = m.view(np.array([0, 1], np.uint32).tobytes())
    svals = m.view(np.array([[0, -0.5, 0], [0, -0.5, 0]], np.float32).tobytes())
    m.accessors.append(g.Accessor(componentType=5126, count=4, type="VEC3", sparse=g.Sparse(
        count=2, indices=g.AccessorSparseIndices(bufferView=sidx, componentType=5125),
        values=g.AccessorSparseValues(bufferView=svals))))
    node = g.Node(mesh=0, scale=[0.1, 0.1, 0.1])
    h = load_gltf(_one_primitive(tmp_path / "q.glb", {"POSITION": pos}, idx,
                                 targets=[len(m.accessors) - 1], names=["jawOpen"], node=node,
                                 maker=m, extra={"extensionsRequired": [
                                     "KHR_mesh_quantization"]}))
    p = h.parts[0]
    assert np.allclose(p.vertices, QUAD, atol=1e-5)
    d = p.targets["jawOpen"]
    assert np.allclose(d[:2, 1], -0.05) and np.allclose(d[2:], 0)     # scaled by the node


def test_meshopt_compressed_views_decode(tmp_path):
    import meshopt

    m = Maker()
    raw_pos = np.ascontiguousarray(np.hstack([QUAD, np.zeros((4, 1), np.float32)])[:, :3])
    enc_v = meshopt.encode_gltf_buffer(raw_pos.view(np.uint8).reshape(4, 12), "ATTRIBUTES")
    enc_i = meshopt.encode_gltf_buffer(FACES.ravel().astype(np.uint16), "TRIANGLES")
    blob_v = m.view(bytes(enc_v))
    blob_i = m.view(bytes(enc_i))
    # the compressed views' own buffer is the (empty) fallback buffer 1
    views = [g.BufferView(buffer=1, byteLength=48, byteStride=12, extensions={
        "EXT_meshopt_compression": {"buffer": 0, "byteOffset": m.views[blob_v].byteOffset,
                                    "byteLength": len(enc_v), "byteStride": 12, "count": 4,
                                    "mode": "ATTRIBUTES"}}),
        g.BufferView(buffer=1, byteOffset=48, byteLength=12, extensions={
            "EXT_meshopt_compression": {"buffer": 0, "byteOffset": m.views[blob_i].byteOffset,
                                        "byteLength": len(enc_i), "byteStride": 2, "count": 6,
                                        "mode": "TRIANGLES"}})]
    m.views += views
    m.accessors += [g.Accessor(bufferView=2, componentType=5126, count=4, type="VEC3"),
                    g.Accessor(bufferView=3, componentType=5123, count=6, type="SCALAR")]
    gl = m.gltf(scenes=[g.Scene(nodes=[0])], nodes=[g.Node(mesh=0)],
                meshes=[g.Mesh(primitives=[g.Primitive(attributes=g.Attributes(POSITION=0),
                                                       indices=1)])],
                extensionsRequired=["EXT_meshopt_compression"],
                extensionsUsed=["EXT_meshopt_compression"])
    gl.buffers.append(g.Buffer(byteLength=60, extensions={
        "EXT_meshopt_compression": {"fallback": True}}))
    gl.save_binary(str(tmp_path / "mo.glb"))
    p = load_gltf(tmp_path / "mo.glb").parts[0]
    assert np.allclose(p.vertices[p.faces].reshape(-1, 3), QUAD[FACES.ravel()])


def test_draco_compressed_primitives_decode(tmp_path):
    import DracoPy

    m = Maker()
    data = DracoPy.encode(QUAD, FACES, preserve_order=True)
    view = m.view(bytes(data))
    m.accessors += [g.Accessor(componentType=5126, count=4, type="VEC3"),
                    g.Accessor(componentType=5123, count=6, type="SCALAR")]
    prim = g.Primitive(attributes=g.Attributes(POSITION=0), indices=1, extensions={
        "KHR_draco_mesh_compression": {"bufferView": view, "attributes": {"POSITION": 0}}})
    gl = m.gltf(scenes=[g.Scene(nodes=[0])], nodes=[g.Node(mesh=0)],
                meshes=[g.Mesh(primitives=[prim])],
                extensionsRequired=["KHR_draco_mesh_compression"],
                extensionsUsed=["KHR_draco_mesh_compression"])
    gl.save_binary(str(tmp_path / "d.glb"))
    p = load_gltf(tmp_path / "d.glb").parts[0]
    tris = np.sort(p.vertices[p.faces].reshape(-1, 3).round(4), axis=0)
    assert np.allclose(tris, np.sort(QUAD[FACES.ravel()].round(4), axis=0), atol=1e-3)


def test_a_skinned_mesh_is_placed_by_its_joints(tmp_path):
    """Rest pose: the joint stands 1 m up with an identity inverse bind
    matrix, so the mesh (node transform ignored, as glTF says) is 1 m up."""
    m = Maker()
    pos = m.accessor(QUAD, "VEC3")
    idx = m.accessor(FACES.ravel().astype(np.uint16), "SCALAR")
    joints = m.accessor(np.zeros((4, 4), np.uint8), "VEC4")
    weights = m.accessor(np.tile(np.array([1, 0, 0, 0], np.float32), (4, 1)), "VEC4")
    ibm = m.accessor(np.eye(4, dtype=np.float32).ravel(), "MAT4")
    jaw = m.accessor(JAW, "VEC3")
    prim = g.Primitive(attributes=g.Attributes(POSITION=pos, JOINTS_0=joints,
                                               WEIGHTS_0=weights), indices=idx,
                       targets=[{"POSITION": jaw}])
    gl = m.gltf(scenes=[g.Scene(nodes=[0, 1])],
                nodes=[g.Node(mesh=0, skin=0, translation=[5, 5, 5]),
                       g.Node(name="neck", translation=[0, 1, 0], scale=[2, 2, 2])],
                skins=[g.Skin(joints=[1], inverseBindMatrices=ibm)],
                meshes=[g.Mesh(primitives=[prim], extras={"targetNames": ["jawOpen"]})])
    gl.save_binary(str(tmp_path / "s.glb"))
    p = load_gltf(tmp_path / "s.glb").parts[0]
    assert np.allclose(p.vertices, QUAD * 2 + [0, 1, 0], atol=1e-6)
    assert np.allclose(p.targets["jawOpen"], JAW * 2, atol=1e-6)      # deltas skinned too


def _vrm(path, version):
    m = Maker()
    pos = m.accessor(QUAD, "VEC3")
    idx = m.accessor(FACES.ravel().astype(np.uint16), "SCALAR")
    t_a = m.accessor(JAW, "VEC3")
    t_blink = m.accessor(np.tile([0, 0.002, 0], (4, 1)).astype(np.float32), "VEC3")
    prim = g.Primitive(attributes=g.Attributes(POSITION=pos), indices=idx,
                       targets=[{"POSITION": t_a}, {"POSITION": t_blink}])
    if version == 0:
        ext = {"VRM": {"blendShapeMaster": {"blendShapeGroups": [
            {"name": "A", "presetName": "a", "binds": [{"mesh": 0, "index": 0, "weight": 100}]},
            {"name": "Blink", "presetName": "blink",
             "binds": [{"mesh": 0, "index": 1, "weight": 50}]}]}}}
    else:
        ext = {"VRMC_vrm": {"specVersion": "1.0", "expressions": {"preset": {
            "aa": {"morphTargetBinds": [{"node": 0, "index": 0, "weight": 1.0}]},
            "blink": {"morphTargetBinds": [{"node": 0, "index": 1, "weight": 0.5}]}}}}}
    gl = m.gltf(scenes=[g.Scene(nodes=[0])], nodes=[g.Node(mesh=0)],
                meshes=[g.Mesh(primitives=[prim], extras={"targetNames": ["Fcl_MTH_A",
                                                                          "Fcl_EYE_Close"]})],
                extensions=ext, extensionsUsed=list(ext))
    gl.save_binary(str(path))
    return path


@pytest.mark.parametrize("version", [0, 1])
def test_vrm_expressions_drive_the_channels(tmp_path, version):
    h = open_head(_vrm(tmp_path / "avatar.vrm", version))
    mouth = "VRM:a" if version == 0 else "VRM:aa"
    assert h.mapping["mouth_open"] == [(mouth, 1.0)]
    assert np.allclose(h.parts[0].targets[mouth], JAW)
    assert np.allclose(h.parts[0].targets["VRM:blink"][:, 1], 0.001)       # weighted bind
    assert "VRM preset" in h.mapping_report()
    assert h.unmapped == ["mouth_stretch", "brows"]


def test_unnamed_targets_are_guessed_by_order_and_say_so():
    h = open_head(shared("head/khronos-morphstresstest/MorphStressTest.gltf"))
    assert [h.mapping[c] for c in ("mouth_open", "mouth_stretch")] == [
        [("Key 1", 1.0)], [("Key 2", 1.0)]]
    assert "guessed by order" in h.mapping_report()


def test_shared_textured_files_render_with_their_texture_colours():
    import colorsys

    stress = _render(open_head(shared("head/khronos-morphstresstest/MorphStressTest.gltf")),
                     256)
    # its colour swatches: eight saturated hues, where untextured it is one grey
    px = stress.reshape(-1, 3) / 255.0
    hsv = np.array([colorsys.rgb_to_hsv(*c) for c in px[px.max(axis=1) - px.min(axis=1) > 0.3]])
    bins = np.bincount((hsv[:, 0] * 12).astype(int) % 12, minlength=12)
    assert (bins > 15).sum() >= 6, bins
    rb = open_head(shared("head/rocketbox-style-asian-f1.glb"))
    img = _render(rb, 160)
    face = img[50:110, 50:110].reshape(-1, 3)
    r, gr, b = face.mean(axis=0)
    assert r > gr > b and r - b > 40          # skin, not the white of an untextured avatar
    assert face.std(axis=0).mean() > 8        # and texture detail (eyes, lips), not flat


@pytest.mark.parametrize("name", ["default", "head/ict-face-arkit.glb",
                                  "head/rocketbox-style-asian-f1.glb"])
def test_the_jaw_opens_the_mouth_on_every_head_that_has_one(name):
    h = open_head(None if name == "default" else shared(name))
    weights = h.target_weights({"mouth_open": 1.0})
    lo, hi = h.face_bounds()
    moved_down = 0
    for p in h.parts:
        d = p.deform(weights) - p.vertices
        if not np.any(d):
            continue
        big = np.linalg.norm(d, axis=1) > 0.02 * (hi[1] - lo[1])
        moved_down += int(big.sum())
        assert d[big, 1].mean() < 0                   # what moves goes down: the jaw
    assert moved_down > 20
    with HeadRenderer(h, 128, 128, light_triangles=None) as r:
        closed = r.render({}).astype(int)
        opened = r.render({"mouth_open": 1.0}).astype(int)
    assert np.abs(opened - closed).sum(axis=2).astype(bool).mean() > 0.01


def test_rocketbox_drives_head_and_teeth_together():
    h = open_head(shared("head/rocketbox-style-asian-f1.glb"))
    w = h.target_weights({"mouth_open": 1.0})
    moving = [p.name for p in h.parts if np.any(p.deform(w) != p.vertices)]
    assert any("TeethDown" in n for n in moving) and any("H_DDS" in n for n in moving)


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_the_gltf_loader_raises_only_its_own_errors(tmp_path, suffix):
    """Damaged GLB, and damaged JSON of a .gltf with its buffer in a data URI."""
    seed = textured_quad(tmp_path / f"seed{suffix}", save_json=suffix == ".gltf").read_bytes()
    d = Path(tempfile.mkdtemp())

    @FUZZ
    @given(mutated(seed))
    def run(data):
        p = d / f"h{suffix}"
        p.write_bytes(data)
        try:
            load_gltf(p)
        except ExertionError as e:
            assert "\n" not in str(e)
    try:
        run()
    finally:
        shutil.rmtree(d)


def test_json_fields_of_the_wrong_kind_raise_only_ours(tmp_path):
    base = json.loads(textured_quad(tmp_path / "seed.gltf", save_json=True).read_text())
    odd = [None, -1, 10 ** 12, "x", [], {}, 1.5, [1, 2]]
    paths = [("accessors", 0, "count"), ("accessors", 0, "bufferView"),
             ("accessors", 0, "componentType"), ("accessors", 0, "type"),
             ("bufferViews", 0, "byteOffset"), ("bufferViews", 0, "byteLength"),
             ("bufferViews", 0, "byteStride"), ("meshes", 0, "primitives"),
             ("nodes", 0, "mesh"), ("nodes", 0, "children"), ("nodes", 0, "matrix"),
             ("textures", 0, "source"), ("images", 0, "bufferView"), ("samplers", 0, "wrapS"),
             ("materials", 0, "pbrMetallicRoughness"), ("scenes", 0, "nodes"), ("scene",)]
    for path in paths:
        for value in odd:
            doc = json.loads(json.dumps(base))
            target = doc
            for key in path[:-1]:
                target = target[key]
            target[path[-1]] = value
            f = tmp_path / "odd.gltf"
            f.write_text(json.dumps(doc))
            try:
                load_gltf(f)
            except ExertionError as e:
                assert "\n" not in str(e), (path, value)


def test_the_mapping_report_command(tmp_path):
    import subprocess
    import sys

    f = textured_quad(tmp_path / "quad.glb")
    r = subprocess.run([sys.executable, "-m", "exertion", "head", str(f), "--mapping-report"],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "mouth_open: ARKit" in r.stdout and "jawOpen x 1" in r.stdout
    assert "brows: NOTHING FOUND" in r.stdout
    assert not (tmp_path / "preview.png").exists()              # a report renders nothing
    r = subprocess.run([sys.executable, "-m", "exertion", "head", str(tmp_path / "nope.vrm"),
                        "--mapping-report"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def test_sizes_are_checked_against_the_file_before_allocating(tmp_path):
    import tracemalloc

    m = Maker()
    pos = m.accessor(QUAD, "VEC3")
    idx = m.accessor(FACES.ravel().astype(np.uint16), "SCALAR")
    m.accessors[pos].count = 4_900_000                # claims far more than its 48 bytes
    f = _one_primitive(tmp_path / "big.glb", {"POSITION": pos}, idx, maker=m)
    tracemalloc.start()
    with pytest.raises(HeadError, match="reaches past the end"):
        load_gltf(f)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 20_000_000                          # not 4.9M x 3 x 8 bytes first
    # a compressed view claiming a size its bytes cannot decode to
    m = Maker()
    blob = m.view(b"\xa0" + b"\0" * 63)
    m.views.append(g.BufferView(buffer=0, byteLength=12 * 4 * 10 ** 6, extensions={
        "EXT_meshopt_compression": {"buffer": 0, "byteOffset": m.views[blob].byteOffset,
                                    "byteLength": 64, "byteStride": 12, "count": 4 * 10 ** 6,
                                    "mode": "ATTRIBUTES"}}))
    m.accessors.append(g.Accessor(bufferView=1, componentType=5126, count=4 * 10 ** 6,
                                  type="VEC3"))
    gl = m.gltf(scenes=[g.Scene(nodes=[0])], nodes=[g.Node(mesh=0)],
                meshes=[g.Mesh(primitives=[g.Primitive(attributes=g.Attributes(POSITION=0))])])
    gl.save_binary(str(tmp_path / "lie.glb"))
    with pytest.raises(HeadError, match="meshopt count"):
        load_gltf(tmp_path / "lie.glb")
    big = np.zeros((9000, 9000, 3), np.uint8)
    import io

    from PIL import Image
    buf = io.BytesIO()
    Image.fromarray(big).save(buf, format="PNG")
    with pytest.raises(HeadError, match="too large|does not decode"):
        load_gltf(textured_quad(tmp_path / "huge.glb", image=buf.getvalue()))


PLACE = 11111.125          # a number placed in a node, then its text replaced


def _hostile_glb(tmp_path, edit, values):
    """The quad with ``edit(gltf, PLACE)`` applied, then each PLACE in the
    JSON written as the next of ``values`` (NaN, Infinity ...: pygltflib
    writes only valid JSON numbers), the chunk's length kept."""
    import pygltflib

    src = textured_quad(tmp_path / "quad.glb")
    gl = pygltflib.GLTF2().load(str(src))
    edit(gl, PLACE)
    out = tmp_path / "hostile.glb"
    gl.save(str(out))
    data = bytearray(out.read_bytes())
    place = repr(PLACE).encode()
    for v in values:
        i = data.index(place)
        text = v.encode()
        assert len(text) <= len(place)
        data[i:i + len(place)] = text + b" " * (len(place) - len(text))
    out.write_bytes(bytes(data))
    return out


def _with_node(tmp_path, **node):
    values = [v for vs in node.values() for v in vs if isinstance(v, str)]

    def edit(gl, place):
        for k, vs in node.items():
            setattr(gl.nodes[0], k, [place if isinstance(v, str) else v for v in vs])
    return _hostile_glb(tmp_path, edit, values)


@pytest.mark.parametrize("node,words", [
    ({"translation": ["NaN", 0, 0]}, "not finite numbers"),
    ({"scale": ["Infinity", 1, 1]}, "not finite numbers"),
    ({"scale": [0, 0, 0]}, "no size as placed"),
    ({"translation": [1e300, 0, 0]}, "from the origin"),
    ({"matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, "NaN", 0, 0, 1]}, "not finite"),
])
def test_hostile_node_transforms_are_one_line_and_the_annotator_falls_back(tmp_path, node,
                                                                           words):
    import subprocess
    import sys

    from exertion.annotator.avatar import session_head
    from exertion.io.session_file import load_session

    f = _with_node(tmp_path, **node)
    r = subprocess.run([sys.executable, "-m", "exertion", "head", str(f)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and words in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    d = tmp_path / "s"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    with open(d / "session.toml", "a") as fh:
        fh.write(f'\n[avatar]\nhead = "{f}"\n')
    head, note = session_head(load_session(d))
    assert head.name != "hostile" and "showing the built-in head" in note


def test_nan_weights_and_factors_are_refused_or_defaulted(tmp_path):
    from exertion.viewer.gltf import load_gltf
    from exertion.viewer.head import HeadError

    def edit(gl, place):
        gl.materials[0].pbrMetallicRoughness.baseColorFactor = [place, 1, 1, 1]
        gl.materials[0].pbrMetallicRoughness.roughnessFactor = place
    f = _hostile_glb(tmp_path, edit, ["NaN", "Infinity"])
    (tmp_path / "f.glb").write_bytes(f.read_bytes())
    head = load_gltf(tmp_path / "f.glb")
    part = head.parts[0]
    assert np.all(np.isfinite(part.base_colour)) and np.isfinite(part.roughness)
    m = tmp_path / "map.toml"
    for bad in ("nan", "inf", "1e300"):
        m.write_text(f"[channels]\nmouth_open = {{ jawOpen = {bad} }}\n")
        with pytest.raises(HeadError, match="is not a weight"):
            load_gltf(tmp_path / "f.glb", m)


def test_adding_the_animation_to_a_damaged_avatar_raises_only_its_own_errors(tmp_path):
    """What the head reader accepts of a damaged VRM, the writer that keeps
    the file whole must either animate or refuse in one line."""
    from exertion.keyframes import KeySet
    from exertion.viewer.gltf_animate import animate_asset

    seed = _vrm(tmp_path / "seed.vrm", 0).read_bytes()
    d = Path(tempfile.mkdtemp())
    keys = KeySet(np.array([0.0, 1.0]), {"VRM:a": np.array([0.0, 1.0]),
                                         "Fcl_EYE_Close": np.array([1.0, 0.0])}, "LINEAR")

    @FUZZ
    @given(mutated(seed))
    def run(data):
        p = d / "h.vrm"
        p.write_bytes(data)
        try:
            head = load_gltf(p)
        except ExertionError:
            return
        try:
            out = animate_asset(head, keys, d / "out.glb")
        except ExertionError as e:
            assert "\n" not in str(e)
            return
        assert g.GLTF2().load(str(out)).animations
    try:
        run()
    finally:
        shutil.rmtree(d)
