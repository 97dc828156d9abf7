"""Figures for reports: matplotlib without a screen, saved atomically (a
report folder never holds half a PNG)."""

from __future__ import annotations

import io
from pathlib import Path

from exertion.io.atomic import atomic_write_bytes


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path, dpi: int = 100) -> Path:
    """Lay out, write as PNG, close."""
    plt = pyplot()
    path = Path(path)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path


def save_image(rgb, path) -> Path:
    """An RGB(A) image array as a PNG, atomically."""
    from PIL import Image

    path = Path(path)
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    atomic_write_bytes(path, buf.getvalue())
    return path
