"""Strict JSON for files and output others read: a value that is not a
finite number is written as null (JSON has no NaN or Infinity, and most
readers refuse Python's extension)."""

from __future__ import annotations

import json
import math


def finite(obj):
    """``obj`` with every non-finite float (and numpy scalar) made None."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):   # numpy scalars
        return finite(obj.item())
    if hasattr(obj, "tolist"):                                      # numpy arrays
        return finite(obj.tolist())
    return obj


def dumps(obj, **kw) -> str:
    return json.dumps(finite(obj), allow_nan=False, **kw)
