"""The face's animation added to the user's own glTF asset, kept whole.

An animator who brings a rigged character wants the animation on *that*
rig: the file's JSON is kept as written (every node, mesh, skin, material,
texture, extension and name), its buffers gathered into the one buffer a
GLB holds (files beside it embedded, meshopt views decoded: the output
stands alone and opens in readers without a meshopt decoder), and one
animation appended whose channels drive the ``weights`` of every node
whose mesh has a target the head's mapping drives. A target is found by
the name the reader gave it (``gltf.py``); a VRM expression (``VRM:aa``)
drives the targets it binds, by their bind weights; a target nothing
drives holds its rest weight.
"""

from __future__ import annotations

import json
import mimetypes
import struct
from pathlib import Path

import numpy as np

from exertion.keyframes import KeySet
from exertion.viewer.gltf_data import GltfData
from exertion.viewer.gltf_write import _Blob, _write
from exertion.viewer.head import Head, HeadError
from exertion.viewer.vrm import PREFIX, expressions

_MESHOPT = ("EXT_meshopt_compression", "KHR_meshopt_compression")


def _document(path: Path) -> dict:
    """The file's glTF JSON exactly as written (a GLB's JSON chunk)."""
    raw = path.read_bytes()
    try:
        if raw[:4] == b"glTF":
            length, kind = struct.unpack_from("<I4s", raw, 12)
            if kind != b"JSON":
                raise ValueError("its first chunk is not JSON")
            raw = raw[20:20 + length]
        doc = json.loads(raw.decode("utf-8-sig"))
    except (ValueError, struct.error, UnicodeDecodeError) as e:
        raise HeadError(f"{path}: its glTF JSON does not read ({str(e)[:80]})") from None
    if not isinstance(doc, dict):
        raise HeadError(f"{path}: its glTF JSON is not an object")
    return doc


def _one_buffer(doc: dict, data: GltfData) -> _Blob:
    """Every buffer view's bytes in one buffer (buffer 0, a GLB's binary
    chunk), meshopt-compressed views decoded: Blender 4.2 and engines
    without a meshopt decoder refuse EXT_meshopt_compression, and the file
    is for opening everywhere (it grows by what the compression saved)."""
    blob = _Blob()
    for i, view in enumerate(doc.get("bufferViews") or []):
        raw = data.view(i)
        while len(blob.data) % 16:
            blob.data.append(0)
        view.update(buffer=0, byteOffset=len(blob.data), byteLength=len(raw))
        ext = view.get("extensions")
        if isinstance(ext, dict):
            for k in _MESHOPT:
                ext.pop(k, None)
            if not ext:
                del view["extensions"]
        blob.data += raw
    for key in ("extensionsUsed", "extensionsRequired"):
        if isinstance(doc.get(key), list):
            doc[key] = [e for e in doc[key] if e not in _MESHOPT]
            if not doc[key]:
                del doc[key]
    doc["buffers"] = [{}]
    blob.views = doc.setdefault("bufferViews", [])
    blob.accessors = doc.setdefault("accessors", [])
    return blob


def _embed_images(doc: dict, data: GltfData, blob: _Blob) -> None:
    """Images named by URI (a file beside the model, or a data URI) put in
    the buffer, so the output needs nothing beside it."""
    for i, image in enumerate(doc.get("images") or []):
        uri = image.get("uri") if isinstance(image, dict) else None
        if not isinstance(uri, str):
            continue
        raw = data.uri_bytes(uri, f"image {i}")
        mime = image.get("mimeType")
        if not mime and uri.startswith("data:"):
            mime = uri[5:].split(";", 1)[0].split(",", 1)[0] or None
        if not mime:
            mime = mimetypes.guess_type(uri)[0] or "image/png"
        del image["uri"]
        image["bufferView"], image["mimeType"] = blob.view(raw), mime


