"""A video's frames without decoding them: the packet index (every frame's
timestamp and keyframe flag, from demuxing once), the facts of its streams,
and the checks that name a truncated or unreadable file.

PyAV is used rather than OpenCV: it exposes every packet's timestamp and
keyframe flag, which frame-exact seeking needs, and it reads every format
FFmpeg does without a system ffmpeg (bench/video_seek.py measures both).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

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
    keyframes: int = 0

    @property
    def mean_gop(self) -> float:
        return self.frame_count / max(self.keyframes, 1)


def _open(path: Path):
    import av

    if not path.is_file():
        raise VideoError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise VideoError(f"{path}: empty file")
    try:
        container = av.open(str(path))
    except av.FFmpegError as e:
        with open(path, "rb") as f:
            head = f.read(12)
        if head[4:8] == b"ftyp":
            raise VideoError(f"{path}: an MP4/MOV file without its index (moov box): it is "
                             "truncated or was not finalised by the camera") from None
        raise VideoError(f"{path}: not a readable video ({_reason(e)})") from None
    if not container.streams.video:
        container.close()
        raise VideoError(f"{path}: no video stream")
    return container


def _reason(e) -> str:
    msg = getattr(e, "strerror", None) or str(e)
    return str(msg).split(": '")[0]


@dataclass
class FrameIndex:
    pts: np.ndarray          # presentation timestamps of every frame, sorted
    key_pts: np.ndarray      # timestamps of keyframes, sorted
    time_base: Fraction
    fps: float

    def __len__(self):
        return len(self.pts)

    def time_of(self, i):
        return (self.pts[i] - self.pts[0]) * float(self.time_base)

    def index_at(self, t: float) -> int:
        """The frame on screen at video time t (clamped to the video)."""
        ticks = self.pts[0] + t / float(self.time_base)
        i = int(np.searchsorted(self.pts, ticks + 0.5 / self.fps / float(self.time_base) * 0.01,
                                side="right")) - 1
        return min(max(i, 0), len(self.pts) - 1)

    def keyframe_before(self, i: int) -> int:
        """Timestamp of the keyframe at or before frame i."""
        k = int(np.searchsorted(self.key_pts, self.pts[i], side="right")) - 1
        return int(self.key_pts[max(k, 0)])

    def group_start(self, i: int) -> int:
        """Index of the first frame shown from the keyframe at or before
        frame i (the start of i's group)."""
        return int(np.searchsorted(self.pts, self.keyframe_before(i), side="left"))


def build_index(path: Path, container=None) -> tuple[FrameIndex, dict]:
    """Demux every packet of the video stream once (no decoding)."""
    import av

    own = container is None
    container = container or _open(path)
    try:
        vs = container.streams.video[0]
        pts, keys = [], []
        corrupt = 0
        end = 0  # furthest byte any packet reaches
        last_video_end = 0
        try:
            for packet in container.demux():
                if packet.size == 0:
                    continue
                if packet.pos is not None and packet.pos >= 0:
                    end = max(end, packet.pos + packet.size)
                if packet.stream.index != vs.index or packet.pts is None:
                    continue
                pts.append(packet.pts)
                if packet.pos is not None and packet.pos >= 0:
                    last_video_end = max(last_video_end, packet.pos + packet.size)
                if packet.is_keyframe:
                    keys.append(packet.pts)
                if packet.is_corrupt:
                    corrupt += 1
        except av.FFmpegError as e:
            raise VideoError(f"{path}: unreadable after {len(pts)} frames ({_reason(e)})") \
                from None
        if not pts:
            raise VideoError(f"{path}: the video has no frames")
        rate = vs.average_rate or vs.guessed_rate or vs.base_rate
        if not rate:
            raise VideoError(f"{path}: the video stream has no frame rate")
        if container.format.name == "mpeg":
            cut = mpeg_ps_cut(path)
            if cut is not None:
                raise VideoError(f"{path}: truncated: the MPEG program stream breaks off at "
                                 f"byte {cut} (cut while copying or recording?)")
        p = np.unique(np.asarray(pts, dtype=np.int64))
        k = np.unique(np.asarray(keys or [pts[0]], dtype=np.int64))
        facts = {"declared_frames": vs.frames or 0, "corrupt_packets": corrupt,
                 "codec": vs.codec_context.name, "width": vs.codec_context.width,
                 "height": vs.codec_context.height, "has_audio": bool(container.streams.audio),
                 "start": float(vs.start_time * vs.time_base) if vs.start_time is not None else 0.0}
        return FrameIndex(p, k, vs.time_base, float(rate)), facts
    finally:
        if own:
            container.close()


def mpeg_ps_cut(path: Path) -> int | None:
    """Where an MPEG program stream breaks off, or None when its last packet
    is whole. The format has no index, so a cut file demuxes as a shorter
    one whose last frame is silently damaged; walking the packet lengths from
    the last pack header to the end of the file shows the cut."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        tail_start = max(0, size - (1 << 20))
        f.seek(tail_start)
        data = f.read()
    pack = data.rfind(b"\x00\x00\x01\xba")
    if pack < 0:
        return None if tail_start else 0
    pos = pack
    n = len(data)
    while pos < n:
        if n - pos < 4 or data[pos:pos + 3] != b"\x00\x00\x01":
            # trailing padding bytes after the last packet are fine
            return None if set(data[pos:]) <= {0xFF, 0x00} else tail_start + pos
        code = data[pos + 3]
        if code == 0xB9:  # program end code
            return None
        if code == 0xBA:  # pack header: MPEG-1 (12 bytes) or MPEG-2 (14 + stuffing)
            if n - pos < 12:
                return tail_start + pos
            if data[pos + 4] >> 6 == 0b01:
                if n - pos < 14:
                    return tail_start + pos
                pos += 14 + (data[pos + 13] & 0x07)
            else:
                pos += 12
            continue
        if n - pos < 6:
            return tail_start + pos
        length = int.from_bytes(data[pos + 4:pos + 6], "big")
        if pos + 6 + length > n:
            return tail_start + pos
        pos += 6 + length
    return None


def probe(path: str | Path) -> VideoInfo:
    """Metadata without decoding more than one frame."""
    path = Path(path)
    container = _open(path)
    try:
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
        return VideoInfo(path, fps, int(frames), duration, vs.codec_context.width,
                         vs.codec_context.height, 0, bool(container.streams.audio),
                         vs.codec_context.name, start)
    finally:
        container.close()
