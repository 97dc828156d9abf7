"""A Head: mesh parts with named morph targets, and the channel mapping
that says which targets a channel drives.

Several parts may carry the same target (a jaw opening moves the skin and
the lower teeth); a channel drives every part's target of that name.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from exertion.errors import InputError
from exertion.tomlfile import read_toml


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

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float32)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.uint32)
        n = len(self.vertices)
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
            self._n0 = n0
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


def merge_parts(parts: list[Part], name: str = "merged") -> Part:
    """One part holding several (fewer draws per frame). Vertex colours carry
    each part's colour; their alpha carries its roughness."""
    verts, faces, cols = [], [], []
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
        offset += n
    return Part(name, np.concatenate(verts), np.concatenate(faces).astype(np.uint32),
                np.concatenate(cols), roughness=1.0,
                double_sided=parts[0].double_sided if parts else False,
                targets={k: np.concatenate(v) for k, v in deltas.items()})


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (vectorised)."""
    v0, v1, v2 = (vertices[faces[:, i]] for i in range(3))
    fn = np.cross(v1 - v0, v2 - v0)
    n = np.zeros_like(vertices)
    for i in range(3):
        for axis in range(3):
            n[:, axis] += np.bincount(faces[:, i], fn[:, axis], minlength=len(vertices))
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.maximum(length, 1e-12)


# -- channel mapping ------------------------------------------------------

Mapping = dict[str, list[tuple[str, float]]]

# The default for heads named the ARKit way (ICT writes _L/_R, ARKit Left/Right).
ARKIT_MAPPING: dict[str, list[tuple[str, float, bool]]] = {
    # channel: [(canonical target, weight, required)]
    "mouth_open": [("jawOpen", 1.0, True)],
    "mouth_stretch": [("mouthStretch_L", 1.0, True), ("mouthStretch_R", 1.0, True)],
    "eye_squint": [("eyeSquint_L", 1.0, True), ("eyeSquint_R", 1.0, True),
                   ("cheekSquint_L", 0.5, False), ("cheekSquint_R", 0.5, False)],
    "brows": [("browDown_L", 1.0, True), ("browDown_R", 1.0, True)],
}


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
                 source: str = "built-in"):
        self.parts = parts
        self.name = name
        self.source = source
        self.target_names = sorted({k for p in parts for k in p.targets})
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
        """The ARKit mapping; a required target the head lacks is an error."""
        out: Mapping = {}
        for channel, entries in ARKIT_MAPPING.items():
            out[channel] = []
            for target, weight, required in entries:
                found = self.find_target(target)
                if found is None:
                    if required:
                        raise HeadError(
                            f"{self.source}: channel {channel} needs morph target {target} "
                            f"(default ARKit mapping), which this head lacks; targets found: "
                            f"{', '.join(self.target_names) or 'none'}. Give a mapping file.")
                    continue
                out[channel].append((found, weight))
        return out

    def check_mapping(self, mapping: Mapping, where: str | None = None) -> None:
        for channel, entries in mapping.items():
            for target, _ in entries:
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
            found = head.find_target(target)
            if found is None:
                raise HeadError(f"{path}: channels.{channel}: the head has no morph target "
                                f"{target!r}; targets found: {', '.join(head.target_names)}")
            entries.append((found, float(weight)))
        mapping[channel] = entries
    head.check_mapping(mapping, str(path))
    return mapping
