"""Sample series as monitors write them: out of order, doubled, with gaps.
Sorted and de-duplicated, every repair reported; gaps are reported (and
never bridged by invention)."""

from __future__ import annotations

import numpy as np


def repair(times, columns: dict, warnings: list[str]):
    t = np.asarray(times, dtype=float)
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
