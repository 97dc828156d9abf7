"""Blend-shape channels: what an annotator keys.

Each channel is a weight in [0, 1]. The default set is the thesis's four
(figure 4.6); a session may declare more (e.g. ``mouth_expiration``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

_ID = re.compile(r"^[a-z][a-z0-9_]*$")
_COLOUR = re.compile(r"^#[0-9a-fA-F]{6}$")


@dataclass(frozen=True)
class Channel:
    id: str
    label: str
    colour: str = "#808080"
    minimum: float = 0.0
    maximum: float = 1.0

    def __post_init__(self):
        if not _ID.match(self.id):
            raise ValueError(f"channel id {self.id!r}: use lower-case letters, digits and _")
        if not _COLOUR.match(self.colour):
            raise ValueError(f"channel {self.id}: colour {self.colour!r} is not #rrggbb")

    @property
    def range(self) -> tuple[float, float]:
        return (self.minimum, self.maximum)

    def clip(self, value):
        """Values outside the channel's range are clipped, never stored."""
        import numpy as np

        return np.clip(value, self.minimum, self.maximum)


DEFAULT_CHANNELS: tuple[Channel, ...] = (
    Channel("mouth_stretch", "Mouth stretch", "#e6550d"),
    Channel("mouth_open", "Mouth open", "#3182bd"),
    Channel("eye_squint", "Eye squint", "#31a354"),
    Channel("brows", "Brows", "#756bb1"),
)

# Colours for channels a session declares without one (colour-blind safe set).
EXTRA_COLOURS = ("#d62728", "#17becf", "#bcbd22", "#e377c2", "#8c564b", "#7f7f7f")

KNOWN_LABELS = {c.id: c.label for c in DEFAULT_CHANNELS} | {
    "mouth_expiration": "Mouth expiration",
}


def channel_for(id: str, label: str | None = None, colour: str | None = None,
                index: int = 0) -> Channel:
    """A channel by id, filling label and colour from the defaults."""
    default = {c.id: c for c in DEFAULT_CHANNELS}.get(id)
    if label is None:
        label = KNOWN_LABELS.get(id, id.replace("_", " ").capitalize())
    if colour is None:
        colour = default.colour if default else EXTRA_COLOURS[index % len(EXTRA_COLOURS)]
    return Channel(id, label, colour)
