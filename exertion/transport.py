"""The transport: where the playhead is and how it moves. Qt-free; the
clock is passed in, so tests and benchmarks drive it exactly.

Playing moves the playhead by wall-clock time x speed; paused, it sits on
frame times. J/K/L follow editing convention: L plays forward and each
further press doubles the speed up the ladder, J the same backward, K
pauses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)


def clock_time(t: float) -> str:
    """mm:ss.mmm: ``01:01.500``."""
    ms = int(round(max(t, 0.0) * 1000))
    m, rest = divmod(ms, 60_000)
    return f"{m:02d}:{rest // 1000:02d}.{rest % 1000:03d}"


def format_time(t: float, fps: float) -> str:
    """mm:ss.mmm (decimal seconds, milliseconds always shown) and the frame
    number: ``01:01.500  frame 1845``. Never ``mm:ss.ff`` with frames after
    the point, which reads as hundredths of a second."""
    frame = int(math.floor(t * fps + 1e-6))
    return f"{clock_time(t)}  frame {frame}"


@dataclass
class Transport:
    """The playhead: time, speed, play state and loop, frame-exact.

    Parameters
    ----------
    fps : float
        Frames per second of the video.
    duration : float
        Its length (s); the playhead stays on its frames.
    time : float
        Where the playhead is (s), always a frame's time.
    speed : float
        Signed playback speed (x real time) while playing; J/K/L shuttle.
    playing : bool
    loop : (float, float), optional
        Play between these times, again and again.

    Notes
    -----
    ``tick(now)`` advances it from the wall clock; it never sleeps or owns
    a thread, so the window's timer and the tests drive it alike.
    """

    fps: float
    duration: float
    time: float = 0.0
    speed: float = 1.0
    playing: bool = False
    loop: tuple[float, float] | None = None
    _last: float | None = None

    # -- frames ------------------------------------------------------------
    @property
    def frame_count(self) -> int:
        return max(1, int(round(self.duration * self.fps)))

    @property
    def frame(self) -> int:
        return min(int(math.floor(self.time * self.fps + 1e-6)), self.frame_count - 1)

    def frame_time(self, i: int) -> float:
        return min(max(i, 0), self.frame_count - 1) / self.fps

    @property
    def last_time(self) -> float:
        return self.frame_time(self.frame_count - 1)

    # -- moving ------------------------------------------------------------
    def seek(self, t: float) -> None:
        """Jump to the frame at t (clamped to the video)."""
        self.time = self.frame_time(int(math.floor(max(t, 0.0) * self.fps + 1e-6)))
        self._last = None

    def seek_frame(self, i: int) -> None:
        self.time = self.frame_time(i)
        self._last = None

    def step_frames(self, n: int) -> None:
        self.pause()
        self.seek_frame(self.frame + n)

    def step_seconds(self, s: float) -> None:
        self.pause()
        self.seek(self.time + s)

    def home(self) -> None:
        self.seek(0.0)

    def end(self) -> None:
        self.seek_frame(self.frame_count - 1)

    # -- playing -----------------------------------------------------------
    def play(self, speed: float | None = None) -> None:
        if speed is not None:
            self.speed = speed
        self.playing = True
        self._last = None

    def pause(self) -> None:
        if self.playing:
            self.playing = False
            self.seek(self.time)  # rest on a frame
        self._last = None

    def toggle(self) -> None:
        if self.playing:
            self.pause()
        else:
            self.play()

    def press_l(self) -> None:
        self._shuttle(+1)

    def press_j(self) -> None:
        self._shuttle(-1)

    def press_k(self) -> None:
        self.pause()

    def _shuttle(self, direction: int) -> None:
        if not self.playing or math.copysign(1, self.speed) != direction:
            self.play(direction * 1.0)
            return
        faster = [s for s in SPEEDS if s > abs(self.speed)]
        if faster:
            self.speed = direction * faster[0]

    def faster(self) -> None:
        up = [s for s in SPEEDS if s > abs(self.speed)]
        if up:
            self.speed = math.copysign(up[0], self.speed)

    def slower(self) -> None:
        down = [s for s in SPEEDS if s < abs(self.speed)]
        if down:
            self.speed = math.copysign(down[-1], self.speed)

    def set_loop(self, t0: float | None, t1: float | None = None) -> None:
        if t0 is None or t1 is None or abs(t1 - t0) < 1 / self.fps:
            self.loop = None
        else:
            self.loop = (min(t0, t1), max(t0, t1))

    def time_at(self, now: float) -> float:
        """The media time at wall-clock ``now`` (before or after the last
        tick): where the picture was when an input arrived, so that a key
        lands where the hand moved, not where the UI thread got round to it."""
        if not self.playing or self._last is None:
            return self.time
        t = self._wrap(self.time + (now - self._last) * self.speed)
        return min(max(t, 0.0), self.last_time)

    def _wrap(self, t: float) -> float:
        if self.loop is not None:
            lo, hi = self.loop
            if t > hi and self.speed > 0:
                t = lo + (t - hi) % max(hi - lo, 1e-9)
            elif t < lo and self.speed < 0:
                t = hi - (lo - t) % max(hi - lo, 1e-9)
        return t

    def tick(self, now: float) -> bool:
        """Advance by the time since the last tick; True if the time moved."""
        if not self.playing:
            self._last = now
            return False
        if self._last is None:
            self._last = now
            return False
        dt = (now - self._last) * self.speed
        self._last = now
        t = self._wrap(self.time + dt)
        if t >= self.last_time and self.speed > 0:
            self.time = self.last_time
            self.pause()
            return True
        if t <= 0.0 and self.speed < 0:
            self.time = 0.0
            self.pause()
            return True
        self.time = t
        return True
