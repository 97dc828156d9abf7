"""An Annotation: one annotator's tracks for every channel of a session.

Annotators never share a file; agreement is computed across annotations.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime, timezone

from exertion._version import __version__
from exertion.channels import DEFAULT_CHANNELS, Channel
from exertion.track import Track


def now_iso() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


@dataclass
class Annotation:
    """One annotator's keys for every channel of a session.

    Parameters
    ----------
    annotator : str
        Whose keys (also the file name: ``annotations/<annotator>.json``).
    channels : tuple of Channel
        The channels, in the session's order.
    tracks : dict of str to Track
        One track per channel (empty ones are made for channels without).
    frame_rate : float, optional
        The video's frame rate (keys snap to frames).
    created, modified, tool_version : str
        Provenance, kept in the file.

    See Also
    --------
    exertion.editor.Editor : the one path by which an annotation changes.
    exertion.io.store.AnnotationStore : opening, journaling and saving one.
    """

    annotator: str
    channels: tuple[Channel, ...] = DEFAULT_CHANNELS
    tracks: dict[str, Track] = field(default_factory=dict)
    frame_rate: float | None = None
    created: str = field(default_factory=now_iso)
    modified: str = ""
    tool_version: str = ""

    def __post_init__(self):
        self.channels = tuple(self.channels)
        ids = [c.id for c in self.channels]
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate channel ids in {ids}")
        for c in self.channels:
            if c.id not in self.tracks:
                self.tracks[c.id] = Track(frame_rate=self.frame_rate)
        unknown = set(self.tracks) - set(ids)
        if unknown:
            raise ValueError(f"tracks for undeclared channels: {sorted(unknown)}")
        if not self.modified:
            self.modified = self.created
        if not self.tool_version:
            self.tool_version = __version__

    def copy(self) -> "Annotation":
        """A copy with tracks of its own (a worker reads it while keying goes on)."""
        return Annotation(self.annotator, self.channels,
                          {c: t.copy() for c, t in self.tracks.items()}, self.frame_rate,
                          self.created, self.modified, self.tool_version)

    def channel(self, id: str) -> Channel:
        for c in self.channels:
            if c.id == id:
                return c
        raise KeyError(f"no channel {id!r} (channels: {', '.join(c.id for c in self.channels)})")

    def track(self, id: str) -> Track:
        self.channel(id)
        return self.tracks[id]

    @property
    def key_count(self) -> int:
        return sum(len(t) for t in self.tracks.values())

    def key_counts(self) -> dict[str, int]:
        return {c.id: len(self.tracks[c.id]) for c in self.channels}

    def touch(self) -> None:
        self.modified = now_iso()
        self.tool_version = __version__
