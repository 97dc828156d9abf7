"""A Head: mesh parts with named morph targets, and the channel mapping
that says which targets a channel drives.

Several parts may carry the same target (a jaw opening moves the skin and
the lower teeth); a channel drives every part's target of that name.
"""

from __future__ import annotations

import math

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exertion.errors import InputError
from exertion.tomlfile import read_toml


MAX_WEIGHT = 10.0      # a channel drives a morph target at most ten times over


class HeadError(InputError):
    """A head file or mapping that cannot be used (names the file and what)."""


@dataclass
class Part:
    name: str
    vertices: np.ndarray            # (n, 3) float32, metres
    faces: np.ndarray               # (m, 3) uint32
    colours: np.ndarray | None = None   # (n, 4) float32 vertex colours, or None
    base_colour: tuple = (0.8, 0.62, 0.52, 1.0)
    roughness: float = 0.7
    double_sided: bool = False
    targets: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (n, 3) deltas
    uv: np.ndarray | None = None        # (n, 2) texture coordinates, glTF's (v downwards)
    texture: object | None = None       # a gltf_material.TextureImage, multiplied in
    alpha_mode: str = "OPAQUE"          # glTF's OPAQUE, MASK (cut at alpha_cutoff) or BLEND
    alpha_cutoff: float = 0.5
    emissive: tuple = (0.0, 0.0, 0.0)
    normals: np.ndarray | None = None   # (n, 3) rest normals from the file (smooth seams)
    normal_texture: object | None = None  # a tangent-space normal map (TextureImage), on uv
    normal_scale: float = 1.0

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float32)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.uint32)
        n = len(self.vertices)
        if self.uv is not None:
            self.uv = np.ascontiguousarray(self.uv, dtype=np.float32)
            if self.uv.shape != (n, 2):
                raise ValueError(f"part {self.name}: uv has shape {self.uv.shape}, "
                                 f"expected ({n}, 2)")
        if self.normals is not None:
            self.normals = np.ascontiguousarray(self.normals, dtype=np.float32)
            if self.normals.shape != (n, 3):
                self.normals = None
        if self.texture is not None and self.uv is None:
            raise ValueError(f"part {self.name}: a texture without texture coordinates")
        if self.uv is None:
            self.normal_texture = None
        for k, d in self.targets.items():
            if d.shape != (n, 3):
                raise ValueError(f"part {self.name}: target {k} has shape {d.shape}, "
                                 f"expected ({n}, 3)")
        self.targets = {k: np.ascontiguousarray(d, dtype=np.float32)
                        for k, d in self.targets.items()}
        self._names = list(self.targets)
        self._stack = (np.stack([self.targets[k] for k in self._names])
                       if self._names else np.zeros((0, n, 3), np.float32))
        self._n0 = None        # rest normals and per-target normal deltas, on first use
        self._nstack = None

    def normal_deltas(self) -> np.ndarray:
        """Per-target normal changes (computed once): normals of a pose are
        blended linearly from them, as glTF blends morph-target normals."""
        if self._nstack is None:
            n0 = vertex_normals(self.vertices, self.faces)
            self._n0 = n0 if self.normals is None else self.normals
            self._nstack = (np.stack([vertex_normals(self.vertices + d, self.faces) - n0
                                      for d in self._stack]) if self._names else
                            np.zeros((0, len(self.vertices), 3), np.float32))
        return self._nstack

    def deform_normals(self, weights: dict[str, float]) -> np.ndarray:
        stack = self.normal_deltas()
        w = np.array([weights.get(k, 0.0) for k in self._names], dtype=np.float32)
        nz = np.flatnonzero(w)
        n = self._n0 if len(nz) == 0 else self._n0 + np.tensordot(w[nz], stack[nz], axes=1)
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)

    def deform(self, weights: dict[str, float]) -> np.ndarray:
        """Vertices with target weights applied (targets not named stay 0)."""
        if not self._names:
            return self.vertices
        w = np.array([weights.get(k, 0.0) for k in self._names], dtype=np.float32)
        nz = np.flatnonzero(w)
        if len(nz) == 0:
            return self.vertices
        return self.vertices + np.tensordot(w[nz], self._stack[nz], axes=1)


def look_key(p: Part) -> tuple:
    """Parts with equal keys can be drawn as one (merge_parts): same sides,
    texture, alpha handling and glow."""
    alpha = round(p.base_colour[3], 3) if p.alpha_mode != "OPAQUE" else 1.0
    return (p.double_sided, id(p.texture) if p.texture is not None else 0,
            id(p.normal_texture) if p.normal_texture is not None else 0,
            round(p.normal_scale, 3), p.alpha_mode,
            round(p.alpha_cutoff, 3) if p.alpha_mode == "MASK" else 0.0, alpha,
            tuple(round(c, 3) for c in p.emissive))


