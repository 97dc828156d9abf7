"""All-intra proxies: for long-GOP originals (action cameras), a copy in
which every frame is a keyframe decodes any frame on its own."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

from exertion.io.atomic import fsync_folder
from exertion.io.video_index import _open, build_index


def make_proxy(path: str | Path, out: str | Path, height: int = 480, progress=None) -> Path:
    """An all-intra H.264 copy (every frame a keyframe) with the same frame
    timestamps, so that any frame decodes on its own. ``progress(done,
    total)`` is called as frames are written."""
    import av

    path, out = Path(path), Path(out)
    index, facts = build_index(path)
    src = _open(path)
    vs = src.streams.video[0]
    vs.thread_type = "AUTO"
    h = min(height, facts["height"]) // 2 * 2
    w = int(round(facts["width"] * h / facts["height"] / 2)) * 2
    tmp = out.with_name(f".{out.name}.partial.mp4")
    dst = av.open(str(tmp), "w")
    try:
        os_ = dst.add_stream("libx264", rate=Fraction(vs.average_rate or index.fps))
        os_.width, os_.height, os_.pix_fmt = w, h, "yuv420p"
        os_.time_base = vs.time_base
        os_.codec_context.gop_size = 1
        os_.options = {"crf": "23", "preset": "veryfast", "tune": "fastdecode",
                       "x264-params": "keyint=1:min-keyint=1:scenecut=0:bframes=0"}
        done = 0
        total = len(index)
        for frame in src.decode(vs):
            if frame.pts is None:
                continue
            f = frame.reformat(width=w, height=h, format="yuv420p")
            f.pts = frame.pts
            f.time_base = vs.time_base
            for packet in os_.encode(f):
                dst.mux(packet)
            done += 1
            if progress is not None:
                progress(done, total)
        for packet in os_.encode(None):
            dst.mux(packet)
    finally:
        dst.close()
        src.close()
    tmp.replace(out)
    fsync_folder(out.parent)
    return out
