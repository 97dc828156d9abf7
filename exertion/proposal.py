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

    def sure_spans(self, t0: float, t1: float) -> list[tuple[float, float]]:
        """[t0, t1] without the unsure spans (each end of an unsure span
        belongs to it)."""
        out, at = [], t0
        for a, b in sorted(self.unsure):
            if b < at or a > t1:
                continue
            if a > at:
                out.append((at, a))
            at = max(at, b)
        if at < t1:
            out.append((at, t1))
        return out

    def scaled(self, values=None) -> np.ndarray:
        v = self.values if values is None else np.asarray(values, dtype=np.float64)
        return np.clip(self.lo + v * (self.hi - self.lo), 0.0, 1.0)

    def between(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """The keys with t0 <= time <= t1, in the display range."""
        m = (self.times >= t0 - 1e-9) & (self.times <= t1 + 1e-9)
        return self.times[m], self.scaled(self.values[m])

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