def merge_parts(parts: list[Part], name: str = "merged") -> Part:
    """One part holding several of one look_key (fewer draws per frame).
    Vertex colours carry each part's colour; their alpha carries its
    roughness (the group's alpha is its base colour's)."""
    verts, faces, cols, uvs, normals = [], [], [], [], []
    names = sorted({k for p in parts for k in p.targets})
    deltas = {k: [] for k in names}
    offset = 0
    for p in parts:
        n = len(p.vertices)
        verts.append(p.vertices)
        faces.append(p.faces.astype(np.int64) + offset)
        c = p.colours if p.colours is not None else np.tile(
            np.asarray(p.base_colour, np.float32), (n, 1))
        c = np.array(c, dtype=np.float32, copy=True)
        c[:, 3] = p.roughness
        cols.append(c)
        for k in names:
            deltas[k].append(p.targets.get(k, np.zeros((n, 3), np.float32)))
        uvs.append(p.uv if p.uv is not None else np.zeros((n, 2), np.float32))
        normals.append(p.normals if p.normals is not None else
                       vertex_normals(p.vertices, p.faces))
        offset += n
    first = parts[0]
    textured = first.texture is not None or first.normal_texture is not None
    return Part(name, np.concatenate(verts), np.concatenate(faces).astype(np.uint32),
                np.concatenate(cols),
                base_colour=(1.0, 1.0, 1.0, first.base_colour[3] if first.alpha_mode != "OPAQUE"
                             else 1.0),
                roughness=1.0, double_sided=first.double_sided,
                targets={k: np.concatenate(v) for k, v in deltas.items()},
                uv=np.concatenate(uvs) if textured else None, texture=first.texture,
                alpha_mode=first.alpha_mode, alpha_cutoff=first.alpha_cutoff,
                emissive=first.emissive, normal_texture=first.normal_texture,
                normal_scale=first.normal_scale,
                normals=(np.concatenate(normals) if any(p.normals is not None for p in parts)
                         else None))


