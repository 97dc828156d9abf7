"""Auto-keying: every change of a channel at the current time becomes a key.

Qt-free, with the clock passed in. On-screen sliders, the keyboard, MIDI
faders and the 3D mouse all call ``change``; the Editor does the rest.

- Paused: a change sets (or replaces) the key on the current frame; changes
  of one control less than ``hold_s`` apart are one gesture (one undo step).
- Playing: a moved control counts as held until ``hold_s`` passes with no
  change; while held it writes a key on every frame the playhead reaches
  (shifted earlier by the reaction delay); on release the written run is
  thinned within tolerance, in the same undo step. A change is keyed at
  the media time of its arrival (``now``), not of the tick that applies it.
- Pass mode (the thesis's protocol): channels are keyed one at a time in
  the session's order; only the active channel accepts input.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from exertion.editor import Editor
from exertion.thinning import DEFAULT_TOLERANCE
from exertion.transport import Transport

HOLD_S = 0.3
GROUP_S = 1.0       # repeats on one channel and frame closer than this: one undo step


@dataclass
class _Held:
    value: float
    last_change: float
    gesture: str
    run_start: float | None = None
    run_end: float | None = None
    last_frame: int | None = None


@dataclass
class Keying:
    """Turns control changes into keys: every change of a channel at the
    current time becomes a key.

    Parameters
    ----------
    editor : Editor
        Where the keys go.
    transport : Transport
        The current time and whether it is playing.
    channels : list of str
        The channels, in order (1-5 select them, faders follow it).
    hold_s : float
        A control is "held" until this long passes without a change; paused,
        changes within it are one undo step; playing, it writes a key on every
        frame while held, and the run is thinned when it is let go.
    reaction_delay_s : float
        Keys written while playing go this much earlier (the annotator's
        reaction time), as ELAN's segmentation mode does.
    tolerance : float
        Thinning tolerance for a written run.
    pass_mode : bool
        Guided pass: only the active channel takes input.
    active : int
        The active channel's index.
    only_at : list of float, optional
        Blind pose mode: keys only at these times.
    """

    editor: Editor
    transport: Transport
    channels: list[str]
    hold_s: float = HOLD_S
    reaction_delay_s: float = 0.0
    tolerance: float = DEFAULT_TOLERANCE
    pass_mode: bool = False
    active: int = 0
    only_at: list[float] | None = None  # blind pose mode: keys only at these times
    group_s: float = GROUP_S
    _held: dict[str, _Held] = field(default_factory=dict)
    _last: dict[str, tuple] = field(default_factory=dict)   # channel -> (gesture, at, frame)
    _ids: itertools.count = field(default_factory=itertools.count)

    @property
    def active_channel(self) -> str:
        return self.channels[self.active]

    def select(self, channel: str | int) -> None:
        self.active = channel if isinstance(channel, int) else self.channels.index(channel)

    def next_channel(self, step: int = 1) -> None:
        self.active = (self.active + step) % len(self.channels)

    def accepts(self, channel: str) -> bool:
        if self.pass_mode and channel != self.active_channel:
            return False
        if self.only_at is not None:
            t = self.transport.time
            return any(abs(t - p) < 0.5 / self.transport.fps for p in self.only_at)
        return True

    # -- input -------------------------------------------------------------
    def change(self, channel: str, value: float, now: float) -> bool:
        """A control moved to ``value``; False if the change was refused."""
        if not self.accepts(channel):
            return False
        value = float(np.clip(value, 0.0, 1.0))
        held = self._held.get(channel)
        if held is None or now - held.last_change > self.hold_s:
            if held is not None:
                self._release(channel)
            held = _Held(value, now, self._gesture_for(channel, now))
            self._held[channel] = held
        held.value = value
        held.last_change = now
        if self.transport.playing:
            self._write(channel, held, self.transport.time_at(now), replace=True)
        else:
            self.editor.set_key(channel, self.transport.time, value, gesture=held.gesture)
        return True

    @property
    def busy(self) -> bool:
        """A control is being moved (some gesture is open)."""
        return bool(self._held)

    def held(self, channel: str) -> bool:
        """Whether a control of this channel is being moved (a gesture is open)."""
        return channel in self._held

    def release_all(self) -> None:
        """End every open gesture (a seek ends them)."""
        for channel in list(self._held):
            self._release(channel)

    def release(self, channel: str) -> None:
        """The control was let go (a slider released); ends the gesture."""
        if channel in self._held:
            self._release(channel)

    def tick(self, now: float) -> None:
        """Call after every transport tick: held controls write, idle ones release."""
        for channel, held in list(self._held.items()):
            if now - held.last_change > self.hold_s:
                self._release(channel)
            elif self.transport.playing:
                self._write(channel, held, self.transport.time)

    # -- values ------------------------------------------------------------
    def value(self, channel: str) -> float:
        """What the avatar shows: a held control's value, else the curve (in
        blind mode, the rating of this pose, or neutral)."""
        held = self._held.get(channel)
        if held is not None:
            return held.value
        track = self.editor.annotation.tracks[channel]
        if self.only_at is not None and not track.has_key(self.transport.time):
            return 0.0          # blind: a pose not rated yet starts neutral, not in between
        v = track.value_at(self.transport.time)
        return 0.0 if np.isnan(v) else v

    def values(self) -> dict[str, float]:
        return {c: self.value(c) for c in self.channels}

    def key_here(self, channel: str) -> bool:
        return self.editor.annotation.tracks[channel].has_key(self.transport.time)

    def progress(self, channel: str) -> float:
        """How far through the video a channel is keyed (its last key)."""
        tr = self.editor.annotation.tracks[channel]
        if not len(tr):
            return 0.0
        return min(1.0, float(tr.times[-1]) / max(self.transport.last_time, 1e-9))

    # -- internals -----------------------------------------------------------
    def _write(self, channel: str, held: _Held, media_t: float, replace: bool = False) -> None:
        """A key at media time ``media_t`` (the picture when the change arrived,
        or the playhead on a tick) less the reaction delay, on its frame. A
        tick writes a frame once (the control held still); a change writes
        its frame whatever is there (the latest value within a frame wins)."""
        tr = self.transport
        t = max(media_t - self.reaction_delay_s, 0.0)
        frame = int(np.floor(t * tr.fps + 1e-6))
        if frame == held.last_frame and not replace:
            return
        held.last_frame = max(frame, held.last_frame if held.last_frame is not None else frame)
        t = frame / tr.fps
        self.editor.set_key(channel, t, held.value, gesture=held.gesture)
        held.run_start = t if held.run_start is None else min(held.run_start, t)
        held.run_end = t if held.run_end is None else max(held.run_end, t)

    def _gesture_for(self, channel: str, now: float) -> str:
        """A new gesture's id: the last one's again when it ended less than
        ``group_s`` ago on this channel and frame (paused), so that quick
        repeats of a key and wheel notches are one undo step, as one fader
        move is."""
        last = self._last.get(channel)
        if (last is not None and not self.transport.playing and now - last[1] <= self.group_s
                and last[2] == self.transport.frame):
            return last[0]
        return f"{channel}#{next(self._ids)}"

    def _release(self, channel: str) -> None:
        held = self._held.pop(channel)
        self._last[channel] = (held.gesture, held.last_change, self.transport.frame)
        if held.run_start is not None and held.run_end - held.run_start > 0:
            self.editor.thin(channel, held.run_start, held.run_end, self.tolerance,
                             gesture=held.gesture)
        self.editor.end_gesture(held.gesture)
