"""From face measures to proposed keys, per participant.

Each channel reads one measure, in the direction the expression moves it
(mouth open: the lips part; stretch: the corners widen; squint: the lids
close; brows: down, so the brows come nearer the eyes). A participant's
neutral is the median over the rest segments (times outside every
exercise, or exercises of kind "rest"); with under ``MIN_REST_S`` of rest,
the session's 5th percentile in the channel's direction stands in (said in
the provenance). Full intensity is the session's ``peak_percentile`` in
that direction: proposals are relative to the participant's own strongest
moment, and an annotator drags their range (``lo``, ``hi``) to taste.

Blinks are rejected from the eye measure (short dips far below the eye's
running median, bridged); frames without a face stay gaps, never values.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d, median_filter

from exertion.assist.measures import FaceMeasures
from exertion.channels import Channel
from exertion.proposal import ProposalLayer, ProposedChannel
from exertion.thinning import DEFAULT_TOLERANCE, thin_mask

# channel -> (measure, direction: +1 the measure grows with the expression)
CHANNEL_MEASURES: dict[str, tuple[str, int]] = {
    "mouth_open": ("mouth_aperture", +1),
    "mouth_stretch": ("mouth_width", +1),
    "eye_squint": ("eye_aperture", -1),
    "brows": ("brow_height", -1),
}
MIN_REST_S = 2.0
TURN_UNSURE_DEG = 20.0   # a head turned further from its median pose: proposals unsure
WEAK_SNR = 8.0     # a peak under this many times the frame-to-frame noise is flagged


def _noise(m: np.ndarray) -> float:
    """The measure's frame-to-frame noise (robust: MAD of the differences)."""
    d = np.diff(m)
    d = d[np.isfinite(d)]
    if len(d) < 3:
        return 0.0
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2))


@dataclass
class Settings:
    smooth_s: float = 0.2           # Gaussian sigma: effort builds over seconds
    median_s: float = 0.5           # running median before it (outliers, jitter)
    peak_percentile: float = 99.0   # full intensity
    tolerance: float = DEFAULT_TOLERANCE
    blink_ratio: float = 0.6        # an eye below this share of its running median
    blink_max_s: float = 0.5        # ... for at most this long is a blink
    max_turn_deg: float = 40.0


@dataclass
class Proposals:
    """Per-frame proposals (NaN: gap) and the facts behind them."""

    times: np.ndarray
    values: dict[str, np.ndarray]
    found: np.ndarray
    blinks: np.ndarray
    scaling: dict[str, dict]


def runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """Contiguous True runs as (start, stop) index pairs."""
    d = np.diff(np.concatenate([[0], ok.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def smooth_runs(v: np.ndarray, sigma: float, median: int) -> np.ndarray:
    """A running median first (a landmark that jumps for a frame or a few is
    an outlier, not a movement), then a Gaussian; each run on its own."""
    out = v.copy()
    for a, b in runs(np.isfinite(v)):
        seg = v[a:b]
        if median > 1 and len(seg) >= median:
            seg = median_filter(seg, size=median, mode="nearest")
        if sigma > 0:
            seg = gaussian_filter1d(seg, sigma, mode="nearest")
        out[a:b] = seg
    return out


def reject_blinks(eye: np.ndarray, fps: float, ratio: float, max_s: float):
    """(eye with blinks bridged, blink mask): a blink is a dip below ``ratio``
    of the eye's running median (1 s), at most ``max_s`` long."""
    blink = np.zeros(len(eye), bool)
    w = max(3, int(round(fps)) | 1)
    for a, b in runs(np.isfinite(eye)):
        seg = eye[a:b]
        base = median_filter(seg, size=min(w, len(seg) | 1), mode="nearest")
        low = seg < ratio * base
        for s, e in runs(low):
            if (e - s) / fps <= max_s:
                s0, e0 = max(s - 1, 0), min(e + 1, len(seg))     # the lids' way down and up
                blink[a + s0:a + e0] = True
    return bridge(eye, blink), blink


def bridge(m: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``m`` across each run of ``mask`` (blinks): interpolated from the frames
    on either side, or NaN where a run reaches an end or a gap."""
    out = m.copy()
    for s, e in runs(mask):
        lo, hi = s - 1, e
        if lo >= 0 and hi < len(m) and np.isfinite(m[lo]) and np.isfinite(m[hi]):
            out[s:e] = np.interp(np.arange(s, e), [lo, hi], [m[lo], m[hi]])
        else:
            out[s:e] = np.nan
    return out


def rest_mask(times: np.ndarray, exercises) -> np.ndarray:
    rest = np.ones(len(times), bool)
    for e in exercises:
        if (e.kind or "").lower() == "rest":
            continue
        rest &= ~((times >= e.start_s) & (times < e.end_s))
    return rest


def scale(m: np.ndarray, direction: int, rest: np.ndarray, fps: float,
          peak_percentile: float, noise: float = 0.0) -> tuple[np.ndarray, dict]:
    ok = np.isfinite(m)
    info: dict = {}
    if not ok.any():
        return np.full(len(m), np.nan), {"neutral": None, "peak": None,
                                         "neutral_from": "no face"}
    at_rest = ok & rest
    if at_rest.sum() / fps >= MIN_REST_S:
        neutral = float(np.median(m[at_rest]))
        info["neutral_from"] = f"rest segments ({at_rest.sum() / fps:.1f} s)"
    else:
        neutral = float(np.percentile(m[ok], 5 if direction > 0 else 95))
        info["neutral_from"] = "the session's 5th percentile (under 2 s of rest)"
    peak = float(np.percentile(m[ok], peak_percentile if direction > 0
                               else 100 - peak_percentile))
    span = (peak - neutral) * direction
    info.update(neutral=round(neutral, 5), peak=round(peak, 5), noise=round(noise, 6),
                snr=round(span / noise, 2) if noise > 0 else None)
    if span < 1e-4:
        info["note"] = "no movement beyond the neutral: all 0"
        return np.where(ok, 0.0, np.nan), info
    if noise > 0 and span < WEAK_SNR * noise:
        info["note"] = (f"weak: the measure moves only {span / noise:.1f}x its frame-to-frame "
                        "noise (little movement, or a feature the model hardly sees on this "
                        "face); check by eye")
    return np.where(ok, np.clip((m - neutral) / (peak - neutral), 0, 1), np.nan), info


def propose(fm: FaceMeasures, channels: list[str], exercises=(), settings: Settings = None,
            ) -> Proposals:
    s = settings or Settings()
    fps = fm.frame_rate
    n = len(fm.found)
    times = np.arange(n) / fps
    rest = rest_mask(times, exercises)
    blinks = np.zeros(n, bool)
    out, scaling = {}, {}
    for ch in channels:
        name, direction = CHANNEL_MEASURES[ch]
        m = fm.values[name].astype(np.float64)
        if name == "eye_aperture":
            m, blinks = reject_blinks(m, fps, s.blink_ratio, s.blink_max_s)
        noise = _noise(m)
        m = smooth_runs(m, s.smooth_s * fps, int(round(s.median_s * fps)) | 1)
        v, info = scale(m, direction, rest, fps, s.peak_percentile, noise)
        info["measure"] = name
        out[ch], scaling[ch] = v, info
    return Proposals(times, out, fm.found, blinks, scaling)


def turned(fm: FaceMeasures) -> np.ndarray:
    """Frames with a face whose head is turned beyond TURN_UNSURE_DEG."""
    return fm.found & (np.nan_to_num(fm.turn_deg, nan=0.0) > TURN_UNSURE_DEG)


def unsure_spans(times: np.ndarray, mask: np.ndarray, fps: float) -> list[tuple[float, float]]:
    """Runs of unsure frames as spans reaching half a frame beyond them, so
    that no key sits on a span's end."""
    return [(max(0.0, float(times[a]) - 0.5 / fps), float(times[b - 1]) + 0.5 / fps)
            for a, b in runs(mask)]


def thin_keys(times: np.ndarray, values: np.ndarray, tolerance: float):
    """The keys a curve with gaps needs: each run thinned on its own."""
    keep = np.zeros(len(values), bool)
    for a, b in runs(np.isfinite(values)):
        keep[a:b] = thin_mask(times[a:b], values[a:b], tolerance)
    return times[keep], values[keep]


def gaps(times: np.ndarray, found: np.ndarray) -> list[tuple[float, float]]:
    """Spans with no face, from the first missing frame to the last."""
    return [(float(times[a]), float(times[b - 1])) for a, b in runs(~found)]


def to_layer(p: Proposals, name: str, channels: dict[str, Channel], fps: float,
             settings: Settings, provenance: dict,
             unsure: dict[str, np.ndarray] | None = None) -> ProposalLayer:
    """``unsure``: per channel, the frames whose proposal is unsure."""
    chans = {}
    for cid, v in p.values.items():
        t, k = thin_keys(p.times, v, settings.tolerance)
        spans = unsure_spans(p.times, unsure[cid], fps) if unsure and cid in unsure else []
        chans[cid] = ProposedChannel(channels[cid], t, np.clip(k, 0, 1), unsure=spans)
    prov = dict(provenance)
    prov["settings"] = asdict(settings)
    prov["scaling"] = p.scaling
    prov["frames"] = int(len(p.found))
    prov["frames_with_face"] = int(p.found.sum())
    prov["blink_frames"] = int(p.blinks.sum())
    if unsure:
        prov["unsure_frames"] = {c: int(m.sum()) for c, m in unsure.items()}
    return ProposalLayer(name, chans, fps, gaps(p.times, p.found), prov)
