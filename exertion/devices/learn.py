"""MIDI learn: move each channel's fader in turn, and the surface's profile
learns which control it is.

Qt-free. A control counts as moved once its value has travelled
``MIN_TRAVEL`` from where it was first seen (a knob brushed in passing or a
jittering fader does not count); a control already given to a channel is
not taken again. When every channel has its fader, the new profile is the
surface's own with those faders, kept in the user's profile folder so that
it is used from then on.
"""

from __future__ import annotations

import dataclasses

MIN_TRAVEL = 16          # of 127


class MidiLearn:
    def __init__(self, channels: list[str], labels: list[str], profile):
        self.channels = channels
        self.labels = labels
        self.profile = profile
        self.learned: list[int] = []
        self._first: dict[int, int] = {}

    @property
    def done(self) -> bool:
        return len(self.learned) == len(self.channels)

    @property
    def prompt(self) -> str:
        if self.done:
            return "MIDI learn: done"
        i = len(self.learned)
        return (f"MIDI learn: move the fader for {i + 1} {self.labels[i]} "
                f"({i + 1} of {len(self.channels)}; Esc cancels)")

    def feed(self, cc: int, value: int) -> bool:
        """A control moved; True when it became the current channel's fader."""
        if self.done or cc in self.learned:
            return False
        start = self._first.setdefault(cc, value)
        if abs(value - start) < MIN_TRAVEL:
            return False
        self.learned.append(cc)
        self._first.clear()
        return True

    def result(self):
        """The surface's profile with the learned faders (others keep theirs,
        minus any control now taken by a fader)."""
        taken = set(self.learned)

        def free(lst):
            return [c for c in lst if c not in taken]
        p = self.profile
        transport = {k: v for k, v in p.transport.items() if v not in taken}
        return dataclasses.replace(p, faders=list(self.learned), select=free(p.select),
                                   key_here=free(p.key_here), delete_here=free(p.delete_here),
                                   knobs=free(p.knobs), transport=transport)
