"""A head and its morph-target weight animation as one glTF 2.0 file.

One mesh with a primitive per part and the animated targets (parts that
lack one carry zero deltas: glTF gives every primitive of a mesh the same
targets), names in ``mesh.extras.targetNames`` (what Blender's importer
names shape keys by), one ``weights`` channel whose sampler holds every
target's keys (LINEAR, STEP or CUBICSPLINE, as ``keyframes.combine``
found). Written to pass the Khronos validator: POSITION accessors with
min/max, buffer-view targets, 4-byte alignment. ``.gltf`` embeds its
buffer as a data URI (no second file beside it).
"""

from __future__ import annotations

import base64
import io
import json
from pathlib import Path

import numpy as np

from exertion.errors import InputError
from exertion.io.atomic import atomic_write_bytes, atomic_write_text
from exertion.keyframes import KeySet
from exertion.viewer.head import Head, corner_sums, vertex_normals

ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


class _Blob:
    def __init__(self):
        self.data = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def view(self, raw: bytes, target: int | None = None) -> int:
        while len(self.data) % 4:
            self.data.append(0)
        v = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)}
        if target is not None:
            v["target"] = target
        self.views.append(v)
        self.data += raw
        return len(self.views) - 1

    def accessor(self, a: np.ndarray, type_: str, target: int | None = None,
                 bounds: bool = False) -> int:
        a = np.ascontiguousarray(a)
        component = {np.dtype(np.float32): 5126, np.dtype(np.uint32): 5125}[a.dtype]
        width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[type_]
        acc = {"bufferView": self.view(a.tobytes(), target), "componentType": component,
               "count": int(a.size // width), "type": type_}
        if bounds:
            flat = a.reshape(-1, width)
            acc["min"] = [float(x) for x in flat.min(axis=0)]
            acc["max"] = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def deltas(self, d: np.ndarray) -> int:
        """A morph target's POSITION deltas; sparse (only the moved vertices
        stored) when fewer than a third of them move, as targets mostly do."""
        moved = np.flatnonzero(np.any(d != 0, axis=1)).astype(np.uint32)
        if len(moved) * 3 >= len(d) or not len(moved):
            return self.accessor(d, "VEC3", ARRAY_BUFFER, bounds=True)
        acc = {"componentType": 5126, "count": len(d), "type": "VEC3",
               "min": [float(x) for x in np.minimum(d.min(axis=0), 0)],
               "max": [float(x) for x in np.maximum(d.max(axis=0), 0)],
               "sparse": {"count": len(moved),
                          "indices": {"bufferView": self.view(moved.tobytes()),
                                      "componentType": 5125},
                          "values": {"bufferView": self.view(
                              np.ascontiguousarray(d[moved], np.float32).tobytes())}}}
        self.accessors.append(acc)
        return len(self.accessors) - 1


def tangents(vertices, normals, uv, faces) -> np.ndarray:
    """Per-vertex glTF tangents (xyz along +u, w the bitangent's side) from
    the texture coordinates' slopes over each triangle: a normal map then
    has the tangent space it was baked in, in any viewer."""
    v = np.asarray(vertices, np.float64)
    t = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]]).astype(np.float64)  # up the image
    f = np.asarray(faces, np.int64)
    e1, e2 = v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]
    d1, d2 = t[f[:, 1]] - t[f[:, 0]], t[f[:, 2]] - t[f[:, 0]]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    r = np.where(np.abs(det) > 1e-12, 1.0 / np.where(det == 0, 1, det), 0.0)[:, None]
    tri_t = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * r
    tri_b = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * r
    tan = corner_sums(f, tri_t, len(v))
    bit = corner_sums(f, tri_b, len(v))
    n = np.asarray(normals, np.float64)
    tan -= n * np.sum(n * tan, axis=1, keepdims=True)             # Gram-Schmidt
    length = np.linalg.norm(tan, axis=1, keepdims=True)
    # no slope (a degenerate mapping): any unit vector across the normal
    fallback = np.cross(n, np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    tan = np.where(length > 1e-12, tan / np.maximum(length, 1e-12), fallback)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    w = np.where(np.sum(np.cross(n, tan) * bit, axis=1) < 0, -1.0, 1.0)
    return np.column_stack([tan, w]).astype(np.float32)


def _png(pixels: np.ndarray) -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(pixels).save(out, format="PNG", optimize=False, compress_level=6)
    return out.getvalue()


def head_document(head: Head, keys: KeySet | None, name: str = "exertion") -> tuple[dict, bytes]:
    """(glTF JSON document, binary buffer) for the head animated by ``keys``
    (one entry per morph target of the head, by name); with no keys, the
    head with every target and no animation."""
    targets = (list(head.target_names) if keys is None else
               [t for t in keys.values if t in head.target_names])
    blob = _Blob()
    primitives, materials, images, textures, samplers = [], [], [], [], []
    image_of: dict[int, int] = {}

    def texture_index(tex) -> int:
        """The texture's index, its image and sampler written the first time."""
        if id(tex) not in image_of:
            images.append({"bufferView": blob.view(_png(tex.pixels)), "mimeType": "image/png"})
            sampler = {"magFilter": tex.mag_filter or 9729, "minFilter": tex.min_filter or 9987,
                       "wrapS": tex.wrap_s, "wrapT": tex.wrap_t}
            if sampler not in samplers:
                samplers.append(sampler)
            textures.append({"source": len(images) - 1, "sampler": samplers.index(sampler)})
            image_of[id(tex)] = len(textures) - 1
        return image_of[id(tex)]

    for part in head.parts:
        n = len(part.vertices)
        attrs = {"POSITION": blob.accessor(part.vertices.astype(np.float32), "VEC3",
                                           ARRAY_BUFFER, bounds=True)}
        normals = part.normals if part.normals is not None else \
            vertex_normals(part.vertices, part.faces)
        attrs["NORMAL"] = blob.accessor(normals.astype(np.float32), "VEC3", ARRAY_BUFFER)
        pbr = {"metallicFactor": 0.0, "roughnessFactor": float(part.roughness),
               "baseColorFactor": [float(c) for c in part.base_colour]}
        if part.colours is not None:
            attrs["COLOR_0"] = blob.accessor(part.colours[:, :3].astype(np.float32), "VEC3",
                                             ARRAY_BUFFER)
            pbr["baseColorFactor"] = [1.0, 1.0, 1.0, float(part.base_colour[3])]
        if part.uv is not None and (part.texture is not None or
                                    part.normal_texture is not None):
            attrs["TEXCOORD_0"] = blob.accessor(part.uv.astype(np.float32), "VEC2",
                                                ARRAY_BUFFER)
        if part.texture is not None and part.uv is not None:
            pbr["baseColorTexture"] = {"index": texture_index(part.texture)}
        material = {"pbrMetallicRoughness": pbr, "doubleSided": bool(part.double_sided),
                    "name": part.name[:60]}
        if part.normal_texture is not None and part.uv is not None:
            material["normalTexture"] = {"index": texture_index(part.normal_texture),
                                         "scale": float(part.normal_scale)}
            attrs["TANGENT"] = blob.accessor(tangents(part.vertices, normals, part.uv,
                                                      part.faces), "VEC4", ARRAY_BUFFER)
        if part.alpha_mode != "OPAQUE":
            material["alphaMode"] = part.alpha_mode
            if part.alpha_mode == "MASK":
                material["alphaCutoff"] = float(part.alpha_cutoff)
        if any(part.emissive):
            material["emissiveFactor"] = [float(c) for c in part.emissive]
        materials.append(material)
        prim_targets = []
        for t in targets:
            d = part.targets.get(t)
            d = np.zeros((n, 3), np.float32) if d is None else d.astype(np.float32)
            prim_targets.append({"POSITION": blob.deltas(d)})
        prim = {"attributes": attrs, "material": len(materials) - 1, "mode": 4,
                "indices": blob.accessor(part.faces.astype(np.uint32).ravel(), "SCALAR",
                                         ELEMENT_ARRAY_BUFFER)}
        if prim_targets:
            prim["targets"] = prim_targets
        primitives.append(prim)
    mesh = {"name": head.name[:60] or "head", "primitives": primitives}
    doc = {"asset": {"version": "2.0", "generator": f"exertion ({name})"},
           "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": [{"mesh": 0, "name": head.name[:60] or "head"}],
           "meshes": [mesh], "materials": materials}
    if targets:
        mesh["weights"] = [0.0] * len(targets)
        mesh["extras"] = {"targetNames": targets}
    if targets and keys is not None:
        times = blob.accessor(keys.times.astype(np.float32), "SCALAR", bounds=True)
        v = np.stack([keys.values[t] for t in targets], axis=1)       # (keys, targets)
        if keys.interpolation == "CUBICSPLINE":
            a = np.stack([keys.in_tangents[t] for t in targets], axis=1)
            b = np.stack([keys.out_tangents[t] for t in targets], axis=1)
            v = np.stack([a, v, b], axis=1)                           # (keys, 3, targets)
        out = blob.accessor(v.astype(np.float32).ravel(), "SCALAR")
        doc["animations"] = [{"name": name, "samplers": [
            {"input": times, "output": out, "interpolation": keys.interpolation}],
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}]
    if images:
        doc["images"], doc["textures"] = images, textures
        doc["samplers"] = samplers
    while len(blob.data) % 4:
        blob.data.append(0)
    doc["bufferViews"], doc["accessors"] = blob.views, blob.accessors
    doc["buffers"] = [{"byteLength": len(blob.data)}]
    return doc, bytes(blob.data)


def write_animation(head: Head, keys: KeySet, path, name: str = "exertion") -> Path:
    """A .glb (binary) or .gltf (JSON, buffer embedded), atomically: the
    head's own file whole with the animation added where it was read from
    one (``gltf_animate``), else the head as exertion holds it."""
    if head.file is not None:
        from exertion.viewer.gltf_animate import animate_asset

        return animate_asset(head, keys, path, name)
    return _write(Path(path), *head_document(head, keys, name))


def write_head(head: Head, path, extras: dict | None = None) -> Path:
    """The head alone (every morph target, no animation), e.g. to ship it;
    ``extras`` go in ``asset.extras`` (where it came from, its licence)."""
    doc, data = head_document(head, None, head.name)
    if extras:
        doc["asset"]["extras"] = extras
    return _write(Path(path), doc, data)


def _json(doc: dict, path: Path) -> str:
    """The document as strict JSON: a number that is not finite never reaches
    a file (glTF readers refuse NaN and Infinity)."""
    try:
        return json.dumps(doc, separators=(",", ":"), allow_nan=False)
    except ValueError:
        raise InputError(f"{path}: not written: the animation or the head holds a number "
                         "that is not finite") from None


def _write(path: Path, doc: dict, data: bytes) -> Path:
    text = _json(doc, path)
    if path.suffix.lower() == ".gltf":
        doc["buffers"][0]["uri"] = ("data:application/octet-stream;base64," +
                                    base64.b64encode(data).decode("ascii"))
        atomic_write_text(path, _json(doc, path))
        return path
    text = text.encode("utf-8")
    text += b" " * (-len(text) % 4)
    body = (len(text).to_bytes(4, "little") + b"JSON" + text +
            len(data).to_bytes(4, "little") + b"BIN\0" + data)
    header = b"glTF" + (2).to_bytes(4, "little") + (12 + len(body)).to_bytes(4, "little")
    atomic_write_bytes(path, header + body)
    return path
