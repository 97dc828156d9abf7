"""The HeartRateLog: samples on the log's own clock, with units."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime

import numpy as np

from exertion.errors import InputError


class HRLogError(InputError):
    """A heart-rate log that cannot be read: names the file and where."""


@dataclass
class Series:
    """One measured quantity: times (s on the log clock), values, unit."""

    times: np.ndarray
    values: np.ndarray
    unit: str


@dataclass
class HeartRateLog:
    """A heart-rate log as one object, whatever wrote it.

    Attributes
    ----------
    source, format : str
        The file and its detected format.
    start : datetime or None
        The log's calendar start, when the file says.
    hr : Series
        Heart rate (bpm) on the log's clock (s from its start).
    rr_ms : ndarray or None
        R-R intervals as recorded (ms).
    extra : dict of str to Series
        epoc, respiration, ventilation, vo2, energy where the monitor logged
        them.
    header : dict
        The file's own header fields.
    warnings : list of str
        What the reader repaired or noticed.
    """

    source: str
    format: str
    start: datetime | None
    hr: Series
    rr_ms: np.ndarray | None = None
    extra: dict[str, Series] = field(default_factory=dict)  # epoc, respiration, vo2, ...
    header: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        if len(self.hr.times) == 0:
            return 0.0
        return float(self.hr.times[-1] - self.hr.times[0])

    @property
    def span(self) -> tuple[float, float]:
        if len(self.hr.times) == 0:
            return (0.0, 0.0)
        return float(self.hr.times[0]), float(self.hr.times[-1])

    def fields(self) -> list[str]:
        out = ["hr"] + (["rr"] if self.rr_ms is not None else [])
        return out + sorted(self.extra)

    def summary(self) -> dict:
        v = self.hr.values
        return {
            "file": self.source,
            "format": self.format,
            "start": self.start.isoformat() if self.start else None,
            "duration_s": round(self.duration_s, 3),
            "samples": int(len(v)),
            "hr_min": float(np.min(v)) if len(v) else None,
            "hr_mean": round(float(np.mean(v)), 1) if len(v) else None,
            "hr_max": float(np.max(v)) if len(v) else None,
            "fields": self.fields(),
            "warnings": list(self.warnings),
        }
