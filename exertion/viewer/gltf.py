"""glTF 2.0 / GLB heads with morph targets (read with pygltflib).

Every triangle primitive of every mesh in the default scene becomes a Part,
placed by its node's world transform (skins are ignored: the bind pose is
used). Target names come from the mesh's ``extras.targetNames``, else the
primitive's ``extras.targetNames``, else the names of the targets'
POSITION accessors, else ``target_N``. Parts that carry a target of the
same name move together (a jaw opening moves skin and teeth).
"""

from __future__ import annotations

import base64
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from exertion.viewer.head import Head, HeadError, Part, load_mapping

_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
           5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
MAX_ELEMENTS = 20_000_000      # an accessor's elements: checked before allocating


class _Reader:
    def __init__(self, gltf, path: Path):
        self.g = gltf
        self.path = path
        self._blob = None

    def blob(self, buffer_index: int) -> bytes:
        buf = self.g.buffers[buffer_index]
        if buf.uri is None:
            if self._blob is None:
                self._blob = self.g.binary_blob()
            if self._blob is None:
                raise HeadError(f"{self.path}: buffer {buffer_index} has no data")
            return self._blob
        if buf.uri.startswith("data:"):
            try:
                return base64.b64decode(buf.uri.split(",", 1)[1])
            except (IndexError, ValueError):
                raise HeadError(f"{self.path}: buffer {buffer_index}: a data URI that does not "
                                "decode") from None
        return (self.path.parent / self.local(buf.uri)).read_bytes()

    def local(self, uri: str) -> Path:
        """A file next to the model: no absolute paths, no '..' out of its
        folder, no URLs (a model from a stranger must not read other files)."""
        folder = self.path.parent.resolve()
        plain = unquote(uri)
        target = (folder / plain).resolve()
        if "://" in uri or uri.startswith(("file:", "http:", "https:")) or \
                Path(plain).is_absolute() or folder not in target.parents:
            raise HeadError(f"{self.path}: refers to {uri[:80]!r} outside its own folder: "
                            "refused")
        if not target.is_file():
            raise HeadError(f"{self.path}: buffer file {uri[:80]} not found")
        return target

    def accessor(self, index: int) -> np.ndarray:
        try:
            acc = self.g.accessors[index]
        except (IndexError, TypeError):
            raise HeadError(f"{self.path}: accessor {index} does not exist") from None
        width = _WIDTH[acc.type]
        dtype = np.dtype(_DTYPES[acc.componentType])
        if not isinstance(acc.count, int) or not 0 < acc.count <= MAX_ELEMENTS:
            raise HeadError(f"{self.path}: accessor {index} has {acc.count!r} elements (1 to "
                            f"{MAX_ELEMENTS} read)")
        if acc.bufferView is not None:
            view = self.g.bufferViews[acc.bufferView]
            item = dtype.itemsize * width
            need = (view.byteOffset or 0) + (acc.byteOffset or 0) + \
                (view.byteStride or item) * (acc.count - 1) + item
            if need > (view.byteOffset or 0) + (view.byteLength or 0) and need > \
                    len(self.blob(view.buffer)):
                raise HeadError(f"{self.path}: accessor {index} reaches past the end of its "
                                f"buffer ({need} bytes): truncated file?")
        out = np.zeros((acc.count, width), dtype=np.float64 if dtype.kind == "f" else dtype)
        if acc.bufferView is not None:
            view = self.g.bufferViews[acc.bufferView]
            data = self.blob(view.buffer)
            start = (view.byteOffset or 0) + (acc.byteOffset or 0)
            item = dtype.itemsize * width
            stride = view.byteStride or item
            need = start + stride * (acc.count - 1) + item
            if need > len(data):
                raise HeadError(f"{self.path}: accessor {index} reaches past the end of its "
                                f"buffer ({need} > {len(data)} bytes): truncated file?")
            raw = np.frombuffer(data, dtype=np.uint8, count=stride * (acc.count - 1) + item,
                                offset=start)
            if stride == item:
                out = raw.view(dtype).reshape(acc.count, width).astype(out.dtype)
            else:
                rows = np.lib.stride_tricks.as_strided(raw, (acc.count, item), (stride, 1))
                out = np.ascontiguousarray(rows).view(dtype).reshape(acc.count, width).astype(
                    out.dtype)
        if acc.sparse is not None:
            sp = acc.sparse
            idx_view = self.g.bufferViews[sp.indices.bufferView]
            idx = np.frombuffer(self.blob(idx_view.buffer), dtype=_DTYPES[sp.indices.componentType],
                                count=sp.count,
                                offset=(idx_view.byteOffset or 0) + (sp.indices.byteOffset or 0))
            val_view = self.g.bufferViews[sp.values.bufferView]
            vals = np.frombuffer(self.blob(val_view.buffer), dtype=dtype, count=sp.count * width,
                                 offset=(val_view.byteOffset or 0) + (sp.values.byteOffset or 0))
            out[idx.astype(np.int64)] = vals.reshape(sp.count, width)
        if acc.normalized and dtype.kind in "iu":
            out = out.astype(np.float64) / np.iinfo(dtype).max
        return out


