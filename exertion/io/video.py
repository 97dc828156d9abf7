"""Video files: frame-exact, fast access (PyAV).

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
from pathlib import Path

import numpy as np

from exertion.io.video_index import (FrameIndex, VideoError, VideoInfo, _open, _reason,
                                     build_index, mpeg_ps_cut, probe)
from exertion.io.video_proxy import make_proxy
from exertion.latest import Latest
from exertion.priority import background_thread

__all__ = ["VideoSource", "VideoError", "VideoInfo", "FrameIndex", "build_index", "probe",
           "make_proxy", "mpeg_ps_cut"]


# Frames kept behind a requested one (a decode passes them anyway): stepping
# back over them is then instant.
KEEP_BEHIND = 90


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

    def drop_above(self, i: int) -> None:
        """Forget the frames after i: played backwards past them, they are
        the least likely to be wanted again (most recently shown, though,
        so least-recently-used order would keep them and drop the frames
        about to be shown)."""
        with self.lock:
            for j in [j for j in self.items if j > i]:
                self.used -= self.items.pop(j).nbytes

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

    def iter_frames(self, start: int = 0, stop: int | None = None):
        """Every frame from ``start`` to before ``stop``, in order: (index, RGB).

        For a pass over the whole video (analysis): a decoder of its own,
        no cache, no seeking after the first; the viewer's frames are not
        disturbed. A frame the file cannot decode is skipped."""
        stop = len(self.index) if stop is None else min(stop, len(self.index))
        if start >= stop:
            return
        dec = _Decoder(self.decode_path, self._decode_index, self.rotation)
        try:
            dec.seek_before(start)
            for i, frame in dec.frames():
                if i >= stop:
                    break
                if i >= start:
                    yield i, dec._rgb(frame)
        finally:
            dec.close()

    def cached(self, i: int) -> bool:
        return i in self._cache

    def frame_bytes(self) -> int:
        return self.info.width * self.info.height * 3

    def frames_fitting(self) -> int:
        """How many decoded frames the cache holds (most of it: the rest is
        room for what a seek brings)."""
        return max(int(0.8 * self._cache.budget / max(self.frame_bytes(), 1)), 1)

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
    """Decodes ahead of the playhead in the direction of travel, on its own
    thread and decoder, into the shared cache.

    Forwards it decodes the next frames, carrying on from where it is.
    Backwards it decodes whole groups (keyframe to keyframe), as an editor
    does: the rest of the playhead's group, then the group before it, as
    much of it as the cache holds beside what is still to be shown. A
    backwards group is not given up for each new position, only when the
    playhead turns, jumps away, or passes it; starting it again from its
    keyframe would never finish at speed.
    """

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

    def _job(self, frames: range):
        """(target, keep_from) for the frames of ``frames`` not yet decoded."""
        missing = [j for j in frames if not self.source.cached(j)]
        return (max(missing), min(missing)) if missing else None

    def _ahead(self, i: int):
        """(target, keep_from) of the frames after i not yet decoded."""
        return self._job(range(i + 1, min(i + 1 + self.frames, len(self.source.index))))

    def _behind(self, i: int):
        """(target, keep_from) of the frames before i not yet decoded: the
        rest of i's group, else the end of the group before it."""
        src = self.source
        index = src._decode_index
        fits = src.frames_fitting()
        start = index.group_start(i)
        job = self._job(range(max(start, i - fits), i))
        if job is not None:
            return job
        room = fits - (i - start)           # what is still to be shown stays cached
        if start == 0 or room <= 0:
            return None
        if src._cache.used + room * src.frame_bytes() > src._cache.budget:
            src._cache.drop_above(i + self.frames)   # a little way back forwards stays
        end = start - 1
        return self._job(range(max(index.group_start(end), end - room + 1), end + 1))

    def _run(self):
        background_thread()          # reading ahead never slows the window
        src = self.source
        dec = _Decoder(src.decode_path, src._decode_index, src.rotation)
        try:
            while (want := self._box.take()) is not None:
                i, direction = want
                job = self._ahead(i) if direction > 0 else self._behind(i)
                if job is None:
                    continue
                target, keep_from = job
                if direction > 0:
                    def give_up():
                        return self._box.newer_waiting
                else:
                    def give_up(lo=keep_from, at=i):
                        nxt = self._box.peek()
                        return self._box.stopped or nxt is not None and (
                            nxt[1] > 0 or nxt[0] < lo or nxt[0] > at + self.frames)
                try:
                    dec.decode_range(target, src._cache, stop=give_up, keep_from=keep_from)
                except VideoError:
                    continue
        finally:
            dec.close()
