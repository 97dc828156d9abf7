"""A proposal layer: keys a program proposes, which annotators correct.

``exertion assist`` measures the participant's face and stores its result
as a layer (``annotations/<layer>.json``, schema ``exertion-proposals``).
A layer is nobody's keying: exports, agreement and key counts never read
it, and its keys enter an annotator's track only through an explicit
accept (one undo step). Each channel carries a display range (``lo``,
``hi``) an annotator may drag: a proposal value v shows and is accepted as
``lo + v * (hi - lo)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exertion.annotation import now_iso
from exertion.channels import Channel

PROPOSAL_SCHEMA = "exertion-proposals"
PROPOSAL_SCHEMA_VERSION = 1


@dataclass
class ProposedChannel:
    channel: Channel
    times: np.ndarray
    values: np.ndarray                     # in [0, 1], before the display range
    lo: float = 0.0
    hi: float = 1.0
    # spans the program is unsure of (head turned, measures beyond what
    # calibration saw): drawn fainter, accepted only when asked for
    unsure: list[tuple[float, float]] = field(default_factory=list)

    def unsure_within(self, t0: float, t1: float) -> float:
        """Seconds of [t0, t1] the program is unsure of."""
        return float(sum(max(0.0, min(b, t1) - max(a, t0)) for a, b in self.unsure))

    def scaled(self, values=None) -> np.ndarray:
        v = self.values if values is None else np.asarray(values, dtype=np.float64)
        return np.clip(self.lo + v * (self.hi - self.lo), 0.0, 1.0)

    def between(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """The keys with t0 <= time <= t1, in the display range."""
        m = (self.times >= t0 - 1e-9) & (self.times <= t1 + 1e-9)
        return self.times[m], self.scaled(self.values[m])

    def accepted(self, t0: float, t1: float, track, fps: float,
                 unsure: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """The keys accepting [t0, t1] gives ``track``: the proposals, but
        (unless ``unsure``) not over an unsure span, where ``track``'s own
        keys stay and its curve is held at the span's first and last frames."""
        t, v = self.between(t0, t1)
        if unsure or not self.unsure:
            return t, v
        keep = ~self._in_unsure(t)
        kt, kv = list(t[keep]), list(v[keep])
        for a, b in self.unsure:
            a, b = max(a, t0), min(b, t1)
            if a > b:
                continue
            idx = track.between(a, b)
            kt += track.times[idx].tolist()
            kv += track.values[idx].tolist()
            if len(track):
                for f in {np.ceil(a * fps - 1e-6) / fps, np.floor(b * fps + 1e-6) / fps}:
                    if a - 1e-9 <= f <= b + 1e-9:
                        kt.append(f)
                        kv.append(float(track.value_at(f)))
        order = np.argsort(kt, kind="stable")
        return np.asarray(kt, dtype=np.float64)[order], np.asarray(kv, dtype=np.float64)[order]

    def _in_unsure(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros(len(t), bool)
        for a, b in self.unsure:
            out |= (t >= a - 1e-9) & (t <= b + 1e-9)
        return out

    def rescaled(self, lo: float, hi: float) -> "ProposedChannel":
        lo, hi = float(np.clip(lo, 0.0, 1.0)), float(np.clip(hi, 0.0, 1.0))
        return ProposedChannel(self.channel, self.times, self.values, lo, max(hi, lo),
                               self.unsure)


@dataclass
class ProposalLayer:
    name: str
    channels: dict[str, ProposedChannel]
    frame_rate: float
    gaps: list[tuple[float, float]] = field(default_factory=list)   # no face: nothing proposed
    provenance: dict = field(default_factory=dict)
    created: str = field(default_factory=now_iso)
    modified: str = ""


def is_proposal_file(path) -> bool:
    """A layer file says so in its first bytes (``{"schema":"exertion-proposals"``):
    telling it from an annotator's file needs no JSON parse of either."""
    try:
        with open(path, "rb") as f:
            head = f.read(256)
    except OSError:
        return False
    compact = head.replace(b" ", b"").replace(b"\n", b"")
    return compact.startswith(b'{"schema":"' + PROPOSAL_SCHEMA.encode() + b'"')
