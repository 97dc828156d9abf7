"""Sample series as monitors write them: out of order, doubled, with gaps,
with impossible values. Impossible heart rates (outside 20-260 bpm, NaN,
infinite) are dropped and counted; the rest is sorted and de-duplicated,
every repair reported; gaps are reported (and never bridged by invention)."""

from __future__ import annotations

import numpy as np

HR_MIN, HR_MAX = 20.0, 260.0       # bpm: no human heart beats outside this


def drop_impossible(t, columns: dict, warnings: list[str]):
    """Samples whose time or heart rate is impossible go; other fields that
    are not finite become missing. Both are counted in the warnings."""
    t = np.asarray(t, dtype=float)
    hr = np.asarray(columns["hr"], dtype=float)
    ok = np.isfinite(t) & np.isfinite(hr) & (hr >= HR_MIN) & (hr <= HR_MAX)
    if (~ok).any():
        warnings.append(f"{int((~ok).sum())} sample{'s' if (~ok).sum() != 1 else ''} with an "
                        f"impossible heart rate or time (outside {HR_MIN:g}-{HR_MAX:g} bpm, NaN "
                        "or infinite) dropped")
    cols = {}
    for k, v in columns.items():
        v = np.asarray(v, dtype=float)[ok]
        if k != "hr":
            bad = ~np.isfinite(v) & ~np.isnan(v)
            if bad.any():
                warnings.append(f"{int(bad.sum())} infinite {k} values set missing")
                v = np.where(bad, np.nan, v)
        cols[k] = v
    return t[ok], cols


def repair(times, columns: dict, warnings: list[str]):
    t, columns = drop_impossible(times, columns, warnings)
    if len(t) == 0:
        return t, columns
    order = np.argsort(t, kind="stable")
    if np.any(np.diff(t) < 0):
        warnings.append(f"{int(np.sum(np.diff(t) < 0))} samples out of time order: sorted")
    t = t[order]
    cols = {k: np.asarray(v)[order] for k, v in columns.items()}
    dup = np.append(np.diff(t) <= 0, False)
    if dup.any():
        warnings.append(f"{int(dup.sum())} samples at a time already taken: dropped "
                        "(the later one kept)")
        keep = ~np.append(False, np.diff(t) <= 0)
        # keep the last of each run of equal times
        keep = np.append(np.diff(t) > 0, True)
        t = t[keep]
        cols = {k: v[keep] for k, v in cols.items()}
    if len(t) > 2:
        step = np.median(np.diff(t))
        gaps = np.flatnonzero(np.diff(t) > 3 * step)
        if len(gaps):
            longest = float(np.max(np.diff(t)[gaps]))
            warnings.append(f"{len(gaps)} gap{'s' if len(gaps) > 1 else ''} in the samples "
                            f"(longest {longest:.0f} s, first at {t[gaps[0]]:.0f} s): not filled")
    return t, cols
