"""Inter-annotator agreement on representative poses (and on whole curves).

Per channel and overall: mean absolute difference between annotators in %
of the range (the thesis: 11 %), ICC(2,1) and ICC(3,k) (pingouin: two-way
random single rater, two-way mixed mean of k raters), Krippendorff's alpha
at the interval level (the krippendorff package); Bland-Altman per pair.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from exertion.errors import InputError
from exertion.io.inspect import video_info
from exertion.io.poses import load_pose_set, pose_sets
from exertion.io.ratings import pose_ratings
from exertion.io.store import current_keys


def icc(ratings: np.ndarray) -> dict[str, float]:
    """ICCs of a targets x raters matrix (complete rows only), via pingouin."""
    import pandas as pd
    import pingouin as pg

    r = np.asarray(ratings, dtype=float)
    r = r[np.all(np.isfinite(r), axis=1)]
    if r.shape[0] < 2 or r.shape[1] < 2:
        return {}
    t, k = np.meshgrid(np.arange(r.shape[0]), np.arange(r.shape[1]), indexing="ij")
    df = pd.DataFrame({"target": t.ravel(), "rater": k.ravel(), "score": r.ravel()})
    res = pg.intraclass_corr(df, targets="target", raters="rater", ratings="score")
    # pingouin names them ICC2/ICC3k (older) or ICC(A,1)/ICC(C,k) (newer)
    names = {"ICC1": "icc1_1", "ICC(1,1)": "icc1_1", "ICC2": "icc2_1", "ICC(A,1)": "icc2_1",
             "ICC3": "icc3_1", "ICC(C,1)": "icc3_1", "ICC1k": "icc1_k", "ICC(1,k)": "icc1_k",
             "ICC2k": "icc2_k", "ICC(A,k)": "icc2_k", "ICC3k": "icc3_k", "ICC(C,k)": "icc3_k"}
    return {names[row["Type"]]: float(row["ICC"]) for _, row in res.iterrows()
            if row["Type"] in names}


def alpha(data: np.ndarray, level: str = "interval") -> float:
    """Krippendorff's alpha of a raters x units matrix (NaN = missing)."""
    import krippendorff

    return float(krippendorff.alpha(reliability_data=np.asarray(data, dtype=float),
                                    level_of_measurement=level))


def mean_abs_diff(matrix: np.ndarray) -> float:
    """Mean over targets of the mean pairwise |difference| (targets x raters)."""
    diffs = []
    for row in np.asarray(matrix, dtype=float):
        v = row[np.isfinite(row)]
        if len(v) >= 2:
            diffs.append(np.mean([abs(a - b) for a, b in itertools.combinations(v, 2)]))
    return float(np.mean(diffs)) if diffs else float("nan")


@dataclass
class Agreement:
    annotators: list[str]
    poses: list[float]
    channels: list[str]
    values: np.ndarray                    # poses x annotators x channels (NaN: not keyed)
    rows: dict[str, dict] = field(default_factory=dict)
    curves: dict[str, dict] = field(default_factory=dict)


def pose_values(annotations: dict, poses: list[float], channels: list[str]) -> np.ndarray:
    out = np.full((len(poses), len(annotations), len(channels)), np.nan)
    for j, a in enumerate(annotations.values()):
        for c, ch in enumerate(channels):
            tr = a.tracks.get(ch)
            if tr is None:
                continue
            idx = tr.find(poses)
            hit = idx >= 0
            out[hit, j, c] = tr.values[idx[hit]]
    return out


def compute(annotations: dict, poses: list[float], channels: list[str]) -> Agreement:
    if len(annotations) < 2:
        raise InputError(f"agreement needs at least two annotators, found "
                         f"{len(annotations)} ({', '.join(annotations) or 'none'})")
    return compute_values(list(annotations), poses, channels,
                          pose_values(annotations, poses, channels))


def compute_values(annotators: list[str], poses: list[float], channels: list[str],
                   vals: np.ndarray) -> Agreement:
    """Agreement from pose values (poses x annotators x channels, NaN where
    not keyed): also what a study stacks over its sessions."""
    if len(annotators) < 2:
        raise InputError(f"agreement needs at least two annotators, found "
                         f"{len(annotators)} ({', '.join(annotators) or 'none'})")
    shared = np.sum(np.isfinite(vals).all(axis=2), axis=1) >= 2
    if not shared.any():
        raise InputError("no pose is keyed by two annotators: nothing to compare (key the "
                         "poses in blind mode: exertion annotate SESSION --poses NAME)")
    ag = Agreement(list(annotators), list(poses), list(channels), vals)
    for c, ch in enumerate(channels + ["overall"]):
        if ch == "overall":
            m = vals.transpose(0, 2, 1).reshape(-1, vals.shape[1])  # (pose, channel) x rater
        else:
            m = vals[:, :, c]
        keyed = np.sum(np.isfinite(m), axis=1) >= 2
        m = m[keyed]
        iccs = icc(m)
        ag.rows[ch] = {
            "targets": int(len(m)),
            "mad_pct": 100 * mean_abs_diff(m),
            "icc2_1": iccs.get("icc2_1", float("nan")),
            "icc3_k": iccs.get("icc3_k", float("nan")),
            "alpha_interval": alpha(m.T, "interval") if len(m) >= 2 else float("nan"),
        }
    return ag


def curve_agreement(annotations: dict, channels: list[str], fps: float) -> dict:
    """Whole curves, frame by frame, over the time each pair of annotators
    shares (both have keys around it): MAD % and Pearson r."""
    out = {}
    for (na, a), (nb, b) in itertools.combinations(annotations.items(), 2):
        for ch in channels:
            ta, tb = a.tracks[ch], b.tracks[ch]
            if len(ta) < 2 or len(tb) < 2:
                continue
            lo, hi = max(ta.times[0], tb.times[0]), min(ta.times[-1], tb.times[-1])
            if hi - lo < 1.0:
                continue
            t = np.arange(np.ceil(lo * fps), np.floor(hi * fps) + 1) / fps
            va, vb = ta.sample(t), tb.sample(t)
            r = float(np.corrcoef(va, vb)[0, 1]) if np.std(va) > 0 and np.std(vb) > 0 else \
                float("nan")
            out.setdefault(f"{na} ~ {nb}", {})[ch] = {
                "seconds": float(hi - lo), "mad_pct": float(100 * np.mean(np.abs(va - vb))),
                "r": r}
    return out


def session_agreement(session, pose_name: str | None = None):
    """Agreement on one of a session's pose sets (the only one when not
    named): its blind ratings (``ratings.pose_ratings``), with whole-curve
    agreement between full keyings; -> (Agreement, the pose set's name).
    Unsaved journal edits count."""
    sets = pose_sets(session)
    if pose_name is None:
        if len(sets) != 1:
            raise InputError(f"{session.folder}: {len(sets)} pose sets "
                             f"({', '.join(sets) or 'none; make one with exertion poses'}): "
                             "choose one with --poses")
        pose_name = sets[0]
    times = load_pose_set(session, pose_name)
    fps = video_info(session).fps if session.video else None
    channels = [c.id for c in session.channels]
    ag = compute(pose_ratings(session, pose_name, fps), times, channels)
    full = {n: current_keys(session, n, fps).annotation for n in session.annotators()}
    ag.curves = curve_agreement({n: a for n, a in full.items()
                                 if sum(len(t) for t in a.tracks.values()) > 4 * len(times)},
                                channels, fps or 30.0)
    return ag, pose_name
