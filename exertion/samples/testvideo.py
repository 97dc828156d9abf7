"""Videos for tests: frames that carry their own index in pixels (for
frame-exact tests), and short or scaled copies of a sample's video.

Bit b of the frame index is a block in the top row: white for 1, black for
0, large enough to survive lossy compression. The rest of the picture moves
so that the encoder has real work (motion, B-frames).
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np

BITS = 16


def _block(width: int) -> int:
    return max(8, width // (BITS + 4)) // 2 * 2


def index_frame(i: int, width: int, height: int) -> np.ndarray:
    y, x = np.mgrid[0:height, 0:width]
    img = np.empty((height, width, 3), np.uint8)
    img[..., 0] = ((x + 3 * i) % 256)
    img[..., 1] = ((y + 2 * i) % 256)
    img[..., 2] = (((x // 40 + y // 40 + i // 10) % 2) * 160 + 40)
    b = _block(width)
    for bit in range(BITS):
        on = (i >> bit) & 1
        img[0:b, (bit + 1) * b:(bit + 2) * b] = 255 if on else 0
    return img


def read_index(img: np.ndarray) -> int:
    b = _block(img.shape[1])
    value = 0
    for bit in range(BITS):
        m = img[b // 4:3 * b // 4, (bit + 1) * b + b // 4:(bit + 2) * b - b // 4].mean()
        value |= (1 if m > 127 else 0) << bit
    return value


def write_index_video(path: str | Path, frames: int, width: int = 320, height: int = 240,
                      fps: int = 30, gop: int = 30, bframes: int = 2, codec: str = "libx264",
                      audio=False) -> Path:
    """``audio``: True for a 440 Hz tone, or mono float samples at 48 kHz."""
    import av

    path = Path(path)
    out = av.open(str(path), "w")
    vs = out.add_stream(codec, rate=fps)
    vs.width, vs.height, vs.pix_fmt = width, height, "yuv420p"
    vs.codec_context.gop_size = gop
    if codec == "libx264":
        vs.options = {"preset": "ultrafast" if width > 640 else "veryfast", "crf": "20",
                      "x264-params": f"keyint={gop}:min-keyint={gop}:scenecut=0:bframes={bframes}"}
    a = None
    if audio is not False and audio is not None:
        a = out.add_stream("aac", rate=48000)
        a.layout = "mono"
    for i in range(frames):
        f = av.VideoFrame.from_ndarray(index_frame(i, width, height), format="rgb24")
        f.pts = i
        f.time_base = Fraction(1, fps)
        for p in vs.encode(f):
            out.mux(p)
    for p in vs.encode(None):
        out.mux(p)
    if a is not None:
        if audio is True:
            t = np.arange(int(frames / fps * 48000)) / 48000
            samples = (0.1 * np.sin(2 * np.pi * 440 * t)).astype(np.float32)
        else:
            samples = np.clip(np.asarray(audio, dtype=np.float32), -1, 1)
        n = len(samples)
        for start in range(0, n, 1024):
            chunk = samples[start:start + 1024]
            af = av.AudioFrame.from_ndarray(chunk[None, :], format="flt", layout="mono")
            af.sample_rate = 48000
            af.pts = start
            for p in a.encode(af):
                out.mux(p)
        for p in a.encode(None):
            out.mux(p)
    out.close()
    return path


def copy_clip(src: str | Path, dst: str | Path, seconds: float, size: tuple[int, int] | None = None,
              fps: int = 30) -> int:
    """The first ``seconds`` of a video re-encoded (H.264, no sound), scaled to
    ``size`` (w, h) if given: short and large clips of a sample for tests and
    benchmarks. Returns the frame count."""
    import av
    import cv2

    inp = av.open(str(src))
    out = av.open(str(dst), "w")
    vs = None
    n = 0
    for frame in inp.decode(video=0):
        if n >= seconds * fps:
            break
        img = frame.to_ndarray(format="rgb24")
        if size is not None:
            img = cv2.resize(img, size, interpolation=cv2.INTER_CUBIC)
        if vs is None:
            vs = out.add_stream("libx264", rate=fps)
            vs.width, vs.height, vs.pix_fmt = img.shape[1], img.shape[0], "yuv420p"
        f = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")
        f.pts, f.time_base = n, Fraction(1, fps)
        for p in vs.encode(f):
            out.mux(p)
        n += 1
    if vs is not None:
        for p in vs.encode(None):
            out.mux(p)
    out.close()
    inp.close()
    return n