def target_names(doc: dict, mesh: dict) -> list[str]:
    """A mesh's morph targets by index, named as the reader names them:
    ``extras.targetNames`` of the mesh, else of its first primitive, else
    the targets' POSITION accessor names, else ``target_N``."""
    prims = [p for p in mesh.get("primitives") or [] if isinstance(p, dict)]
    count = max((len(p.get("targets") or []) for p in prims), default=0)
    extras = mesh.get("extras") if isinstance(mesh.get("extras"), dict) else {}
    names = extras.get("targetNames")
    if not names and prims and isinstance(prims[0].get("extras"), dict):
        names = prims[0]["extras"].get("targetNames")
    accessors = doc.get("accessors") or []
    first = (prims[0].get("targets") or []) if prims else []
    out = []
    for ti in range(count):
        if isinstance(names, list) and ti < len(names) and isinstance(names[ti], str):
            out.append(names[ti])
            continue
        pos = first[ti].get("POSITION") if ti < len(first) and isinstance(first[ti], dict) \
            else None
        name = accessors[pos].get("name") if isinstance(pos, int) and \
            0 <= pos < len(accessors) else None
        out.append(name if isinstance(name, str) and name else f"target_{ti}")
    return out


def _curves(keys: KeySet) -> dict[str, np.ndarray]:
    """target -> its keys as (K,) or (K, 3) for cubic (in, value, out)."""
    if keys.interpolation != "CUBICSPLINE":
        return {t: np.asarray(v, np.float64) for t, v in keys.values.items()}
    return {t: np.stack([keys.in_tangents[t], v, keys.out_tangents[t]], axis=1)
            for t, v in keys.values.items()}


def node_weights(doc: dict, binds: dict, keys: KeySet) -> dict[int, np.ndarray]:
    """node -> its weights at every key, (K, T) or (K, 3, T), for each node
    whose mesh has a driven target."""
    curves = _curves(keys)
    shape = next(iter(curves.values())).shape if curves else (len(keys.times),)
    meshes = doc.get("meshes") or []
    out: dict[int, np.ndarray] = {}
    for n, node in enumerate(doc.get("nodes") or []):
        m = node.get("mesh") if isinstance(node, dict) else None
        if not isinstance(m, int) or not 0 <= m < len(meshes):
            continue
        names = target_names(doc, meshes[m])
        if not names:
            continue
        rest = node.get("weights") or meshes[m].get("weights") or []
        columns, driven = [], False
        for ti, name in enumerate(names):
            col = curves[name].copy() if name in curves else None
            for expr, entries in binds.items():
                if PREFIX + expr not in curves:
                    continue
                for kind, index, target, weight in entries:
                    if target == ti and index == (m if kind == "mesh" else n):
                        add = weight * curves[PREFIX + expr]
                        col = add if col is None else col + add
            if col is None:
                w = float(rest[ti]) if ti < len(rest) and isinstance(rest[ti], (int, float)) \
                    else 0.0
                col = np.full(shape, w)
                if col.ndim == 2:
                    col[:, [0, 2]] = 0.0              # held: no slope
            else:
                driven = True
            columns.append(col)
        if driven:
            out[n] = np.stack(columns, axis=-1)
    return out


def animate_asset(head: Head, keys: KeySet, path, name: str = "exertion") -> Path:
    """The head's own file with ``keys`` (target name -> curve) added as an
    animation named ``name``: a .glb or .gltf (buffer embedded), atomically."""
    from exertion.viewer.gltf import _read

    source = Path(head.file)
    doc = _document(source)
    data = GltfData(_read(source), source)
    blob = _one_buffer(doc, data)
    _embed_images(doc, data, blob)
    weights = node_weights(doc, expressions(data.g), keys)
    if not weights:
        raise HeadError(f"{source}: no mesh of it has a target the animation drives")
    times = blob.accessor(np.asarray(keys.times, np.float32), "SCALAR", bounds=True)
    samplers, channels, made = [], [], {}
    for node, w in weights.items():
        raw = np.ascontiguousarray(w, np.float32)
        key = raw.tobytes()
        if key not in made:                            # nodes sharing a mesh share it
            samplers.append({"input": times, "output": blob.accessor(raw.ravel(), "SCALAR"),
                             "interpolation": keys.interpolation})
            made[key] = len(samplers) - 1
        channels.append({"sampler": made[key], "target": {"node": node, "path": "weights"}})
    doc.setdefault("animations", []).append(
        {"name": name, "samplers": samplers, "channels": channels})
    while len(blob.data) % 4:
        blob.data.append(0)
    doc["buffers"][0] = {"byteLength": len(blob.data)}
    return _write(Path(path), doc, bytes(blob.data))
