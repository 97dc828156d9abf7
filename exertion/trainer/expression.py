"""Expression models: one RBF support-vector regressor per channel
(scikit-learn), inputs such as w, p, rcn and EPOC, targets the channel
normalised by the participant's expressivity; scaling inside the model.

Hyper-parameters as the thesis searched them: a coarse grid of C and gamma
in powers of ten with 0.5 steps of the exponent, then a finer grid (0.125
steps) around the best, inside the same span. Cross-validation is grouped:
leave one participant out, and contiguous time blocks within each session.

The baselines the report sets beside it live in ``trainer.baselines``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

COARSE_C = np.arange(-1.0, 3.01, 0.5)       # log10 C
COARSE_GAMMA = np.arange(-4.0, 0.01, 0.5)   # log10 gamma
FINE_STEP = 0.125
DEFAULT_INPUTS = ("work_j", "power_w", "rcn", "epoc")
# the insensitive tube: 2 % of the 0-1 range (scikit-learn's 0.1 would be a
# tenth of the range, coarser than annotators key)
EPSILON = 0.02
BLOCKS = 5


@dataclass
class ChannelFit:
    channel: str
    C: float
    gamma: float
    cv_rmse: float                   # on the 0-1 scale, on the selection folds
    svr: object = None               # the fitted sklearn SVR
    scaler: object = None
    searched: list = field(default_factory=list)   # ((log C, log gamma), rmse)
    at_edge: bool = False            # the best lies on the grid's border


# -- folds -------------------------------------------------------------------

def block_folds(sessions, k: int = BLOCKS):
    """k folds, fold i = the i-th contiguous piece of every session (rows
    in time order within a session), so each fold tests every session."""
    sessions = np.asarray(sessions)
    fold = np.empty(len(sessions), dtype=int)
    for s in np.unique(sessions):
        idx = np.flatnonzero(sessions == s)
        fold[idx] = np.minimum(np.arange(len(idx)) * k // max(len(idx), 1), k - 1)
    return [(np.flatnonzero(fold != i), np.flatnonzero(fold == i)) for i in range(k)
            if (fold == i).any() and (fold != i).any()]


def participant_folds(groups):
    """Leave one participant out (None with fewer than two participants)."""
    groups = np.asarray(groups)
    u = np.unique(groups)
    if len(u) < 2:
        return None
    return [(np.flatnonzero(groups != g), np.flatnonzero(groups == g)) for g in u]


def cv_schemes(groups, sessions) -> dict:
    out = {}
    lopo = participant_folds(groups)
    if lopo is not None:
        out["participants"] = lopo
    out["blocks"] = block_folds(sessions)
    return out


def selection_scheme(schemes: dict, groups) -> str:
    """Leave-one-participant-out selects when there are three or more
    participants; with fewer it tests only on unseen kinds of exercise, so
    the blocks select and the participant folds are reported."""
    return "participants" if "participants" in schemes and len(np.unique(groups)) >= 3 \
        else "blocks"


# -- the search ----------------------------------------------------------------

def _svr(C, gamma):
    from sklearn.svm import SVR

    return SVR(kernel="rbf", C=C, gamma=gamma, epsilon=EPSILON, cache_size=500)


def oof_predict(make, X, y, folds):
    """Out-of-fold predictions of a model factory (NaN where never tested)."""
    out = np.full(y.shape, np.nan)
    for tr, te in folds:
        out[te] = make().fit(X[tr], y[tr]).predict(X[te])
    return out


def rmse(pred, y) -> float:
    ok = np.isfinite(pred) & np.isfinite(y)
    if y.ndim > 1:
        ok = ok.all(axis=1)
    return float(np.sqrt(np.mean((pred[ok] - y[ok]) ** 2))) if ok.any() else float("nan")


def _cv_rmse(X, y, folds, C, gamma):
    return rmse(oof_predict(lambda: _svr(C, gamma), X, y, folds), y)


def _grid(X, y, folds, pts, jobs):
    from joblib import Parallel, delayed

    res = Parallel(n_jobs=jobs)(delayed(_cv_rmse)(X, y, folds, 10 ** c, 10 ** g)
                                for c, g in pts)
    return list(zip(pts, res))


def search(X, y, folds, jobs: int = 1, coarse_c=COARSE_C, coarse_g=COARSE_GAMMA):
    """Coarse-to-fine search; returns (C, gamma, cv rmse, every point tried)."""
    coarse = _grid(X, y, folds, [(c, g) for c in coarse_c for g in coarse_g], jobs)
    (bc, bg), _ = min(coarse, key=lambda x: x[1])
    near = np.arange(-3, 4) * FINE_STEP

    def around(b, span):
        v = b + near
        return v[(v >= span[0] - 1e-9) & (v <= span[-1] + 1e-9)]
    seen = {(round(c, 6), round(g, 6)) for (c, g), _ in coarse}
    fine_pts = [(c, g) for c in around(bc, coarse_c) for g in around(bg, coarse_g)
                if (round(c, 6), round(g, 6)) not in seen]
    tried = coarse + _grid(X, y, folds, fine_pts, jobs)
    (fc, fg), err = min(tried, key=lambda x: x[1])
    return 10 ** fc, 10 ** fg, err, tried


def exhaustive_points(coarse_c=COARSE_C, coarse_g=COARSE_GAMMA):
    """Every point of the fine grid over the coarse grid's span (the baseline
    the coarse-to-fine search is measured against)."""
    cs = np.arange(coarse_c[0], coarse_c[-1] + 1e-9, FINE_STEP)
    gs = np.arange(coarse_g[0], coarse_g[-1] + 1e-9, FINE_STEP)
    return cs, gs


def fit_channel(X, y, folds, channel: str, jobs: int = 1) -> ChannelFit:
    """Scaled inputs, searched C and gamma, then one SVR on all rows given."""
    from sklearn.preprocessing import StandardScaler

    scaler = StandardScaler().fit(X)
    Xs = scaler.transform(X)
    C, gamma, err, tried = search(Xs, y, folds, jobs)
    lc, lg = np.log10(C), np.log10(gamma)
    edge = bool(np.isclose(lc, COARSE_C[[0, -1]]).any()
                or np.isclose(lg, COARSE_GAMMA[[0, -1]]).any())
    svr = _svr(C, gamma).fit(Xs, y)
    return ChannelFit(channel, C, gamma, err, svr, scaler, tried, edge)


def rbf_predict(X, mean, scale, support, dual, intercept, gamma, support_sq=None, work=None):
    """Prediction from the model's plain arrays (no scikit-learn object).
    ``support_sq`` (the support vectors' squared norms) may be precomputed;
    ``work`` is an (rows x support vectors) buffer to reuse: a fresh kernel
    matrix per call costs page faults (a third of the time at 1000 rows)."""
    Xs = (np.asarray(X, dtype=float) - mean) / scale
    if support_sq is None:
        support_sq = np.sum(support * support, axis=1)
    shape = (len(Xs), len(support))
    d2 = work if work is not None and work.shape == shape else np.empty(shape)
    np.matmul(Xs, support.T, out=d2)
    d2 *= -2.0
    d2 += np.sum(Xs * Xs, axis=1)[:, None]
    d2 += support_sq[None, :]
    np.maximum(d2, 0, out=d2)
    np.multiply(d2, -gamma, out=d2)
    np.exp(d2, out=d2)
    return d2 @ dual + intercept
