"""A HeartRateLog from what a reader found: repaired series (impossible
values dropped, sorted, de-duplicated), or a heart rate from R-R intervals;
and the checks every reader shares (recorded R-R, a log shorter than its
header says)."""

from __future__ import annotations

import numpy as np

from exertion.io.hr.log import HeartRateLog, HRLogError, Series
from exertion.io.hr.repair import repair
from exertion.io.hr.rr import clean_rr, hr_from_rr, usable_rr


def finish(path, fmt, start, t, hr, extra, warnings, rr=None, header=None):
    cols = {"hr": hr, **{k: v for k, (v, _) in extra.items()}}
    t, cols = repair(t, cols, warnings)
    if not len(t):
        raise HRLogError(f"{path}: no plausible heart-rate samples ({'; '.join(warnings)})")
    units = {k: u for k, (_, u) in extra.items()}
    log = HeartRateLog(source=str(path), format=fmt, start=start,
                       hr=Series(t, cols.pop("hr").astype(float), "bpm"),
                       rr_ms=rr, header=header or {}, warnings=warnings)
    log.extra = {k: Series(t, v.astype(float), units[k]) for k, v in cols.items()}
    return log


def from_rr(path, fmt, start, rr_ms, warnings, header=None):
    rr_ms = usable_rr(rr_ms, warnings, path)
    cleaned = clean_rr(rr_ms)
    warnings.append(cleaned.summary())
    t, hr = hr_from_rr(cleaned)
    if len(t) == 0:
        raise HRLogError(f"{path}: too few R-R intervals to derive a heart rate")
    warnings.append("heart rate derived from R-R intervals (1 s steps)")
    return finish(path, fmt, start, t, hr, {}, warnings, np.asarray(rr_ms, float), header)


def recorded_rr(rr_ms, warnings: list[str], path, summary: bool = True):
    """A log's recorded R-R intervals that can be durations (None when there
    are none), with the cleaning's summary in the warnings if asked."""
    if not len(rr_ms):
        return None
    rr = usable_rr(rr_ms, warnings, path)
    if not len(rr):
        return None
    if summary:
        warnings.append(clean_rr(rr).summary())
    return rr


def shorter_than_header(said: str | None, said_s: float | None, has_s: float, step: float,
                        where: str, warnings: list[str]) -> None:
    """Warn when a log holds less time than its header says it does."""
    if said_s is not None and np.isfinite(said_s) and has_s < said_s - max(2 * step, 2.0):
        warnings.append(f"the log is shorter than its header says: {has_s:.0f} s of samples, "
                        f"{where} {said} ({said_s:.0f} s)")
