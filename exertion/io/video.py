"""Video files: metadata now; frame-exact access comes with VideoSource.

PyAV reads every container and codec FFmpeg does, without a system ffmpeg.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

from exertion.errors import InputError


class VideoError(InputError):
    """A video that cannot be used, with the file and the reason."""


@dataclass(frozen=True)
class VideoInfo:
    path: Path
    fps: float
    frame_count: int
    duration_s: float
    width: int
    height: int
    rotation: int
    has_audio: bool
    codec: str
    start_time_s: float = 0.0


def probe(path: str | Path) -> VideoInfo:
    import av

    path = Path(path)
    if not path.is_file():
        raise VideoError(f"{path}: no such file")
    try:
        container = av.open(str(path))
    except av.FFmpegError as e:
        raise VideoError(f"{path}: not a readable video ({_reason(e)})") from None
    try:
        if not container.streams.video:
            raise VideoError(f"{path}: no video stream")
        vs = container.streams.video[0]
        rate = vs.average_rate or vs.guessed_rate or vs.base_rate
        if not rate:
            raise VideoError(f"{path}: the video stream has no frame rate")
        fps = float(rate)
        tb = vs.time_base or Fraction(1, 1)
        duration = None
        if vs.duration is not None:
            duration = float(vs.duration * tb)
        elif container.duration is not None:
            duration = container.duration / 1_000_000
        frames = vs.frames or (round(duration * fps) if duration else 0)
        if not frames:
            raise VideoError(f"{path}: the video has no frames")
        if duration is None:
            duration = frames / fps
        start = float(vs.start_time * tb) if vs.start_time is not None else 0.0
        rotation = 0
        try:
            rotation = int(round(getattr(vs.codec_context, "rotation", 0) or 0)) % 360
        except (TypeError, ValueError):
            rotation = 0
        return VideoInfo(path, fps, int(frames), duration, vs.codec_context.width,
                         vs.codec_context.height, rotation, bool(container.streams.audio),
                         vs.codec_context.name, start)
    finally:
        container.close()


def _reason(e) -> str:
    msg = getattr(e, "strerror", None) or str(e)
    return str(msg).split(": '")[0]
