"""R-R intervals: cleaning, and heart rate derived from them.

Chest belts drop and split beats. Cleaning, in order:
1. merge split beats: two consecutive intervals, one of them short (under
   60 % of the local median), whose sum is within 20 % of the local median,
   become one;
2. drop artefacts: intervals outside 250-2000 ms (240-30 bpm) or more than
   30 % away from the local median (11 beats) are removed.
Both counts are reported, so nothing is changed silently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exertion.io.hr.log import HRLogError

LOW_MS, HIGH_MS = 250.0, 2000.0
MAX_SPAN_S = 7 * 86400.0    # no belt records a week without a break: a damaged file


def usable_rr(rr_ms, warnings: list[str], path="") -> np.ndarray:
    """R-R values that can be durations at all (finite, positive): the rest
    are damage, dropped and counted. Long ones stay (a paused log writes the
    pause as one interval: it is time, and the cleaning drops it as a beat);
    a series spanning more than a week is refused."""
    rr = np.asarray(rr_ms, dtype=float).ravel()
    ok = np.isfinite(rr) & (rr > 0)
    if (~ok).any():
        warnings.append(f"{int((~ok).sum())} R-R values that are not durations (not a "
                        "positive finite number) dropped")
    rr = rr[ok]
    if rr.sum() / 1000.0 > MAX_SPAN_S:
        raise HRLogError(f"{path}: R-R intervals adding up to {rr.sum() / 3.6e6:.0f} hours: not a "
                         "recording (a damaged file?)")
    return rr


@dataclass
class CleanedRR:
    rr_ms: np.ndarray
    beat_times: np.ndarray  # s since the log start, at the end of each beat
    merged: int
    dropped: int

    def summary(self) -> str:
        return (f"R-R cleaning: {self.merged} split beats merged, {self.dropped} artefacts "
                f"dropped, {len(self.rr_ms)} beats kept")


def _local_median(x: np.ndarray, half: int = 5) -> np.ndarray:
    pad = np.pad(x, half, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1)
    return np.median(windows, axis=1)


def clean_rr(rr_ms, start_s: float = 0.0) -> CleanedRR:
    rr = np.asarray(rr_ms, dtype=float)
    t_end = start_s + np.cumsum(rr) / 1000.0  # beat times from the raw series (true clock)
    if len(rr) < 3:
        return CleanedRR(rr, t_end, 0, 0)
    med = _local_median(np.clip(rr, LOW_MS, HIGH_MS))
    out_rr, out_t = [], []
    merged = 0
    i = 0
    while i < len(rr):
        if (i + 1 < len(rr) and min(rr[i], rr[i + 1]) < 0.6 * med[i]
                and abs(rr[i] + rr[i + 1] - med[i]) < 0.2 * med[i]):
            out_rr.append(rr[i] + rr[i + 1])
            out_t.append(t_end[i + 1])
            merged += 1
            i += 2
            continue
        out_rr.append(rr[i])
        out_t.append(t_end[i])
        i += 1
    out_rr = np.asarray(out_rr)
    out_t = np.asarray(out_t)
    med = _local_median(np.clip(out_rr, LOW_MS, HIGH_MS))
    good = (out_rr >= LOW_MS) & (out_rr <= HIGH_MS) & (np.abs(out_rr - med) <= 0.3 * med)
    return CleanedRR(out_rr[good], out_t[good], merged, int((~good).sum()))


def hr_from_rr(cleaned: CleanedRR, step_s: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Heart rate sampled every ``step_s`` from beat-to-beat intervals."""
    if len(cleaned.rr_ms) < 2:
        return np.zeros(0), np.zeros(0)
    bpm = 60000.0 / cleaned.rr_ms
    t0 = np.ceil(cleaned.beat_times[0] / step_s) * step_s
    t = np.arange(t0, cleaned.beat_times[-1] + 1e-9, step_s)
    return t, np.interp(t, cleaned.beat_times, bpm)
