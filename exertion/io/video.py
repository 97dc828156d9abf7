"""Video files: metadata and frame-exact, fast access (PyAV).

PyAV is used rather than OpenCV: it exposes every packet's timestamp and
keyframe flag, which frame-exact seeking needs, and it reads every format
FFmpeg does without a system ffmpeg (bench/video_seek.py measures both).

``VideoSource`` builds a keyframe index by demuxing once (no decoding),
answers ``frame(i)`` by seeking to the keyframe at or before frame i and
decoding forward, and keeps decoded frames in an LRU cache so that stepping
back within a group of pictures is instant. A background thread prefetches
in the playing direction with its own decoder, so a request never waits
for more than its own frame. For long-GOP sources (action cameras) an
all-intra proxy (``make_proxy``) makes every frame its own keyframe.

Frame times are on the video clock: frame 0 is at 0 s.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from exertion.errors import InputError
from exertion.latest import Latest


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


# Frames kept behind a requested one (a decode passes them anyway): stepping
# back over them is then instant.
KEEP_BEHIND = 90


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


class _LRU:
    def __init__(self, budget_bytes: int):
        self.budget = budget_bytes
        self.used = 0
        self.items: OrderedDict[int, np.ndarray] = OrderedDict()
        self.lock = threading.Lock()

    def get(self, i):
        with self.lock:
            img = self.items.get(i)
            if img is not None:
                self.items.move_to_end(i)
            return img

    def __contains__(self, i):
        with self.lock:
            return i in self.items

    def put(self, i, img):
        with self.lock:
            if i in self.items:
                self.items.move_to_end(i)
                return
            self.items[i] = img
            self.used += img.nbytes
            while self.used > self.budget and len(self.items) > 1:
                _, old = self.items.popitem(last=False)
                self.used -= old.nbytes


class _Decoder:
    """One container + decoder, positioned somewhere in the stream."""

    def __init__(self, path: Path, index: FrameIndex, rotation: int):
        self.path = path
        self.index = index
        self.rotation = rotation
        self.container = _open(path)
        self.stream = self.container.streams.video[0]
        self.stream.thread_type = "AUTO"
        self._iter = None
        self._pending = None
        self._floor = 0
        self._pos = {int(p): i for i, p in enumerate(index.pts)}

    def close(self):
        self.container.close()

    def _rgb(self, frame) -> np.ndarray:
        img = frame.to_ndarray(format="rgb24")
        if self.rotation:
            img = np.ascontiguousarray(np.rot90(img, k=self.rotation // 90))
        return img

    def _restart(self):
        """Back to the start of the file (a fresh demuxer, no seek)."""
        self.container.close()
        self.container = _open(self.path)
        self.stream = self.container.streams.video[0]
        self.stream.thread_type = "AUTO"

    def seek_before(self, target: int):
        """Position the decoder so that frame ``target`` is still ahead.

        Container seeks land on a keyframe, but some demuxers (MPEG program
        streams) land late; then an earlier keyframe is tried, and in the end
        the file is read from its start."""
        import av

        idx = self.index
        target_pts = int(idx.pts[target])
        k = int(np.searchsorted(idx.key_pts, target_pts, side="right")) - 1
        k = max(k, 0)
        while True:
            kp = int(idx.key_pts[k])
            if k == 0:
                self._restart()
            else:
                self.container.seek(kp, stream=self.stream, backward=True, any_frame=False)
            self._iter = self.container.decode(self.stream)
            self._floor = kp if k > 0 else -(2 ** 62)
            self._pending = None
            try:
                first = self._next_frame()
            except StopIteration:
                first = None
            except av.FFmpegError as e:
                raise VideoError(f"{self.path}: cannot decode ({_reason(e)})") from None
            if first is not None and (first.pts is None or first.pts <= target_pts or k == 0):
                self._pending = first
                return
            k = max(k - 2, 0)

    def _next_frame(self):
        if self._pending is not None:
            f, self._pending = self._pending, None
            return f
        return next(self._iter)

    def frames(self):
        """Decoded frames from the current position: (index, frame)."""
        import av

        while True:
            try:
                frame = self._next_frame()
            except StopIteration:
                return
            except av.FFmpegError as e:
                raise VideoError(f"{self.path}: cannot decode ({_reason(e)})") from None
            if frame.pts is None or frame.pts < self._floor:
                continue  # leading frames of an open GOP reference the previous one
            i = self._pos.get(int(frame.pts))
            if i is None:
                continue
            yield i, frame

    def decode_range(self, target: int, cache: _LRU, stop=None,
                     keep_from: int | None = None) -> np.ndarray | None:
        """Decode from the keyframe before ``target`` up to it, caching the
        frames from ``keep_from`` (default: ``target - KEEP``) on."""
        start = target if keep_from is None else max(min(keep_from, target), 0)
        if keep_from is None:
            keep_from = target - KEEP_BEHIND
        # carry on from where the decoder is when that is on the way to
        # ``start`` (no keyframe in between); otherwise seek
        if self._iter is None or self.next_index is None or not (
                self.next_index <= start and
                self.index.keyframe_before(start) <= self.index.pts[self.next_index]):
            self.seek_before(start)
        for i, frame in self.frames():
            self.next_index = i + 1
            if i > target:
                break
            img = cache.get(i) if i >= keep_from else None
            if img is None and i >= keep_from:
                img = self._rgb(frame)
                cache.put(i, img)
            if i == target:
                return img
            if stop is not None and stop():
                return None
        self.next_index = None
        return cache.get(target)

    next_index: int | None = None


class VideoSource:
    """Frame-exact access to a video, in both directions.

    Parameters
    ----------
    path : str or Path
        Any container and codec FFmpeg (PyAV) reads.
    cache_mb : int
        The decoded-frame cache (LRU); frames decoded on the way to a target
        are kept, so stepping back is instant.
    proxy : str or Path, optional
        An all-intra copy (``make_proxy``) decoded instead, for long-GOP
        originals; it must have the same frames.
    prefetch : bool
        Decode ahead of the playhead on a thread of its own (in the playing
        direction, told by ``hint``).
    prefetch_frames : int
        How far ahead.

    Attributes
    ----------
    index : PacketIndex
        Every frame's timestamp and keyframe, from demuxing once.
    info : VideoInfo
        Frame count, rate, size, duration, audio.

    Raises
    ------
    VideoError
        A missing, truncated or undecodable file, named with what is wrong.

    Examples
    --------
    >>> with VideoSource("video.mp4") as v:          # doctest: +SKIP
    ...     rgb = v.frame(120)                        # (h, w, 3) uint8
    """

    def __init__(self, path: str | Path, cache_mb: int = 1024, proxy: str | Path | None = None,
                 prefetch: bool = True, prefetch_frames: int = 45):
        self.path = Path(path)
        self.index, facts = build_index(self.path)
        self._facts = facts
        decode_path = self.path
        if proxy is not None:
            proxy = Path(proxy)
            pindex, _ = build_index(proxy)
            if len(pindex) != len(self.index):
                raise VideoError(f"{proxy}: proxy has {len(pindex)} frames, {self.path.name} "
                                 f"has {len(self.index)}: make it again")
            decode_path = proxy
            self._decode_index = pindex
        else:
            self._decode_index = self.index
        self.decode_path = decode_path
        self._cache = _LRU(cache_mb * 1024 * 1024)
        self.rotation = 0
        self._fg = _Decoder(decode_path, self._decode_index, 0)
        first = self._first_frame()
        self.rotation = first[1]
        self._fg.rotation = self.rotation
        self._lock = threading.Lock()
        declared = facts["declared_frames"]
        if declared and len(self.index) < declared - 1:
            self._fg.close()
            raise VideoError(f"{self.path}: truncated: {len(self.index)} of {declared} frames "
                             "are in the file")
        self.info = VideoInfo(self.path, self.index.fps, len(self.index),
                              len(self.index) / self.index.fps, facts["width"], facts["height"],
                              self.rotation, facts["has_audio"], facts["codec"], facts["start"],
                              len(self.index.key_pts))
        self._prefetcher = _Prefetcher(self, prefetch_frames) if prefetch else None

    def _first_frame(self):
        self._fg.seek_before(0)
        for i, frame in self._fg.frames():
            rot = int(round(getattr(frame, "rotation", 0) or 0)) % 360
            rot = (-rot) % 360  # FFmpeg's display rotation is counter-clockwise
            self._fg.next_index = i + 1
            return i, rot
        raise VideoError(f"{self.path}: no frame could be decoded")

    # -- facts -------------------------------------------------------------
    @property
    def frame_count(self) -> int:
        return len(self.index)

    @property
    def fps(self) -> float:
        return self.index.fps

    def time_of(self, i: int) -> float:
        return float(self.index.time_of(i))

    def index_at(self, t: float) -> int:
        return self.index.index_at(t)

    # -- frames ------------------------------------------------------------
    def frame(self, i: int) -> np.ndarray:
        """The decoded RGB frame i (H x W x 3 uint8), exact."""
        if not 0 <= i < len(self.index):
            raise IndexError(f"frame {i} is outside 0..{len(self.index) - 1}")
        img = self._cache.get(i)
        if img is None:
            with self._lock:
                img = self._cache.get(i)
                if img is None:
                    img = self._fg.decode_range(i, self._cache)
        if img is None:
            raise VideoError(f"{self.path}: frame {i} could not be decoded")
        return img

    def frame_at(self, t: float) -> tuple[int, np.ndarray]:
        i = self.index_at(t)
        return i, self.frame(i)

    def cached(self, i: int) -> bool:
        return i in self._cache

    def hint(self, i: int, direction: int = 1) -> None:
        """Tell the prefetcher where the playhead is and which way it moves."""
        if self._prefetcher is not None:
            self._prefetcher.hint(i, direction)

    def close(self) -> None:
        if self._prefetcher is not None:
            self._prefetcher.stop()
        with self._lock:
            self._fg.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class _Prefetcher:
    """Decodes ahead of the playhead (or the group before it, backwards) on
    its own thread and decoder, into the shared cache."""

    def __init__(self, source: VideoSource, frames: int):
        self.source = source
        self.frames = frames
        self._box = Latest()
        self._thread = threading.Thread(target=self._run, name="video-prefetch", daemon=True)
        self._thread.start()

    def hint(self, i: int, direction: int) -> None:
        self._box.put((i, 1 if direction >= 0 else -1))

    def stop(self) -> None:
        self._box.stop()
        self._thread.join(timeout=5)

    def _run(self):
        src = self.source
        dec = _Decoder(src.decode_path, src._decode_index, src.rotation)
        try:
            while (want := self._box.take()) is not None:
                i, direction = want
                n = len(src.index)
                if direction > 0:
                    targets = range(i + 1, min(i + 1 + self.frames, n))
                else:
                    targets = range(max(i - self.frames, 0), i)
                missing = [j for j in targets if not src.cached(j)]
                if not missing:
                    continue
                try:
                    dec.decode_range(max(missing), src._cache,
                                     stop=lambda: self._box.newer_waiting,
                                     keep_from=min(missing))
                except VideoError:
                    continue
        finally:
            dec.close()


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


def make_proxy(path: str | Path, out: str | Path, height: int = 480, progress=None) -> Path:
    """An all-intra H.264 copy (every frame a keyframe) with the same frame
    timestamps, so that any frame decodes on its own. ``progress(done,
    total)`` is called as frames are written."""
    import av

    from exertion.io.atomic import fsync_folder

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
