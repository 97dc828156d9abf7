"""VRM expressions as morph targets.

A ``.vrm`` is a GLB whose expressions (VRM 0.x ``extensions.VRM.
blendShapeMaster.blendShapeGroups``, VRM 1.0 ``extensions.VRMC_vrm.
expressions``) each blend several morph targets with weights. Each
expression becomes one target named ``VRM:<name>`` (``VRM:aa``,
``VRM:blink``...) on every part it moves, so the channel mapping can
drive VRoid avatars by their presets; their ARKit "PerfectSync" shapes,
where present, are ordinary targets and are preferred by the mapping.
"""

from __future__ import annotations

import math

import numpy as np

PREFIX = "VRM:"


def expressions(gltf) -> dict[str, list[tuple[str, int, int, float]]]:
    """name -> [("mesh" or "node", index, target index, weight 0-1)]."""
    ext = gltf.extensions or {}
    out: dict[str, list] = {}
    vrm0 = ext.get("VRM")
    if isinstance(vrm0, dict):
        groups = (vrm0.get("blendShapeMaster") or {}).get("blendShapeGroups") or []
        for grp in groups if isinstance(groups, list) else []:
            if not isinstance(grp, dict):
                continue
            preset = grp.get("presetName")
            name = preset if isinstance(preset, str) and preset not in ("", "unknown") \
                else grp.get("name")
            if not isinstance(name, str) or not name:
                continue
            for b in grp.get("binds") or []:
                if isinstance(b, dict) and isinstance(b.get("mesh"), int) and \
                        isinstance(b.get("index"), int):
                    w = _weight(b.get("weight", 100), 100.0)
                    if w is not None:
                        out.setdefault(name, []).append(("mesh", b["mesh"], b["index"], w))
    vrm1 = ext.get("VRMC_vrm")
    if isinstance(vrm1, dict):
        table = vrm1.get("expressions") or {}
        for kind in ("preset", "custom"):
            group = table.get(kind) if isinstance(table, dict) else None
            for name, e in (group.items() if isinstance(group, dict) else ()):
                if not isinstance(e, dict):
                    continue
                for b in e.get("morphTargetBinds") or []:
                    if isinstance(b, dict) and isinstance(b.get("node"), int) and \
                            isinstance(b.get("index"), int):
                        w = _weight(b.get("weight", 1.0), 1.0)
                        if w is not None:
                            out.setdefault(str(name), []).append(
                                ("node", b["node"], b["index"], w))
    return out


def _weight(w, full: float) -> float | None:
    """A bind's weight on 0-1 (VRM 0 counts to 100, VRM 1 to 1), or None for
    one that is no number (NaN, infinity, text): that bind is left out."""
    if not isinstance(w, (int, float)) or isinstance(w, bool) or not math.isfinite(w):
        return None
    return min(max(float(w) / full, 0.0), 1.0)


def add_expressions(gltf, specs) -> None:
    """Add each expression as a ``VRM:<name>`` target to the parts it binds."""
    for name, binds in expressions(gltf).items():
        for spec in specs:
            total = None
            for kind, index, target, weight in binds:
                if (spec.mesh if kind == "mesh" else spec.node) != index:
                    continue
                if not 0 <= target < len(spec.target_order):
                    continue                     # a bind to a target the primitive lacks
                d = spec.targets.get(spec.target_order[target])
                if d is None:
                    continue
                total = weight * d if total is None else total + weight * d
            if total is not None and np.any(total):
                spec.targets[PREFIX + name] = total.astype(np.float32)
