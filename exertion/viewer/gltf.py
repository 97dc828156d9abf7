"""glTF 2.0 / GLB / VRM heads with morph targets (read with pygltflib).

Every triangle primitive of every mesh in the default scene becomes a Part,
placed by its node's world transform; a skinned mesh is placed by its
joints in the file's rest pose (linear blend skinning, done once), so a
full-body avatar's head sits where its body puts it. Target names come
from the mesh's ``extras.targetNames``, else the primitive's, else the
names of the targets' POSITION accessors, else ``target_N``. Parts that
carry a target of the same name move together (a jaw opening moves skin
and teeth). VRM expressions (``vrm.py``) become targets named ``VRM:aa``.

Bytes and accessors: ``gltf_data.py``; materials and images:
``gltf_material.py``. A required extension not listed in SUPPORTED is
refused in one line naming it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exertion.viewer.gltf_data import GltfData
from exertion.viewer.gltf_material import Look, Materials
from exertion.viewer.head import Head, HeadError, Part, load_mapping

SUPPORTED = {"KHR_mesh_quantization", "EXT_meshopt_compression", "KHR_meshopt_compression",
             "KHR_draco_mesh_compression", "EXT_texture_webp", "KHR_texture_transform",
             "KHR_materials_emissive_strength", "KHR_materials_unlit"}
MAX_VERTICES = 5_000_000         # all parts together
MAX_TARGET_VALUES = 40_000_000   # vertices x targets over all parts (float32 x 3 each)
_LOADED_ERRORS = (KeyError, IndexError, ValueError, TypeError, AttributeError, OverflowError,
                  OSError, RecursionError, ZeroDivisionError)


@dataclass
class PartSpec:
    """A primitive read from the file, before it becomes a Part (VRM adds
    expression targets first)."""
    name: str
    mesh: int
    node: int
    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    uv: np.ndarray | None
    colours: np.ndarray | None
    look: Look
    targets: dict[str, np.ndarray] = field(default_factory=dict)
    target_order: list[str] = field(default_factory=list)     # names by target index

    def part(self) -> Part:
        lk = self.look
        texture = lk.texture if self.uv is not None else None
        bumps = lk.normal_texture if self.uv is not None else None
        return Part(self.name, self.vertices, self.faces, self.colours,
                    base_colour=lk.base_colour, roughness=lk.roughness,
                    double_sided=lk.double_sided, targets=self.targets,
                    uv=self.uv if texture is not None or bumps is not None else None,
                    texture=texture, alpha_mode=lk.alpha_mode, alpha_cutoff=lk.alpha_cutoff,
                    emissive=lk.emissive, normals=self.normals, normal_texture=bumps,
                    normal_scale=lk.normal_scale)


def _read(path: Path):
    import warnings

    from pygltflib import GLTF2

    with open(path, "rb") as f:
        magic = f.read(4)
    g = GLTF2()
    with warnings.catch_warnings():         # its notes on odd chunks; errors are ours
        warnings.simplefilter("ignore")
        # .vrm files are GLB; pygltflib picks binary or JSON by suffix, so say which
        return g.load_binary(str(path)) if magic == b"glTF" else g.load_json(str(path))


def load_gltf(path: str | Path, mapping_file: str | Path | None = None) -> Head:
    path = Path(path)
    if not path.is_file():
        raise HeadError(f"{path}: no such file")
    try:
        gltf = _read(path)
    except Exception as e:  # pygltflib raises many kinds on bad input
        detail = str(e).splitlines()[0][:120] if str(e) else "no detail"
        raise HeadError(f"{path}: not a readable glTF/GLB file ({type(e).__name__}: "
                        f"{detail})") from None
    if gltf is None or not gltf.meshes:
        raise HeadError(f"{path}: the file holds no meshes")
    missing = [e for e in (gltf.extensionsRequired or []) if e not in SUPPORTED]
    if missing:
        raise HeadError(f"{path}: requires the glTF extension {missing[0]}, which exertion "
                        f"does not read (it reads {', '.join(sorted(SUPPORTED))})")
    data = GltfData(gltf, path)
    try:
        specs = _scene_parts(data, Materials(data))
        from exertion.viewer.vrm import add_expressions

        add_expressions(gltf, specs)
        _drop_still_targets(specs)
        parts = [s.part() for s in specs]
    except HeadError:
        raise
    except _LOADED_ERRORS as e:
        detail = str(e).splitlines()[0][:120] if str(e) else "no detail"
        raise HeadError(f"{path}: malformed glTF ({type(e).__name__}: {detail})") from None
    if not parts:
        raise HeadError(f"{path}: no triangle meshes in the scene")
    head = Head(parts, mapping={}, name=path.stem, source=str(path), file=path)
    head.mapping = load_mapping(mapping_file, head) if mapping_file is not None else \
        head.default_mapping()
    return head


def _drop_still_targets(specs) -> None:
    """glTF gives every primitive of a mesh the same targets, most of them
    zero on most parts (a jaw target on the eyes): those are dropped, so a
    part only carries what moves it (and the mapping report names the parts
    a target really moves). A target that moves nothing anywhere is kept on
    its first part, so a mapping file may still name it."""
    kept: set[str] = set()
    for s in specs:
        still = [k for k, d in s.targets.items() if not np.any(d)]
        for k in still:
            del s.targets[k]
        kept.update(s.targets)
    for s in specs:
        for k in s.target_order:
            if k not in kept:
                s.targets[k] = np.zeros((len(s.vertices), 3), np.float32)
                kept.add(k)


def node_matrix(node) -> np.ndarray:
    for key in ("matrix", "scale", "rotation", "translation"):
        value = getattr(node, key, None)
        if value and not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                             and np.isfinite(x) for x in value):
            raise ValueError(f"a node {key} that is not finite numbers")
    if node.matrix:
        if len(node.matrix) != 16:
            raise ValueError("a node matrix without 16 numbers")
        return np.asarray(node.matrix, dtype=float).reshape(4, 4).T
    m = np.eye(4)
    if node.scale:
        m = np.diag([*node.scale[:3], 1.0]) @ m
    if node.rotation:
        x, y, z, w = node.rotation[:4]
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        rm = np.eye(4)
        rm[:3, :3] = r
        m = rm @ m
    if node.translation:
        t = np.eye(4)
        t[:3, 3] = node.translation[:3]
        m = t @ m
    return m


def world_matrices(gltf) -> dict[int, np.ndarray]:
    """Every node's world transform in the rest pose (cycles refused)."""
    nodes = gltf.nodes or []
    parent: dict[int, int] = {}
    for i, n in enumerate(nodes):
        for c in n.children or []:
            if not isinstance(c, int) or not 0 <= c < len(nodes) or c in parent or c == i:
                raise ValueError(f"node {i} has a child {c!r} that is not a tree's")
            parent[c] = i
    world: dict[int, np.ndarray] = {}

    def of(i, depth=0):
        if i not in world:
            if depth > len(nodes):
                raise ValueError("the node tree has a cycle")
            up = of(parent[i], depth + 1) if i in parent else np.eye(4)
            world[i] = up @ node_matrix(nodes[i])
        return world[i]

    for i in range(len(nodes)):
        of(i)
    return world