def corner_sums(faces: np.ndarray, per_face: np.ndarray, n: int) -> np.ndarray:
    """Per vertex, the sum of ``per_face`` (m, k) over the faces it is a
    corner of."""
    out = np.zeros((n, per_face.shape[1]), per_face.dtype)
    for i in range(3):
        for axis in range(per_face.shape[1]):
            out[:, axis] += np.bincount(faces[:, i], per_face[:, axis], minlength=n)
    return out


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (vectorised)."""
    v0, v1, v2 = (vertices[faces[:, i]] for i in range(3))
    fn = np.cross(v1 - v0, v2 - v0)
    n = corner_sums(faces, fn, len(vertices))
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.maximum(length, 1e-12)


# -- channel mapping ------------------------------------------------------

Mapping = dict[str, list[tuple[str, float]]]

# The built-in map: per channel, alternatives tried in order, each a list of
# (target, weight, required); the first whose required targets the head has
# wins. ARKit (both spellings: ICT writes _L/_R, ARKit Left/Right), then
# Rocketbox (head and teeth carry differently named targets, both driven),
# then VRM presets (vrm.py names them VRM:<preset>; 0.x and 1.0 names).
Alternative = tuple[str, list[tuple[str, float, bool]]]
BUILT_IN: dict[str, list[Alternative]] = {
    "mouth_open": [
        ("ARKit", [("jawOpen", 1.0, True)]),
        ("Rocketbox", [("MouthOpen_h", 1.0, True), ("t_MouthOpen_h", 1.0, False)]),
        ("VRM preset", [("VRM:aa", 1.0, True)]),
        ("VRM preset", [("VRM:a", 1.0, True)]),
    ],
    "mouth_stretch": [
        ("ARKit", [("mouthStretch_L", 1.0, True), ("mouthStretch_R", 1.0, True)]),
        # the effort grimace: lips pulled wide over bared teeth
        ("Rocketbox", [("RsmileOpen_h", 0.8, True), ("LsmileOpen_h", 0.8, True),
                       ("Rdisgust_h", 0.4, False), ("Ldisgust_h", 0.4, False)]),
        ("VRM preset", [("VRM:ih", 1.0, True)]),
        ("VRM preset", [("VRM:i", 1.0, True)]),
    ],
    "eye_squint": [
        ("ARKit", [("eyeSquint_L", 1.0, True), ("eyeSquint_R", 1.0, True),
                   ("cheekSquint_L", 0.5, False), ("cheekSquint_R", 0.5, False)]),
        ("Rocketbox", [("Rsquint_h", 0.6, True), ("Lsquint_h", 0.6, True),
                       ("RlowLid_h", 1.0, False), ("LlowLid_h", 1.0, False)]),
        ("VRM preset (approximate: half a blink)", [("VRM:blink", 0.45, True)]),
    ],
    "brows": [
        ("ARKit", [("browDown_L", 1.0, True), ("browDown_R", 1.0, True)]),
        ("Rocketbox", [("RbrowDown_h", 1.0, True), ("LbrowDown_h", 1.0, True),
                       ("RRbrowDown_h", 0.5, False), ("LLbrowDown_h", 0.5, False)]),
        ("VRM preset (approximate: angry)", [("VRM:angry", 0.6, True)]),
    ],
}
CHANNELS = tuple(BUILT_IN)          # the four every head should show
# curves natural variation adds (trainer/variation.py): driven where a head can
BUILT_IN.update({
    "blink": [
        ("ARKit", [("eyeBlink_L", 1.0, True), ("eyeBlink_R", 1.0, True)]),
        ("Rocketbox", [("ReyeClose_h", 1.0, True), ("LeyeClose_h", 1.0, True)]),
        ("VRM preset", [("VRM:blink", 1.0, True)]),
    ],
    "mouth_expiration": [
        ("ARKit", [("mouthFunnel", 0.6, True), ("jawOpen", 0.25, False)]),
        ("Rocketbox", [("UW_U_h", 0.7, True), ("t_UW_U_h", 0.7, False)]),
        ("VRM preset", [("VRM:ou", 0.6, True)]),
        ("VRM preset", [("VRM:o", 0.6, True)]),
        ("approximate: the jaw only", [("jawOpen", 0.3, True)]),
    ],
    "swallow": [
        ("Rocketbox", [("Glotis_h", 1.0, True)]),
    ],
})
EXTRA = tuple(c for c in BUILT_IN if c not in CHANNELS)
# names an exporter gives targets it has no name for: guessed at by order
_UNNAMED = re.compile(r"^(target|key|shape|morph|blendshape)?[ _.\-]*\d+$", re.IGNORECASE)

_SIDE = re.compile(r"(?:[_\-.]?(left|right)|[_\-.]([lr]))$", re.IGNORECASE)


def canonical(name: str) -> str:
    """A target name compared loosely: namespace dropped (``blendShape1.x``),
    case and underscores folded, and Left / _L / Right / _R one spelling."""
    base = re.split(r"[:|]|\.(?=[^.]{3,})", name)[-1]
    side = ""
    m = _SIDE.search(base)
    if m:
        word = (m.group(1) or m.group(2)).lower()
        side = "_l" if word.startswith("l") else "_r"
        base = base[:m.start()]
    return base.replace("_", "").lower() + side


class Head:
    def __init__(self, parts: list[Part], mapping: Mapping | None = None, name: str = "head",
                 source: str = "built-in", file: Path | None = None):
        self.parts = parts
        self.file = file            # the glTF it was read from: an export keeps it whole
        self.name = name
        self.source = source
        self.target_names = sorted({k for p in parts for k in p.targets})
        self.mapping_notes: dict[str, str] = {}
        self.mapping = mapping if mapping is not None else self.default_mapping()
        self.check_mapping(self.mapping)

    # -- mapping ----------------------------------------------------------
    def find_target(self, name: str) -> str | None:
        if name in self.target_names:
            return name
        want = canonical(name)
        for t in self.target_names:
            if canonical(t) == want:
                return t
        return None

    def default_mapping(self) -> Mapping:
        """The built-in map (BUILT_IN); a channel it finds nothing for is
        left empty, and ``mapping_notes`` says how each channel was mapped.
        Channels still empty take targets with no real name (``target_3``,
        ``Key 2``), in order, noted as guessed."""
        out: Mapping = {}
        self.mapping_notes = {}
        for channel, alternatives in BUILT_IN.items():
            out[channel] = []
            self.mapping_notes[channel] = "nothing found"
            for how, entries in alternatives:
                found = [(self.find_target(t), w, req) for t, w, req in entries]
                if any(f is None for f, _, req in found if req):
                    continue
                out[channel] = [(f, w) for f, w, _ in found if f is not None]
                self.mapping_notes[channel] = how
                break
        used = {t for entries in out.values() for t, _ in entries}
        spare = [t for t in self.target_names if t not in used and _UNNAMED.match(t.strip())]
        spare.sort(key=lambda t: int(re.findall(r"\d+", t)[-1]))
        for channel in CHANNELS:
            if not out[channel] and spare:
                out[channel] = [(spare.pop(0), 1.0)]
                self.mapping_notes[channel] = "guessed by order (the targets have no names)"
        for channel in EXTRA:               # a head without blinks simply does not blink
            if not out[channel]:
                del out[channel]
                self.mapping_notes.pop(channel, None)
        return out

    @property
    def unmapped(self) -> list[str]:
        """Channels that drive nothing on this head."""
        return [c for c in CHANNELS if not self.mapping.get(c)]

    def mapping_report(self) -> str:
        """Which targets each channel drives, with which weight and on which
        parts, and which channels found nothing."""
        lines = [f"{self.source}: {len(self.parts)} parts, {len(self.target_names)} morph "
                 "targets"]
        notes = getattr(self, "mapping_notes", {})
        order = CHANNELS + EXTRA
        for channel in sorted(set(CHANNELS) | set(self.mapping), key=lambda c: (
                c not in order, order.index(c) if c in order else 0, c)):
            entries = self.mapping.get(channel, [])
            if not entries:
                lines.append(f"  {channel}: NOTHING FOUND - this channel does not move the "
                             "face (give a mapping file: exertion head --mapping FILE)")
                continue
            lines.append(f"  {channel}: {notes.get(channel, 'mapping file')}")
            for target, weight in entries:
                on = [p.name for p in self.parts if target in p.targets]
                lines.append(f"    {target} x {weight:g}  ({len(on)} part"
                             f"{'s' if len(on) != 1 else ''}: {', '.join(on[:4])}"
                             f"{' ...' if len(on) > 4 else ''})")
        absent = [c for c in EXTRA if c not in self.mapping]
        if absent:
            lines.append(f"  (variation's {', '.join(absent)}: nothing found, not shown)")
        used = {t for entries in self.mapping.values() for t, _ in entries}
        rest = [t for t in self.target_names if t not in used]
        if rest:
            lines.append(f"  not driven: {len(rest)} targets ({', '.join(rest[:12])}"
                         f"{' ...' if len(rest) > 12 else ''})")
        return "\n".join(lines)

    def check_mapping(self, mapping: Mapping, where: str | None = None) -> None:
        for channel, entries in mapping.items():
            for target, weight in entries:
                if not (math.isfinite(weight) and abs(weight) <= MAX_WEIGHT):
                    raise HeadError(f"{where or self.source}: channel {channel}: weight "
                                    f"{weight!r} for {target!r} is not a weight (a finite "
                                    f"number, at most {MAX_WEIGHT:g} either way)")
                if target not in self.target_names:
                    raise HeadError(f"{where or self.source}: channel {channel} maps to morph "
                                    f"target {target!r}, which the head does not have; "
                                    f"targets found: {', '.join(self.target_names) or 'none'}")

    def target_weights(self, channel_values: dict[str, float]) -> dict[str, float]:
        w: dict[str, float] = {}
        for channel, value in channel_values.items():
            for target, weight in self.mapping.get(channel, ()):
                w[target] = w.get(target, 0.0) + float(value) * weight
        return w

    # -- geometry ---------------------------------------------------------
    @property
    def vertex_count(self) -> int:
        return sum(len(p.vertices) for p in self.parts)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        allv = np.concatenate([p.vertices for p in self.parts])
        return allv.min(axis=0), allv.max(axis=0)

    def face_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounding box of what the morph targets move (the face, not the
        neck, shoulders or hair): what the camera frames."""
        moved = []
        for p in self.parts:
            if not p.targets:
                continue
            amount = np.max(np.abs(p._stack), axis=(0, 2))
            top = float(amount.max()) if len(amount) else 0.0
            if top > 0:
                moved.append(p.vertices[amount > 0.15 * top])
        if not moved:
            return self.bounds()
        v = np.concatenate(moved)
        return v.min(axis=0), v.max(axis=0)