def _node_matrix(node) -> np.ndarray:
    if node.matrix:
        return np.asarray(node.matrix, dtype=float).reshape(4, 4).T
    m = np.eye(4)
    if node.scale:
        m = np.diag([*node.scale, 1.0]) @ m
    if node.rotation:
        x, y, z, w = node.rotation
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        rm = np.eye(4)
        rm[:3, :3] = r
        m = rm @ m
    if node.translation:
        t = np.eye(4)
        t[:3, 3] = node.translation
        m = t @ m
    return m


def load_gltf(path: str | Path, mapping_file: str | Path | None = None) -> Head:
    from pygltflib import GLTF2

    path = Path(path)
    if not path.is_file():
        raise HeadError(f"{path}: no such file")
    try:
        gltf = GLTF2().load(str(path))
    except Exception as e:  # pygltflib raises many kinds on bad input
        raise HeadError(f"{path}: not a readable glTF/GLB file ({type(e).__name__}: {e})") \
            from None
    if gltf is None or not gltf.meshes:
        raise HeadError(f"{path}: the file holds no meshes")
    reader = _Reader(gltf, path)
    parts: list[Part] = []
    scene = gltf.scenes[gltf.scene or 0] if gltf.scenes else None
    roots = scene.nodes if scene else list(range(len(gltf.nodes)))

    def visit(index, parent):
        node = gltf.nodes[index]
        world = parent @ _node_matrix(node)
        if node.mesh is not None:
            parts.extend(_mesh_parts(reader, gltf.meshes[node.mesh], world,
                                     node.name or f"node{index}"))
        for child in node.children or []:
            visit(child, world)

    try:
        for r in roots:
            visit(r, np.eye(4))
    except (KeyError, IndexError, ValueError, TypeError, AttributeError, OverflowError,
            OSError, RecursionError) as e:
        raise HeadError(f"{path}: malformed glTF ({type(e).__name__}: "
                        f"{str(e).splitlines()[0][:120] if str(e) else 'no detail'})") from None
    if not parts:
        raise HeadError(f"{path}: no triangle meshes in the scene")
    head = Head.__new__(Head)
    Head.__init__(head, parts, mapping={}, name=path.stem, source=str(path))
    if mapping_file is not None:
        head.mapping = load_mapping(mapping_file, head)
    else:
        head.mapping = head.default_mapping()
    return head


def _mesh_parts(reader: _Reader, mesh, world: np.ndarray, node_name: str) -> list[Part]:
    g = reader.g
    names = (mesh.extras or {}).get("targetNames") if isinstance(mesh.extras, dict) else None
    out = []
    for pi, prim in enumerate(mesh.primitives):
        if prim.mode not in (None, 4):
            continue  # points/lines: not a surface
        if prim.attributes.POSITION is None:
            continue
        v = reader.accessor(prim.attributes.POSITION)
        vw = v @ world[:3, :3].T + world[:3, 3]
        if prim.indices is not None:
            faces = reader.accessor(prim.indices).reshape(-1, 3).astype(np.uint32)
        else:
            faces = np.arange(len(v), dtype=np.uint32).reshape(-1, 3)
        if len(faces) and faces.max() >= len(v):
            raise HeadError(f"{reader.path}: mesh {mesh.name or node_name}: a triangle index "
                            f"({int(faces.max())}) is past the {len(v)} vertices")
        if np.linalg.det(world[:3, :3]) < 0:
            faces = faces[:, ::-1].copy()
        pnames = names
        if not pnames and isinstance(prim.extras, dict):
            pnames = prim.extras.get("targetNames")
        targets = {}
        for ti, t in enumerate(prim.targets or []):
            pos = t.get("POSITION") if isinstance(t, dict) else getattr(t, "POSITION", None)
            if pos is None:
                continue
            if pnames and ti < len(pnames):
                name = pnames[ti]
            else:
                name = g.accessors[pos].name or f"target_{ti}"
            d = reader.accessor(pos)
            targets[name] = (d @ world[:3, :3].T).astype(np.float32)
        colour = (0.8, 0.62, 0.52, 1.0)
        rough = 0.7
        double = False
        if prim.material is not None:
            mat = g.materials[prim.material]
            pbr = mat.pbrMetallicRoughness
            if pbr is not None and pbr.baseColorFactor:
                colour = tuple(pbr.baseColorFactor)
            if pbr is not None and pbr.roughnessFactor is not None:
                rough = pbr.roughnessFactor
            double = bool(mat.doubleSided)
        colours = None
        if prim.attributes.COLOR_0 is not None:
            c = reader.accessor(prim.attributes.COLOR_0)
            colours = np.ones((len(v), 4), np.float32)
            colours[:, :c.shape[1]] = c
            colours *= np.asarray(colour, np.float32)
        out.append(Part(f"{node_name}/{mesh.name or 'mesh'}/{pi}", vw, faces, colours,
                        base_colour=colour, roughness=rough, double_sided=double,
                        targets=targets))
    return out
