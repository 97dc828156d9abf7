"""Expression models: one RBF support-vector regressor per channel
(scikit-learn), inputs such as w, p, rcn and EPOC, targets the channel
normalised by the participant's expressivity; scaling inside the model.

Hyper-parameters as the thesis searched them: a coarse grid of C and gamma
in powers of ten with 0.5 steps of the exponent, then a finer grid (0.125
steps) around the best. Cross-validation is grouped: leave one participant
out when there are several, else contiguous time blocks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

COARSE_C = np.arange(-1.0, 3.01, 0.5)       # log10 C
COARSE_GAMMA = np.arange(-4.0, 0.01, 0.5)   # log10 gamma
DEFAULT_INPUTS = ("work_j", "power_w", "rcn", "epoc")
# the insensitive tube: 2 % of the 0-1 range (scikit-learn's 0.1 would be a
# tenth of the range, coarser than annotators key)
EPSILON = 0.02


@dataclass
class ChannelFit:
    channel: str
    C: float
    gamma: float
    cv_rmse: float                   # on the 0-1 scale
    svr: object = None               # the fitted sklearn SVR
    scaler: object = None
    searched: list = field(default_factory=list)


def _folds(groups: np.ndarray, n: int, k: int = 5):
    from sklearn.model_selection import KFold, LeaveOneGroupOut

    if len(np.unique(groups)) >= 2:
        return list(LeaveOneGroupOut().split(np.zeros(n), groups=groups)), "leave one participant out"
    return list(KFold(n_splits=k, shuffle=False).split(np.zeros(n))), f"{k} contiguous blocks"


def _cv_rmse(X, y, folds, C, gamma):
    from sklearn.svm import SVR

    errs = []
    for tr, te in folds:
        m = SVR(kernel="rbf", C=C, gamma=gamma, epsilon=EPSILON).fit(X[tr], y[tr])
        errs.append(np.mean((m.predict(X[te]) - y[te]) ** 2))
    return float(np.sqrt(np.mean(errs)))


def search(X, y, folds, jobs: int = 1, coarse_c=COARSE_C, coarse_g=COARSE_GAMMA):
    """Coarse-to-fine search; returns (C, gamma, cv rmse, every point tried)."""
    from joblib import Parallel, delayed

    def grid(cs, gs):
        pts = [(c, g) for c in cs for g in gs]
        res = Parallel(n_jobs=jobs)(delayed(_cv_rmse)(X, y, folds, 10 ** c, 10 ** g)
                                    for c, g in pts)
        return list(zip(pts, res))
    coarse = grid(coarse_c, coarse_g)
    (bc, bg), _ = min(coarse, key=lambda x: x[1])
    fine = grid(bc + np.arange(-0.375, 0.376, 0.125), bg + np.arange(-0.375, 0.376, 0.125))
    (fc, fg), err = min(coarse + fine, key=lambda x: x[1])
    return 10 ** fc, 10 ** fg, err, coarse + fine


def fit_channel(X, y, groups, channel: str, jobs: int = 1) -> ChannelFit:
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVR

    scaler = StandardScaler().fit(X)
    Xs = scaler.transform(X)
    folds, _ = _folds(groups, len(y))
    C, gamma, err, tried = search(Xs, y, folds, jobs)
    svr = SVR(kernel="rbf", C=C, gamma=gamma, epsilon=EPSILON).fit(Xs, y)
    return ChannelFit(channel, C, gamma, err, svr, scaler, tried)


def rbf_predict(X, mean, scale, support, dual, intercept, gamma):
    """Prediction from the model's plain arrays (no scikit-learn object)."""
    Xs = (np.asarray(X, dtype=float) - mean) / scale
    d2 = (np.sum(Xs ** 2, axis=1)[:, None] + np.sum(support ** 2, axis=1)[None, :]
          - 2 * Xs @ support.T)
    return np.exp(-gamma * np.maximum(d2, 0)) @ dual + intercept