def load_mapping(path, head: Head) -> Mapping:
    """A mapping file (TOML)::

        [channels]
        mouth_open = { jawOpen = 1.0 }
        brows = { browDown_L = 1.0, browDown_R = 1.0, browInnerUp_L = -0.3 }
    """
    from pathlib import Path

    path = Path(path)
    data = read_toml(path, HeadError)
    table = data.get("channels")
    if not isinstance(table, dict):
        raise HeadError(f"{path}: expected a [channels] table")
    mapping: Mapping = {}
    for channel, targets in table.items():
        if not isinstance(targets, dict):
            raise HeadError(f"{path}: channels.{channel}: expected a table of target = weight")
        entries = []
        for target, weight in targets.items():
            if not isinstance(weight, (int, float)) or isinstance(weight, bool):
                raise HeadError(f"{path}: channels.{channel}.{target}: expected a number, "
                                f"got {weight!r}")
            if not (math.isfinite(weight) and abs(weight) <= MAX_WEIGHT):
                raise HeadError(f"{path}: channels.{channel}.{target}: {weight!r} is not a "
                                f"weight (a finite number, at most {MAX_WEIGHT:g} either way)")
            found = head.find_target(target)
            if found is None:
                raise HeadError(f"{path}: channels.{channel}: the head has no morph target "
                                f"{target!r}; targets found: {', '.join(head.target_names)}")
            entries.append((found, float(weight)))
        mapping[channel] = entries
    head.check_mapping(mapping, str(path))
    head.mapping_notes = {c: f"mapping file {path.name}" for c in mapping}
    return mapping
