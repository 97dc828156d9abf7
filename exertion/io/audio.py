"""A video's sound on the video clock, read with PyAV (no system ffmpeg).

Every decoded frame is placed by its own timestamp (not a running sample
count), on the clock where the first video frame is at 0 s: stream start
times and AAC priming (FFmpeg trims it by the container's edit list) are
accounted for by the timestamps themselves.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exertion.errors import InputError


class AudioError(InputError):
    pass


@dataclass
class Audio:
    samples: np.ndarray  # mono float32
    rate: int
    start_s: float       # video-clock time of samples[0]

    @property
    def duration_s(self) -> float:
        return len(self.samples) / self.rate

    def time_of(self, i):
        return self.start_s + np.asarray(i) / self.rate


def read_audio(path: str | Path, window: tuple[float, float] | None = None) -> Audio:
    import av

    path = Path(path)
    try:
        c = av.open(str(path))
    except av.FFmpegError as e:
        raise AudioError(f"{path}: not a readable media file ({e})") from None
    try:
        if not c.streams.audio:
            raise AudioError(f"{path}: no audio track, so no beep to sync by")
        a = c.streams.audio[0]
        rate = a.codec_context.sample_rate or a.rate
        zero = 0.0
        if c.streams.video:
            vs = c.streams.video[0]
            first = None
            for packet in c.demux(vs):
                if packet.pts is not None:
                    first = packet.pts if first is None else min(first, packet.pts)
                    if packet.is_keyframe and first is not None and packet.dts is not None \
                            and packet.dts > first + 10 * (1 / float(vs.time_base)):
                        break
            if first is not None:
                zero = float(first * vs.time_base)
            c.seek(0)
        chunks: list[np.ndarray] = []
        starts: list[float] = []
        for frame in c.decode(a):
            if frame.pts is None:
                continue
            t = float(frame.pts * frame.time_base) - zero
            if window is not None and (t > window[1] + 1 or t + frame.samples / rate <
                                       window[0] - 1):
                if t > window[1] + 1:
                    break
                continue
            data = frame.to_ndarray()
            if data.ndim == 2 and frame.format.is_planar:
                mono = data.mean(axis=0)
            elif data.ndim == 2:
                mono = data.reshape(-1, len(frame.layout.channels)).mean(axis=1)
            else:
                mono = data
            if np.issubdtype(mono.dtype, np.integer):
                mono = mono / float(np.iinfo(data.dtype).max)
            chunks.append(mono.astype(np.float32))
            starts.append(t)
    except av.FFmpegError as e:
        raise AudioError(f"{path}: the audio cannot be decoded ({e})") from None
    finally:
        c.close()
    if not chunks:
        raise AudioError(f"{path}: the audio track is empty")
    start = starts[0]
    total = int(round((starts[-1] - start) * rate)) + len(chunks[-1])
    out = np.zeros(total, np.float32)
    for t, ch in zip(starts, chunks):
        i = int(round((t - start) * rate))
        out[i:i + len(ch)] = ch[:max(0, total - i)]
    return Audio(out, int(rate), start)
