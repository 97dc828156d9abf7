"""The baselines the report sets beside the per-channel SVRs, as
scikit-learn estimators (parameters stored unchanged in ``__init__``,
fitted state with a trailing underscore, ``check_is_fitted`` before
predicting; ``check_estimator`` runs on both in the tests):

- ``GameRule``: what games do today, a ramp on the normalised heart rate;
- ``MultiOutput``: one RBF kernel ridge model for every channel at once;
- ``boosted_trees()``: scikit-learn's histogram gradient boosting.
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.ensemble import HistGradientBoostingRegressor
from sklearn.kernel_ridge import KernelRidge
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted, validate_data

from exertion.trainer.expression import oof_predict, rmse


class GameRule(RegressorMixin, BaseEstimator):
    """``clip(b + a max(rcn - t, 0), 0, 1)`` on the column ``rcn_column``:
    a channel ramping linearly with the normalised heart rate above a
    threshold. t, a, b are fitted (least squares for each of ``thresholds``
    thresholds from 0 to 0.9), which is kinder to the rule than the
    hand-set constants games ship with.

    Parameters
    ----------
    rcn_column : int
        Which input column is rcn.
    thresholds : int
        How many thresholds between 0 and 0.9 are tried.

    Attributes
    ----------
    threshold_, slope_, intercept_ : float
        The fitted t, a and b.
    """

    def __init__(self, rcn_column: int = 0, thresholds: int = 37):
        self.rcn_column = rcn_column
        self.thresholds = thresholds

    def fit(self, X, y):
        X, y = validate_data(self, X, y, y_numeric=True)
        if not 0 <= self.rcn_column < X.shape[1]:
            raise ValueError(f"rcn_column {self.rcn_column} is not a column of X "
                             f"({X.shape[1]} columns)")
        r = X[:, self.rcn_column]
        best = None
        for t in np.linspace(0, 0.9, self.thresholds):
            h = np.maximum(r - t, 0)
            A = np.column_stack([np.ones_like(h), h])
            (b, a), *_ = np.linalg.lstsq(A, y, rcond=None)
            err = np.sum((np.clip(b + a * h, 0, 1) - y) ** 2)
            if best is None or err < best[0]:
                best = (err, t, a, b)
        _, self.threshold_, self.slope_, self.intercept_ = (float(v) for v in best)
        return self

    def predict(self, X):
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        h = np.maximum(X[:, self.rcn_column] - self.threshold_, 0)
        return np.clip(self.intercept_ + self.slope_ * h, 0, 1)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.regressor_tags.poor_score = True   # one clipped ramp on one column, by design
        return tags


class MultiOutput(RegressorMixin, BaseEstimator):
    """One model for every channel at once: RBF kernel ridge regression on
    the standardised inputs, so all channels share one kernel and move
    together.

    Parameters
    ----------
    alpha : float
        Ridge regularisation.
    gamma : float
        RBF kernel width on the standardised inputs.

    Attributes
    ----------
    scaler_ : StandardScaler
    model_ : KernelRidge
    """

    GRID_ALPHA = (1e-3, 1e-2, 1e-1, 1.0)
    GRID_GAMMA = (1e-2, 1e-1, 1.0)

    def __init__(self, alpha: float = 0.1, gamma: float = 0.1):
        self.alpha = alpha
        self.gamma = gamma

    def fit(self, X, Y):
        X, Y = validate_data(self, X, Y, multi_output=True, y_numeric=True)
        self.scaler_ = StandardScaler().fit(X)
        self.model_ = KernelRidge(alpha=self.alpha, kernel="rbf", gamma=self.gamma)
        self.model_.fit(self.scaler_.transform(X), Y)
        return self

    def predict(self, X):
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        return self.model_.predict(self.scaler_.transform(X))

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags


def select_multi_output(X, Y, folds) -> tuple[float, float]:
    """(alpha, gamma) of MultiOutput with the lowest out-of-fold RMSE."""
    scores = {(a, g): rmse(oof_predict(lambda: MultiOutput(a, g), X, Y, folds), Y)
              for a in MultiOutput.GRID_ALPHA for g in MultiOutput.GRID_GAMMA}
    return min(scores, key=scores.get)


def boosted_trees() -> HistGradientBoostingRegressor:
    """Gradient-boosted trees, scikit-learn's histogram implementation,
    moderate settings (no per-channel search)."""
    return HistGradientBoostingRegressor(max_iter=200, learning_rate=0.05, max_leaf_nodes=15,
                                         min_samples_leaf=10, random_state=0)