def _scene_nodes(gltf) -> list[int]:
    """Nodes of the default scene (all nodes when the file has no scene)."""
    nodes = gltf.nodes or []
    if not gltf.scenes:
        return list(range(len(nodes)))
    scene = gltf.scenes[gltf.scene if isinstance(gltf.scene, int) else 0]
    out, todo = [], list(scene.nodes or [])
    seen = set()
    while todo:
        i = todo.pop()
        if i in seen:
            continue
        seen.add(i)
        out.append(i)
        todo.extend(nodes[i].children or [])
    return sorted(out)


def _scene_parts(data: GltfData, materials: Materials) -> list[PartSpec]:
    g = data.g
    world = world_matrices(g)
    specs: list[PartSpec] = []
    budget = {"vertices": MAX_VERTICES, "targets": MAX_TARGET_VALUES}
    for i in _scene_nodes(g):
        node = g.nodes[i]
        if node.mesh is None:
            continue
        skin = None
        if node.skin is not None:
            skin = _joint_matrices(data, node.skin, world)
        specs.extend(_mesh_parts(data, materials, node.mesh, i, world[i], skin, budget,
                                 node.name or f"node{i}"))
    return specs


def _part_name(g, mesh, pi, prim, node_name) -> str:
    """``node/mesh/index``; a primitive of a mesh with several is named by
    its material where that has a unique name (``head/skin``), as an artist
    knows the parts."""
    prims = mesh.primitives or []
    mat = g.materials[prim.material] if isinstance(prim.material, int) and \
        0 <= prim.material < len(g.materials or []) else None
    label = getattr(mat, "name", None)
    if len(prims) > 1 and isinstance(label, str) and label.strip() and sum(
            1 for q in prims if q.material == prim.material) == 1:
        return f"{node_name}/{label.strip()[:60]}"
    return f"{node_name}/{mesh.name or 'mesh'}/{pi}"


