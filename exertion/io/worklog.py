"""Work logs: mechanical work per time step, as `exertion motion -o` writes
it or an ergometer exports it (CSV with ``time_s`` and ``work_j``, optional
``power_w``). A session without full-body capture can still give the
trainer its work input this way."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exertion.errors import InputError


def block_power(starts, work_j, t, step_s: float | None = None) -> np.ndarray:
    """Power at any time from work per block, continuous and smooth, whose
    mean over each block is that block's power: the derivative of the
    natural cubic spline through the cumulative work at the blocks' edges
    (the curve of least squared slope with those means). Where it would dip
    below zero (a small block between large ones) it is held at zero, and
    the block's excess taken back, as far as a bump inside the block (zero,
    and flat, at its edges) can without going below zero: such a block's
    mean is then a little above its power (a still second beside hard work
    keeps up to a tenth of its neighbours'); every other block keeps its
    mean. Times outside the blocks take the nearest edge's."""
    from scipy.interpolate import CubicSpline

    starts = np.asarray(starts, dtype=float)
    work = np.where(np.isfinite(work_j), np.asarray(work_j, dtype=float), 0.0)
    t = np.asarray(t, dtype=float)
    if len(starts) == 0:
        return np.full(t.shape, np.nan)
    step = float(step_s) if step_s else (float(np.median(np.diff(starts)))
                                         if len(starts) > 1 else 1.0)
    if len(starts) == 1:
        return np.full(t.shape, work[0] / step)
    edges = np.concatenate([starts, [starts[-1] + step]])
    width = np.diff(edges)
    spline = CubicSpline(edges, np.concatenate([[0.0], np.cumsum(work)]),
                         bc_type="natural").derivative()
    # each block's mean once held at zero, and the bump that takes the excess back
    u = (np.arange(64) + 0.5) / 64
    bump = 2 * np.sin(np.pi * u) ** 2                         # mean 1 over a block
    fine = np.maximum(spline(edges[:-1, None] + width[:, None] * u), 0.0)
    held, weighted = fine.mean(axis=1), (fine * bump).mean(axis=1)
    excess = held - work / width
    take = np.clip(np.where(weighted > 0, excess / np.where(weighted > 0, weighted, 1), 0),
                   0.0, 0.5)
    tc = np.clip(t, edges[0], edges[-1])
    k = np.clip(np.searchsorted(edges, tc, side="right") - 1, 0, len(width) - 1)
    frac = (tc - edges[k]) / width[k]
    return np.maximum(spline(tc), 0.0) * (1.0 - take[k] * 2 * np.sin(np.pi * frac) ** 2)


@dataclass
class WorkLog:
    """Step start times (s, the log's clock), work in each step (J), power (W)."""

    times: np.ndarray
    work_j: np.ndarray
    power_w: np.ndarray
    source: str = ""

    @property
    def step_s(self) -> float:
        """The log's step (its shortest, where steps differ)."""
        return float(np.diff(self.times).min()) if len(self.times) > 1 else 1.0

    def _inside(self, t: np.ndarray) -> np.ndarray:
        if not len(self.times):
            return np.zeros(t.shape, bool)
        return (t >= self.times[0]) & (t < self.times[-1] + self.step_s)

    def power_at(self, t) -> np.ndarray:
        """The power of the step each time falls in; NaN outside the log."""
        t = np.asarray(t, dtype=float)
        i = np.searchsorted(self.times, t, side="right") - 1
        ok = self._inside(t)
        out = np.full(t.shape, np.nan)
        out[ok] = self.power_w[np.clip(i[ok], 0, len(self.times) - 1)]
        return out

    def smooth_power_at(self, t) -> np.ndarray:
        """Power at each time, continuous (``block_power``: each step's mean
        is its power); NaN outside the log."""
        t = np.asarray(t, dtype=float)
        step = self.step_s
        out = block_power(self.times, self.power_w * step, t, step)
        return np.where(self._inside(t), out, np.nan)


def read_work_log(path) -> WorkLog:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text work log (CSV expected)") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read ({e.strerror or e})") from None
    try:
        rows = [(n, r) for n, r in enumerate(csv.reader(text.splitlines()), start=1)
                if r and not r[0].startswith("#")]
    except csv.Error as e:
        raise InputError(f"{path}: not a readable CSV work log ({e})") from None
    if not rows:
        raise InputError(f"{path}: empty work log")
    head = [h.strip() for h in rows[0][1]]
    for need in ("time_s", "work_j"):
        if need not in head:
            raise InputError(f"{path}: no {need} column (found: {', '.join(head)[:200]}); a "
                             "work log has time_s, work_j and optionally power_w")
    cols = {name: head.index(name) for name in ("time_s", "work_j", "power_w") if name in head}
    values = {k: [] for k in cols}
    lines = []
    for n, row in rows[1:]:
        lines.append(n)
        for k, i in cols.items():
            try:
                values[k].append(float(row[i]))
            except (IndexError, ValueError):
                got = row[i][:40] if i < len(row) else "nothing"
                raise InputError(f"{path}: line {n}: {k}: expected a number, got "
                                 f"{got!r}") from None
    t = np.asarray(values["time_s"])
    w = np.asarray(values["work_j"])
    if len(t) < 2:
        raise InputError(f"{path}: a work log needs at least two steps")
    order_bad = ~np.isfinite(t[1:]) | ~(np.diff(t) > 0)
    if not np.isfinite(t[0]) or order_bad.any():
        bad = 0 if not np.isfinite(t[0]) else int(np.argmax(order_bad)) + 1
        raise InputError(f"{path}: line {lines[bad]}: time_s must be a number that increases")
    checks = [("work_j", w)] + ([("power_w", np.asarray(values["power_w"]))]
                                if "power_w" in values else [])
    for name, v in checks:
        wrong = (v < 0) | ~np.isfinite(v)
        if wrong.any():
            raise InputError(f"{path}: line {lines[int(np.argmax(wrong))]}: {name} must be a "
                             "finite number >= 0")
    if "power_w" in values:
        p = np.asarray(values["power_w"])
    else:
        p = w / np.diff(t, append=t[-1] + (t[-1] - t[-2]))
    return WorkLog(t, w, p, str(path))
