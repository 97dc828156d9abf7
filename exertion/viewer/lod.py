"""A lighter mesh to draw while a pose is changing.

On a software renderer a frame's time follows the triangle count more than
the image size (at avatar sizes a head's triangles are a few pixels each),
so while faders move the avatar is drawn from a simplified index buffer and
at full detail once the pose holds still. meshoptimizer's simplifier keeps
a subset of the original vertices, so the same vertex data and morph
targets serve both; locking the borders keeps the lip and eyelid edges
where they are. The simplifier also weighs each vertex's normal and how the
morph targets move it: collapsing an edge across a crease, or between a
lip and the cheek beside it, costs more than one across a flat moving
patch, so the light mesh holds its shape in every pose, not only at rest.
Small parts (eyes, teeth, tongue) are cheap and read at a glance: they are
drawn whole.
"""

from __future__ import annotations

import ctypes

import numpy as np

INTERACTIVE_TRIANGLES = 5_000    # a head's triangle budget while interacting
SMALL_PART = 2_000               # groups this small are drawn whole
MOTION_TARGETS = 9               # morph targets weighed by the simplifier (3 numbers each)
NORMAL_WEIGHT = 0.5              # a normal's weight against the motion's (in head sizes)
_MAX_ATTRIBUTES = 32             # meshoptimizer's limit; more is out of bounds


def light_faces(faces: np.ndarray, vertices: np.ndarray, budget: int,
                normals: np.ndarray | None = None, motion=()) -> np.ndarray | None:
    """``faces`` simplified to about ``budget`` triangles; None when they
    are within it already, or cannot be simplified. ``normals`` (n, 3) and
    ``motion`` (morph target deltas, each (n, 3)) are weighed as attributes."""
    if len(faces) <= budget or budget < 1:
        return None
    import meshoptimizer

    indices = np.ascontiguousarray(faces, dtype=np.uint32).reshape(-1)
    positions = np.ascontiguousarray(vertices, np.float32)
    out = np.zeros_like(indices)
    attributes = _attributes(positions, normals, list(motion))
    if attributes is None:
        n = meshoptimizer.simplify(out, indices, positions, target_index_count=budget * 3,
                                   target_error=0.05, options=meshoptimizer.SIMPLIFY_LOCK_BORDER)
    else:
        n = _simplify_with_attributes(out, indices, positions, attributes, budget * 3,
                                      0.05, meshoptimizer.SIMPLIFY_LOCK_BORDER)
    if n == 0 or n >= len(indices):
        return None
    return out[:n].reshape(-1, 3).copy()


def light_parts(faces: np.ndarray, counts: list[int], vertices: np.ndarray,
                part_budgets: list[int], normals: np.ndarray | None = None,
                motion=()) -> np.ndarray | None:
    """A merged group's light faces: its parts (``counts`` faces each, in
    order) whose budget holds them are kept whole, whatever they are drawn
    with; the others are simplified together, to the sum of their budgets
    (the simplifier spends triangles where they matter across them). None
    when nothing is simplified."""
    bounds = np.cumsum([0, *counts])
    whole, rest, budget = [], [], 0
    for a, b, share in zip(bounds[:-1], bounds[1:], part_budgets):
        if share >= b - a:
            whole.append(faces[a:b])
        else:
            rest.append(faces[a:b])
            budget += share
    if not rest:
        return None
    light = light_faces(np.concatenate(rest), vertices, budget, normals, motion)
    if light is None:
        return None
    return np.concatenate([light, *whole]).astype(np.uint32, copy=False)


def _attributes(positions, normals, motion) -> np.ndarray | None:
    columns = []
    if normals is not None:
        columns.append(np.asarray(normals, np.float32) * NORMAL_WEIGHT)
    if motion:
        size = float(np.ptp(positions, axis=0).max()) or 1.0
        columns += [np.asarray(d, np.float32) / size for d in motion[:MOTION_TARGETS]]
    if not columns:
        return None
    return np.ascontiguousarray(np.hstack(columns)[:, :_MAX_ATTRIBUTES], np.float32)


_SIMPLIFY = None


def _simplify_with_attributes(out, indices, positions, attributes, target, error, options):
    """meshopt_simplifyWithAttributes, called with its C signature: the PyPI
    wrapper (0.2.30a0) declares no argument types for it, so its floats and
    sizes would not be passed right."""
    global _SIMPLIFY
    if _SIMPLIFY is None:
        from meshoptimizer._loader import lib_path

        f = ctypes.CDLL(lib_path).meshopt_simplifyWithAttributes
        p, size = ctypes.c_void_p, ctypes.c_size_t
        f.argtypes = [p, p, size, p, size, size, p, size, p, size, p, size, ctypes.c_float,
                      ctypes.c_uint, p]
        f.restype = size
        _SIMPLIFY = f
    k = attributes.shape[1]
    weights = np.ones(k, np.float32)
    return int(_SIMPLIFY(out.ctypes.data, indices.ctypes.data, len(indices),
                         positions.ctypes.data, len(positions), positions.strides[0],
                         attributes.ctypes.data, attributes.strides[0], weights.ctypes.data, k,
                         None, target, error, options, None))


def motion_targets(part, preferred=()) -> list[np.ndarray]:
    """The deltas the simplifier weighs: the targets named in ``preferred``
    (what the channels drive) first, then the others, each by how far it
    moves a vertex; at most MOTION_TARGETS."""
    names = list(part._names)
    if not names:
        return []
    reach = np.abs(part._stack).max(axis=(1, 2))
    order = sorted(range(len(names)), key=lambda i: (names[i] not in preferred, -reach[i]))
    return [part._stack[i] for i in order[:MOTION_TARGETS] if reach[i] > 0]


def budgets(triangle_counts: list[int], total: int) -> list[int]:
    """A head's budget shared between its parts by their triangle counts;
    parts of SMALL_PART triangles or fewer are kept whole while they take
    no more than half of it."""
    all_ = sum(triangle_counts)
    if all_ <= total:
        return list(triangle_counts)
    small = sum(c for c in triangle_counts if c <= SMALL_PART)
    if small > total // 2 or small == all_:
        return [max(1, int(total * c / all_)) for c in triangle_counts]
    room = total - small
    return [c if c <= SMALL_PART else max(1, int(room * c / (all_ - small)))
            for c in triangle_counts]
