"""The built-in head: MakeHuman's (CC0), textured, driven by its ARKit targets."""

import json
import struct

import numpy as np
import pytest

from exertion.viewer.gltf_write import write_head
from exertion.viewer.load import DEFAULT_HEAD, default_head, open_head
from exertion.viewer.render import HeadRenderer


@pytest.fixture(scope="module")
def head():
    return default_head()


def _asset(path):
    raw = path.read_bytes()
    n = struct.unpack_from("<I", raw, 12)[0]
    return json.loads(raw[20:20 + n])


def test_it_is_a_textured_person_with_arkit_targets_and_says_where_it_came_from(head):
    assert open_head(None).source == head.source == "built-in head (MakeHuman, CC0)"
    assert len(head.target_names) == 52 and {"jawOpen", "eyeBlinkLeft"} <= set(head.target_names)
    assert all(head.mapping_notes[c] == "ARKit" for c in
               ("mouth_open", "mouth_stretch", "eye_squint", "brows", "blink"))
    assert head.unmapped == []
    names = {p.name.split("/")[-1] for p in head.parts}
    assert {"skin", "eye l", "eye r", "upper teeth", "lower teeth", "tongue"} <= names
    skin = next(p for p in head.parts if p.name.endswith("/skin"))
    assert skin.texture is not None and skin.texture.pixels.shape[:2] == (1024, 1024)
    # the jaw moves the lower teeth and the tongue with the skin; the upper teeth stay
    w = head.target_weights({"mouth_open": 1.0})
    moved = {p.name.split("/")[-1] for p in head.parts if np.any(p.deform(w) != p.vertices)}
    assert {"skin", "lower teeth", "tongue"} <= moved and "upper teeth" not in moved
    extras = _asset(DEFAULT_HEAD)["asset"]["extras"]
    assert extras["license"] == "CC0-1.0" and "anny" in extras["source"]


def test_it_renders_with_skin_hair_and_dark_brows(head):
    with HeadRenderer(head, 256, 256, light_triangles=None) as r:
        img = r.render({}).astype(float)
    h, w, _ = img.shape
    cheek = img[int(h * 0.55):int(h * 0.65), int(w * 0.3):int(w * 0.4)].reshape(-1, 3)
    red, green, blue = cheek.mean(axis=0)
    assert red > green > blue and red - blue > 40          # skin, from the texture
    column = img[:, w // 2].mean(axis=1)                   # down the middle of the face
    top = column[:int(h * 0.1)][column[:int(h * 0.1)] > 0]
    forehead = column[int(h * 0.2):int(h * 0.3)].mean()
    assert top.min() < 0.6 * forehead                      # hair on the crown
    # the brows: the darkest band between hairline and eyes, beside the middle
    side = img[int(h * 0.2):int(h * 0.45), int(w * 0.3)].mean(axis=1)
    assert side.min() < 0.7 * np.median(side)


def test_its_pose_shows_where_each_channel_belongs(head):
    with HeadRenderer(head, 192, 192, light_triangles=None) as r:
        rest = r.render({}).astype(int)
        rows = {}
        for channel in ("mouth_open", "eye_squint", "brows"):
            diff = np.abs(r.render({channel: 1.0}).astype(int) - rest).sum(axis=2) > 30
            ys, _ = np.nonzero(diff)
            assert len(ys) > 30, channel
            rows[channel] = ys.mean() / rest.shape[0]
    assert rows["brows"] < rows["eye_squint"] < rows["mouth_open"]


def test_written_back_it_reads_the_same(head, tmp_path):
    """write_head stores the targets sparse; reading them back loses nothing."""
    out = write_head(head, tmp_path / "again.glb")
    again = open_head(out)
    assert again.target_names == head.target_names
    w = head.target_weights({"mouth_open": 0.7, "brows": 0.4, "eye_squint": 1.0})
    for a, b in zip(head.parts, again.parts):
        assert np.allclose(a.deform(w), b.deform(w), atol=1e-6)
    doc = _asset(out)
    targets = [doc["accessors"][t["POSITION"]] for m in doc["meshes"]
               for p in m["primitives"] for t in p["targets"]]
    stored = sum(a["sparse"]["count"] * 16 if "sparse" in a else a["count"] * 12
                 for a in targets)
    dense = sum(a["count"] * 12 for a in targets)               # every delta stored
    assert stored < 0.6 * dense          # 0.45 for this head


def test_its_light_mesh_keeps_the_shape_of_a_moving_face(head, monkeypatch):
    """The light mesh (drawn while faders move) is simplified weighing normals
    and how the targets move each vertex: in a strong pose it is closer to the
    full mesh than a simplification by position alone."""
    from exertion.viewer import lod

    pose = {"mouth_open": 1.0, "mouth_stretch": 0.6, "eye_squint": 1.0, "brows": 0.8}
    with HeadRenderer(head, 256, 256, light_triangles=None) as r:
        full = r.render(pose).astype(int)

    def light_image():
        with HeadRenderer(head, 256, 256) as r:
            r.set_detail("light")
            (full_mesh,), (light_mesh,) = r._meshes["full"], r._meshes["light"]
            faces = (full_mesh.primitives[0].indices, light_mesh.primitives[0].indices)
            return r.render(pose).astype(int), faces

    weighed, (full_faces, light_faces) = light_image()     # one look: one draw call
    assert len(light_faces) <= lod.INTERACTIVE_TRIANGLES * 1.02
    small = sum(len(p.faces) for p in head.parts[1:])
    assert small == 920
    assert np.array_equal(light_faces[-small:], full_faces[-small:])  # eyes, teeth, tongue whole
    plain = lod.light_faces
    monkeypatch.setattr(lod, "light_faces", lambda f, v, b, *_: plain(f, v, b))
    by_position, _ = light_image()

    def off(img):           # the share of pixels clearly unlike the full mesh's
        return (np.abs(img - full).max(axis=2) > 24).mean()
    assert off(weighed) < 0.6 * off(by_position), (off(weighed), off(by_position))
    assert off(weighed) < 0.01
