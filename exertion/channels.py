"""Blend-shape channels: what an annotator keys.

Each channel is a weight in [0, 1]. The default set is the thesis's four
(figure 4.6); a session may declare more (e.g. ``mouth_expiration``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

_ID = re.compile(r"^[a-z][a-z0-9_]*$")
_COLOUR = re.compile(r"^#[0-9a-fA-F]{6}$")


VALUE_DIGITS = 6       # a key's value is kept to 1e-6: far finer than any face or fader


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
        """A value as stored: clipped to the channel's range (outside it is
        never stored) and rounded to VALUE_DIGITS decimals, so that 0.55 keyed
        by eleven steps of 0.05 is saved as 0.55, not 0.5499999999999999."""
        import numpy as np

        return np.round(np.clip(value, self.minimum, self.maximum), VALUE_DIGITS)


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
