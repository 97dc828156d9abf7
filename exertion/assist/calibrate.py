"""Proposals calibrated on an annotator's own keys.

The uncalibrated proposals (``propose``) read one measure per channel and
scale it to the participant's own extremes: right in shape for the mouth,
often wrong in range and, where a measure runs the other way on a face
(the cardio sample's brows), wrong in sign. Here every measure the
landmarks give (``measures.MEASURES``), smoothed as ``propose`` smooths
and with blinks bridged, is a feature, standardised by the session's own
median and spread; each channel is a ridge regression from them to the
annotator's values on the frames they keyed, its strength chosen by
cross-validation over blocks of time (neighbouring frames are not
independent: a frame-wise choice would pick too little regularisation).
A measure that runs the other way simply gets a negative weight.

Keyed frames: each key's frame, and every frame between two keys of a
channel at most ``MAX_KEY_GAP_S`` apart (a span keyed densely, such as a
first minute: the annotator's own curve there is what they meant). A
handful of isolated poses gives one frame each.

Unsure frames: the head turned beyond ``propose.TURN_UNSURE_DEG`` from
the session's median pose, or a frame whose measures lie beyond what
calibration saw by enough to move that channel's proposal by more than
``EXTRAPOLATION`` (the regression's part that comes from outside the
calibrated range).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exertion.assist.measures import MEASURES, FaceMeasures
from exertion.assist.propose import (Proposals, Settings, bridge, reject_blinks, runs,
                                     smooth_runs, turned)
from exertion.errors import ExertionError

MAX_KEY_GAP_S = 2.0
MIN_FRAMES = 8            # fewer keyed frames with a face than this: no fit
EXTRAPOLATION = 0.05
ALPHAS = np.logspace(-3, 3, 13)
BLOCK_S = 5.0             # cross-validation blocks


# The measures of each channel's own region: penalised OWN_WEIGHT^2 times
# less than the rest, so a narrow calibration span (a first minute of
# walking, before the mouth ever opens wide) still extrapolates along the
# region's own measures rather than along whatever else moved with it.
OWN = {
    "mouth_open": ("mouth_aperture", "lip_gap_outer", "jaw_drop"),
    "mouth_stretch": ("mouth_width", "corner_height"),
    "eye_squint": ("eye_aperture", "upper_lid", "lower_lid"),
    "brows": ("brow_height", "brow_inner", "brow_outer", "brow_gap"),
}
OWN_WEIGHT = 10.0


class CalibrationError(ExertionError):
    """Too few keys to calibrate on."""


@dataclass
class Features:
    """Per-frame standardised measures (n, k); NaN rows where no face."""

    names: tuple[str, ...]
    x: np.ndarray
    centre: np.ndarray
    spread: np.ndarray
    blinks: np.ndarray


def features(fm: FaceMeasures, settings: Settings | None = None) -> Features:
    s = settings or Settings()
    fps = fm.frame_rate
    cols, blinks = [], np.zeros(len(fm.found), bool)
    for name in MEASURES:
        m = fm.values[name].astype(np.float64)
        if name == "eye_aperture":                  # before the lids: they bridge its blinks
            m, blinks = reject_blinks(m, fps, s.blink_ratio, s.blink_max_s)
        elif name in ("upper_lid", "lower_lid"):
            m = bridge(m, blinks)
        cols.append(smooth_runs(m, s.smooth_s * fps, int(round(s.median_s * fps)) | 1))
    x = np.column_stack(cols)
    ok = np.all(np.isfinite(x), axis=1)
    if ok.any():
        centre = np.median(x[ok], axis=0)
        q = np.percentile(x[ok], [10, 90], axis=0)
        spread = np.maximum((q[1] - q[0]) / 2.563, 1e-9)     # a normal's 10-90 range in sd
    else:
        centre, spread = np.zeros(x.shape[1]), np.ones(x.shape[1])
    z = (x - centre) / spread
    z[~ok] = np.nan
    return Features(MEASURES, z, centre, spread, blinks)


def keyed_frames(times: np.ndarray, keys: np.ndarray, fps: float, n: int) -> np.ndarray:
    """The frame mask a channel's keys calibrate: each key's frame and the
    frames between keys at most MAX_KEY_GAP_S apart."""
    mask = np.zeros(n, bool)
    if len(keys) == 0:
        return mask
    f = np.clip(np.round(np.asarray(keys) * fps).astype(int), 0, n - 1)
    mask[f] = True
    for a, b, ta, tb in zip(f[:-1], f[1:], keys[:-1], keys[1:]):
        if tb - ta <= MAX_KEY_GAP_S + 1e-9:
            mask[a:b + 1] = True
    return mask


@dataclass
class ChannelFit:
    weights: np.ndarray        # per standardised measure
    intercept: float
    alpha: float
    frames: int                # keyed frames with a face it was fitted on
    rmse_cv: float | None      # on held-out blocks (None: too few blocks)
    lo: np.ndarray = field(repr=False, default=None)    # feature range it saw
    hi: np.ndarray = field(repr=False, default=None)

    def predict(self, x: np.ndarray) -> np.ndarray:
        return x @ self.weights + self.intercept

    def extrapolated(self, x: np.ndarray) -> np.ndarray:
        """How much of each frame's value comes from beyond the range calibration saw."""
        beyond = x - np.clip(x, self.lo, self.hi)
        return np.abs(np.where(np.isfinite(beyond), beyond, 0.0) @ self.weights)

    def to_dict(self, names) -> dict:
        return {"weights": {n: round(float(w), 5) for n, w in zip(names, self.weights)},
                "intercept": round(self.intercept, 5), "alpha": float(self.alpha),
                "frames": self.frames,
                "rmse_cv": None if self.rmse_cv is None else round(self.rmse_cv, 4)}


