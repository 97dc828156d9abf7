"""A HeartRateLog from what a reader found: repaired series (impossible
values dropped, sorted, de-duplicated), or a heart rate from R-R intervals."""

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