def _joint_matrices(data: GltfData, skin_index: int, world) -> np.ndarray:
    """Per joint: its world transform times its inverse bind matrix."""
    skin = data.g.skins[skin_index]
    joints = skin.joints or []
    if not joints:
        raise data.fail(f"skin {skin_index} has no joints")
    if skin.inverseBindMatrices is not None:
        ibm = data.accessor(skin.inverseBindMatrices, limit=len(joints))
        if len(ibm) != len(joints) or ibm.shape[1] != 16:
            raise data.fail(f"skin {skin_index}: {len(ibm)} inverse bind matrices for "
                            f"{len(joints)} joints")
        ibm = ibm.reshape(-1, 4, 4).transpose(0, 2, 1)
    else:
        ibm = np.tile(np.eye(4), (len(joints), 1, 1))
    return np.stack([world[j] for j in joints]) @ ibm


def _skin(data, prim, n, joint_m) -> np.ndarray:
    """(n, 4, 4) per-vertex skinning matrices of the rest pose."""
    a = prim.attributes
    if a.JOINTS_0 is None or a.WEIGHTS_0 is None:
        raise data.fail("a skinned primitive without JOINTS_0 / WEIGHTS_0")
    j = data.accessor(a.JOINTS_0, limit=n).astype(np.int64)
    w = data.accessor(a.WEIGHTS_0, limit=n).astype(np.float64)
    if len(j) != n or len(w) != n or j.shape[1] != 4 or w.shape[1] != 4:
        raise data.fail("JOINTS_0 / WEIGHTS_0 do not match the vertices")
    if j.min() < 0 or j.max() >= len(joint_m):
        raise data.fail(f"a joint index ({int(j.max())}) past the skin's {len(joint_m)} joints")
    total = w.sum(axis=1, keepdims=True)
    w = np.where(total > 1e-9, w / np.maximum(total, 1e-9), np.array([[1.0, 0, 0, 0]]))
    return np.einsum("vk,vkij->vij", w, joint_m[j])


