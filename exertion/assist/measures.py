"""Four face measures per frame, corrected for head pose.

Each frame's rigid points (``landmarks.RIGID``) are fitted to the
session's median face by a similarity transform (rotation, scale,
translation; Kabsch/Umeyama), twice, so the reference is the median of
already aligned faces. Distances are then taken between aligned 3-D points
and divided by the reference's inter-ocular distance (outer eye corners):
a turned or nodding head, or one nearer the camera, measures the same.

- mouth aperture: inner-lip gap (13-14)
- mouth width: mouth corners (61-291)
- eye aperture: upper to lower lid (159-145, 386-374), both eyes' mean
- brow height: brow (105/66/107, 334/296/336) above the eye's corner line
  (the brow over the eye, not over the upper lid: a squint lowers the lid
  and would otherwise read as a raised brow)

Calibration (``calibrate``) reads these four and the rest the kept points
give: the outer lips' gap (0-17), the jaw's drop (chin 152 below the nose
tip 1), the upper lip below the nose (0-2), the mouth corners' height
under the eye line, each lid apart from the eye's corner line (a squint
lowers the upper and raises the lower), the inner and outer brow heights
and the gap between the inner brows (a frown draws them together).

Frames whose head is turned far from the session's median pose, or whose
fit is poor, are dropped (``max_turn_deg``): no face there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exertion.assist.landmarks import INDEX, RIGID, FaceTrack

MAX_TURN_DEG = 40.0
MEASURES = ("mouth_aperture", "mouth_width", "eye_aperture", "brow_height",
            "lip_gap_outer", "jaw_drop", "upper_lip_raise", "corner_height",
            "upper_lid", "lower_lid", "brow_inner", "brow_outer", "brow_gap")


@dataclass
class FaceMeasures:
    values: dict[str, np.ndarray]     # measure -> (n,), NaN where no face
    turn_deg: np.ndarray              # rotation from the median pose (NaN: no face)
    found: np.ndarray                 # a face measured in this frame
    frame_rate: float


def _similarity(src: np.ndarray, dst: np.ndarray):
    """Batched Umeyama fit of src (n, k, 3) onto dst (k, 3): scale, rotation
    and translation such that s * R @ src + t ~ dst."""
    mu_s = src.mean(axis=1, keepdims=True)
    mu_d = dst.mean(axis=0, keepdims=True)
    a = src - mu_s
    b = dst - mu_d
    cov = np.einsum("nki,kj->nij", a, b) / src.shape[1]        # (n, 3, 3): sum a^T b
    u, sig, vt = np.linalg.svd(cov)
    d = np.sign(np.linalg.det(np.einsum("nij,njk->nik", u, vt)))
    fix = np.ones((len(src), 3))
    fix[:, 2] = d
    # R maps src into dst: R = V diag(fix) U^T
    rot = np.einsum("nji,nj,nkj->nik", vt, fix, u)
    var = (a ** 2).sum(axis=(1, 2)) / src.shape[1]
    scale = (sig * fix).sum(axis=1) / np.maximum(var, 1e-12)
    return scale, rot, mu_s[:, 0], mu_d[0]


def _apply(points, scale, rot, mu_s, mu_d):
    return scale[:, None, None] * np.einsum("nij,nkj->nki", rot, points - mu_s[:, None]) \
        + mu_d[None, None]


def align(points: np.ndarray, iterations: int = 2):
    """Every found frame's points in the reference frame: (aligned, turn_deg,
    reference). ``points`` is (n, k, 3) with NaN rows where no face."""
    found = np.isfinite(points[:, 0, 0])
    n = len(points)
    aligned = np.full(points.shape, np.nan, dtype=np.float64)
    turn = np.full(n, np.nan)
    if not found.any():
        return aligned, turn, None
    p = points[found].astype(np.float64)
    rig = [INDEX[i] for i in RIGID]
    # start: each face centred and of unit size, unrotated
    c = p - p[:, rig].mean(axis=1, keepdims=True)
    c /= np.sqrt((c[:, rig] ** 2).sum(axis=(1, 2)) / len(rig))[:, None, None]
    ref = np.median(c, axis=0)
    for _ in range(iterations):
        s, r, ms, md = _similarity(p[:, rig], ref[rig])
        a = _apply(p, s, r, ms, md)
        ref = np.median(a, axis=0)
    s, r, ms, md = _similarity(p[:, rig], ref[rig])
    a = _apply(p, s, r, ms, md)
    aligned[found] = a
    cos = np.clip((np.trace(r, axis1=1, axis2=2) - 1) / 2, -1, 1)
    turn[found] = np.degrees(np.arccos(cos))
    return aligned, turn, ref


def _dist(a, i, j):
    return np.linalg.norm(a[:, INDEX[i]] - a[:, INDEX[j]], axis=1)


def _above_line(a, p, c1, c2):
    """Distance of point p from the line through c1 and c2 (the eye corners)."""
    x, y0, y1 = a[:, INDEX[p]], a[:, INDEX[c1]], a[:, INDEX[c2]]
    d = y1 - y0
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    v = x - y0
    return np.linalg.norm(v - (v * d).sum(axis=1, keepdims=True) * d, axis=1)


def measure(track: FaceTrack, max_turn_deg: float = MAX_TURN_DEG) -> FaceMeasures:
    a, turn, ref = align(track.points)
    n = len(a)
    if ref is None:
        empty = {m: np.full(n, np.nan) for m in MEASURES}
        return FaceMeasures(empty, turn, np.zeros(n, bool), track.frame_rate)
    iod = float(np.linalg.norm(ref[INDEX[33]] - ref[INDEX[263]]))
    brow_r = np.mean([_above_line(a, b, 33, 133) for b in (105, 66, 107)], axis=0)
    brow_l = np.mean([_above_line(a, b, 362, 263) for b in (334, 296, 336)], axis=0)
    values = {
        "mouth_aperture": _dist(a, 13, 14) / iod,
        "mouth_width": _dist(a, 61, 291) / iod,
        "eye_aperture": (_dist(a, 159, 145) + _dist(a, 386, 374)) / (2 * iod),
        "brow_height": (brow_r + brow_l) / (2 * iod),
        "lip_gap_outer": _dist(a, 0, 17) / iod,
        "jaw_drop": _dist(a, 1, 152) / iod,
        "upper_lip_raise": _dist(a, 0, 2) / iod,
        "corner_height": (_above_line(a, 61, 33, 263) + _above_line(a, 291, 33, 263)) / (2 * iod),
        "upper_lid": (_above_line(a, 159, 33, 133) + _above_line(a, 386, 362, 263)) / (2 * iod),
        "lower_lid": (_above_line(a, 145, 33, 133) + _above_line(a, 374, 362, 263)) / (2 * iod),
        "brow_inner": (_above_line(a, 55, 33, 133) + _above_line(a, 285, 362, 263)) / (2 * iod),
        "brow_outer": (_above_line(a, 46, 33, 133) + _above_line(a, 276, 362, 263)) / (2 * iod),
        "brow_gap": _dist(a, 55, 285) / iod,
    }
    found = np.isfinite(turn) & (turn <= max_turn_deg)
    for v in values.values():
        v[~found] = np.nan
    return FaceMeasures(values, turn, found, track.frame_rate)
