"""A lighter mesh to draw while a pose is changing.

On a software renderer the time of a frame follows the triangle count far
more than the image size, so while faders move the avatar is drawn from a
simplified index buffer and at full detail once the pose holds still.
meshoptimizer's simplifier keeps a subset of the original vertices, so the
same vertex data and morph targets serve both; locking the borders keeps
the lip and eyelid edges where they are.
"""

from __future__ import annotations

import numpy as np

INTERACTIVE_TRIANGLES = 8_000    # a head's triangle budget while interacting


def light_faces(faces: np.ndarray, vertices: np.ndarray, budget: int) -> np.ndarray | None:
    """``faces`` simplified to about ``budget`` triangles; None when they
    are within it already, or cannot be simplified."""
    if len(faces) <= budget or budget < 1:
        return None
    import meshoptimizer

    indices = np.ascontiguousarray(faces, dtype=np.uint32).reshape(-1)
    out = np.zeros_like(indices)
    n = meshoptimizer.simplify(out, indices, np.ascontiguousarray(vertices, np.float32),
                               target_index_count=budget * 3, target_error=0.05,
                               options=meshoptimizer.SIMPLIFY_LOCK_BORDER)
    if n == 0 or n >= len(indices):
        return None
    return out[:n].reshape(-1, 3).copy()


def budgets(triangle_counts: list[int], total: int) -> list[int]:
    """A head's budget shared between its parts by their triangle counts."""
    all_ = sum(triangle_counts)
    if all_ <= total:
        return list(triangle_counts)
    return [max(1, int(total * c / all_)) for c in triangle_counts]