def _ridge(x, y, alpha):
    from sklearn.linear_model import Ridge

    m = Ridge(alpha=alpha).fit(x, y)
    return m.coef_, float(m.intercept_)


def fit_channel(x: np.ndarray, y: np.ndarray, times: np.ndarray,
                emphasis: np.ndarray | None = None) -> ChannelFit:
    """Ridge from standardised measures ``x`` (m, k) to the keyed values
    ``y``; alpha by cross-validation over BLOCK_S blocks of time (or one
    block per key when the keys are isolated poses)."""
    e = np.ones(x.shape[1]) if emphasis is None else np.asarray(emphasis, dtype=np.float64)
    x_fit = x * e                         # a column scaled by e is penalised e^2 times less
    groups = np.floor(times / BLOCK_S).astype(int)
    blocks = np.unique(groups)
    best, scores = ALPHAS[len(ALPHAS) // 2], {}
    if len(blocks) >= 3:
        folds = np.array_split(blocks, min(5, len(blocks)))
        for a in ALPHAS:
            err = []
            for held in folds:
                test = np.isin(groups, held)
                if test.all() or not test.any():
                    continue
                w, b = _ridge(x_fit[~test], y[~test], a)
                err.append((np.clip(x_fit[test] @ w + b, 0, 1) - y[test]) ** 2)
            scores[a] = float(np.sqrt(np.mean(np.concatenate(err))))
        best = min(scores, key=scores.get)
    w, b = _ridge(x_fit, y, best)
    w = w * e
    return ChannelFit(w, b, float(best), int(len(y)), scores.get(best),
                      x.min(axis=0), x.max(axis=0))


@dataclass
class Calibration:
    annotator: str
    fits: dict[str, ChannelFit]
    keys: dict[str, int]             # keys per channel it read
    spans: list[tuple[float, float]]  # the keyed spans (poses: one frame each)
    notes: list[str] = field(default_factory=list)     # what the keys cannot tell

    def to_dict(self, names) -> dict:
        return {"annotator": self.annotator, "keys": self.keys,
                "keyed_spans_s": [[round(a, 3), round(b, 3)] for a, b in self.spans],
                "channels": {c: f.to_dict(names) for c, f in self.fits.items()},
                "notes": self.notes}


LOCKSTEP_R = 0.95      # channels keyed this much alike cannot be told apart
NARROW = 0.15          # keyed values spanning less than this (5th-95th percentile)


def limits(values: dict[str, np.ndarray]) -> list[str]:
    """What keys on the same frames cannot teach a fit: channels that move
    together (each is read from whatever moves, and parts ways with the
    truth where they do), and a channel keyed over a narrow range (its
    slope is a guess beyond it). ``values``: channel -> keyed values."""
    notes = []
    chans = [c for c, v in values.items() if len(v) >= MIN_FRAMES and np.std(v) > 1e-6]
    for i, a in enumerate(chans):
        for b in chans[i + 1:]:
            if len(values[a]) == len(values[b]):
                r = float(np.corrcoef(values[a], values[b])[0, 1])
                if abs(r) >= LOCKSTEP_R:
                    notes.append(f"{a} and {b} are keyed in lockstep (r = {r:.2f}): the fit "
                                 "cannot tell them apart; key a few poses where they differ")
    for c, v in values.items():
        if len(v) >= MIN_FRAMES:
            lo, hi = np.percentile(v, [5, 95])
            if hi - lo < NARROW:
                notes.append(f"{c} is keyed only from {lo:.2f} to {hi:.2f}: beyond that the "
                             "proposals are extrapolated (marked unsure where they go far)")
    return notes


def calibrate(feats: Features, fps: float, annotation, channels: list[str],
              span: tuple[float, float] | None = None) -> Calibration:
    """Fit each channel to ``annotation``'s keys (optionally only those in
    ``span``, seconds); CalibrationError naming what is missing."""
    n = len(feats.x)
    times = np.arange(n) / fps
    face = np.all(np.isfinite(feats.x), axis=1)
    fits, counts, union = {}, {}, np.zeros(n, bool)
    short, masks = [], {}
    for ch in channels:
        tr = annotation.track(ch)
        kt = np.asarray(tr.times, dtype=np.float64)
        kt = kt[kt <= (n - 0.5) / fps]          # keys past the video's end: no face to read
        if span is not None:
            kt = kt[(kt >= span[0]) & (kt <= span[1])]
        counts[ch] = int(len(kt))
        mask = keyed_frames(times, kt, fps, n) & face
        if mask.sum() < MIN_FRAMES:
            short.append(f"{ch} ({int(mask.sum())})")
            continue
        y = np.clip(tr.sample(times[mask]), 0, 1)
        own = np.array([OWN_WEIGHT if m in OWN.get(ch, ()) else 1.0 for m in feats.names])
        fits[ch] = fit_channel(feats.x[mask], y, times[mask], own)
        union |= mask
        masks[ch] = mask
    if not fits:
        raise CalibrationError(
            f"annotator {annotation.annotator!r} has too few keyed frames with a face to "
            f"calibrate on (at least {MIN_FRAMES} per channel; have {', '.join(short)})")
    spans = [(float(times[a]), float(times[b - 1])) for a, b in runs(union)]
    common = np.logical_and.reduce(list(masks.values()))
    keyed = {c: np.clip(annotation.track(c).sample(times[common]), 0, 1) for c in fits}
    return Calibration(annotation.annotator, fits, counts, spans, limits(keyed))


def propose_calibrated(feats: Features, fm: FaceMeasures, cal: Calibration,
                       channels: list[str]) -> tuple[Proposals, dict[str, np.ndarray]]:
    """(proposals in [0, 1], unsure mask per channel). A channel without a
    fit (too few keys) is left out."""
    n = len(feats.x)
    times = np.arange(n) / fm.frame_rate
    face = np.all(np.isfinite(feats.x), axis=1)
    away = turned(fm)
    values, unsure, scaling = {}, {}, {}
    for ch in channels:
        f = cal.fits.get(ch)
        if f is None:
            continue
        v = np.full(n, np.nan)
        v[face] = np.clip(f.predict(feats.x[face]), 0, 1)
        values[ch] = v
        unsure[ch] = away | (face & (f.extrapolated(np.nan_to_num(feats.x)) > EXTRAPOLATION))
        scaling[ch] = {"measure": f"{len(feats.names)} measures",
                       "calibrated_on": cal.annotator,
                       "frames": f.frames, "rmse_cv": f.rmse_cv}
    return Proposals(times, values, face, feats.blinks, scaling), unsure