def _mesh_parts(data, materials, mesh_index, node_index, world, joint_m, budget,
                node_name) -> list[PartSpec]:
    g = data.g
    mesh = g.meshes[mesh_index]
    names = (mesh.extras or {}).get("targetNames") if isinstance(mesh.extras, dict) else None
    out = []
    for pi, prim in enumerate(mesh.primitives or []):
        if prim.mode not in (None, 4):
            continue  # points/lines/strips: not read as a surface
        draco = (prim.extensions or {}).get("KHR_draco_mesh_compression")
        if draco:
            attrs, faces = _draco(data, draco)
        else:
            if prim.attributes.POSITION is None:
                continue
            attrs = {"POSITION": data.accessor(prim.attributes.POSITION,
                                               limit=budget["vertices"])}
        v = attrs["POSITION"]
        n = len(v)
        if v.shape[1] != 3:
            raise data.fail(f"mesh {mesh_index}: POSITION is not 3D")
        budget["vertices"] -= n

        def attribute(name, width, pick=None):
            if name in attrs:
                return attrs[name]
            index = pick if pick is not None else getattr(prim.attributes, name, None)
            if index is None:
                return None
            a = data.accessor(index, limit=n)
            if len(a) != n or a.shape[1] < width:
                raise data.fail(f"mesh {mesh_index}: {name} does not match its {n} vertices")
            return a[:, :width] if name != "COLOR_0" else a

        if not draco:
            if prim.indices is not None:
                idx = data.accessor(prim.indices, limit=6 * MAX_VERTICES)
                faces = idx.reshape(-1)[: len(idx) // 3 * 3].reshape(-1, 3)
            else:
                faces = np.arange(n - n % 3, dtype=np.uint32).reshape(-1, 3)
        faces = np.asarray(faces).astype(np.int64)
        if len(faces) and (faces.max() >= n or faces.min() < 0):
            raise data.fail(f"mesh {mesh.name or node_name}: a triangle index "
                            f"({int(faces.max())}) is past its {n} vertices")
        look = materials.look(prim.material)
        texcoord = getattr(prim.attributes, f"TEXCOORD_{look.tex_coord}", None) \
            if look.tex_coord in (0, 1) else None
        uv = attribute(f"TEXCOORD_{look.tex_coord}", 2, texcoord) \
            if look.texture is not None or look.normal_texture is not None else None
        if uv is not None and look.uv_transform is not None:
            uv = np.column_stack([uv, np.ones(n)]) @ look.uv_transform.T
            uv = uv[:, :2]
        normals = attribute("NORMAL", 3)
        colours = None
        c = attribute("COLOR_0", 3)
        if c is not None:
            colours = np.ones((n, 4), np.float32)
            colours[:, :min(4, c.shape[1])] = c[:, :4]
            colours *= np.asarray(look.base_colour, np.float32)

        pnames = names
        if not pnames and isinstance(prim.extras, dict):
            pnames = prim.extras.get("targetNames")
        deltas, order = {}, []
        for ti, t in enumerate(prim.targets or []):
            pos = t.get("POSITION") if isinstance(t, dict) else getattr(t, "POSITION", None)
            if pnames and ti < len(pnames) and isinstance(pnames[ti], str):
                name = pnames[ti]
            else:
                acc_name = g.accessors[pos].name if isinstance(pos, int) and \
                    0 <= pos < len(g.accessors) else None
                name = acc_name or f"target_{ti}"
            order.append(name)
            if pos is None or name in deltas:
                continue
            budget["targets"] -= n
            if budget["targets"] < 0:
                raise data.fail(f"more than {MAX_TARGET_VALUES} morph-target vertices in all: "
                                "too large to read")
            d = data.accessor(pos, limit=n)
            if d.shape != (n, 3):
                raise data.fail(f"mesh {mesh_index}: target {name!r} does not match its {n} "
                                "vertices")
            deltas[name] = d

        # place it: by its joints (skinned) or its node
        if joint_m is not None:
            m = _skin(data, prim, n, joint_m)
            lin = m[:, :3, :3]
            vw = np.einsum("vij,vj->vi", lin, v) + m[:, :3, 3]
            deltas = {k: np.einsum("vij,vj->vi", lin, d) for k, d in deltas.items()}
            if normals is not None:
                normals = np.einsum("vij,vj->vi", lin, normals)
            flip = np.linalg.det(lin.mean(axis=0)) < 0
        else:
            lin = world[:3, :3]
            vw = v @ lin.T + world[:3, 3]
            deltas = {k: d @ lin.T for k, d in deltas.items()}
            if normals is not None:
                normals = normals @ np.linalg.inv(lin).T if abs(np.linalg.det(lin)) > 1e-12 \
                    else None
            flip = np.linalg.det(lin) < 0
        if flip:
            faces = faces[:, ::-1]
        _check_placed(data, node_name, vw, deltas)
        if normals is not None:
            with np.errstate(all="ignore"):
                length = np.linalg.norm(normals, axis=1, keepdims=True)
            normals = None if (np.any(length < 1e-9) or not np.all(np.isfinite(length))) \
                else normals / length
        out.append(PartSpec(_part_name(g, mesh, pi, prim, node_name), mesh_index,
                            node_index, vw, np.ascontiguousarray(faces, np.uint32), normals, uv,
                            colours, look, {k: d.astype(np.float32) for k, d in deltas.items()},
                            order))
    return out


MAX_EXTENT_M = 1e4      # a head larger than this (or placed this far off) is no head


def _check_placed(data, node_name, vertices, deltas) -> None:
    """A part as placed in the scene is finite, of some size and not absurdly
    large or far: a node transform of NaN, infinity, zero scale or 1e300
    made the renderer fail later (LinAlgError, a camera's zfar of NaN)."""
    with np.errstate(all="ignore"):
        ok = np.all(np.isfinite(vertices)) and all(np.all(np.isfinite(d))
                                                   for d in deltas.values())
        span = np.ptp(vertices, axis=0) if len(vertices) else np.zeros(3)
        far = float(np.max(np.abs(vertices))) if len(vertices) else 0.0
    if not ok:
        raise data.fail(f"node {node_name!r}: its vertices are not finite numbers as placed "
                        "(a node transform, a skin or a morph target of NaN or infinity)")
    if far > MAX_EXTENT_M:
        raise data.fail(f"node {node_name!r}: placed {far:.3g} m from the origin (a transform "
                        f"too large: a head lies within {MAX_EXTENT_M:g} m)")
    if len(vertices) > 2 and np.sort(span)[-2] < 1e-9:
        raise data.fail(f"node {node_name!r}: it has no size as placed (a scale of zero)")


def _draco(data: GltfData, ext: dict) -> tuple[dict, np.ndarray]:
    """A KHR_draco_mesh_compression primitive: its attributes and faces."""
    import DracoPy

    try:
        raw = data.view(int(ext["bufferView"]))
        ids = {str(k): int(v) for k, v in dict(ext["attributes"]).items()}
    except (KeyError, TypeError, ValueError):
        raise data.fail("a Draco primitive without bufferView / attributes") from None
    try:
        mesh = DracoPy.decode(raw)
    except Exception as e:   # DracoPy raises its own kinds on bad data
        raise data.fail(f"Draco data does not decode ({type(e).__name__})") from None
    faces = getattr(mesh, "faces", None)
    if faces is None or len(faces) == 0:
        raise data.fail("Draco data without triangles")
    attrs = {}
    for name, uid in ids.items():
        a = mesh.get_attribute_by_unique_id(uid)
        if a is None:
            raise data.fail(f"Draco data lacks attribute {name} (id {uid})")
        arr = np.asarray(a["data"], dtype=np.float64)
        attrs[name] = arr.reshape(len(arr), -1)
    if "POSITION" not in attrs:
        raise data.fail("a Draco primitive without POSITION")
    return attrs, np.asarray(faces).reshape(-1, 3)
