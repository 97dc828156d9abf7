"""The thesis's metabolic formula: mechanical work drives the normalised
heart rate ``rcn`` up or down, with constants from the training level.

    s      = 71.134 - 0.42    TL
    c_up   = 0.0056 - 0.00043 TL
    c_down = 0.0009 + 0.00025 TL
    d_rcn  = c_up   (w - s) (1 - rcn)^2   if w >  s
    d_rcn  = c_down (w - s) rcn           if w <= s

One step is 1 s by default; ``w`` is in the formula's own units (J per
step, see the trainer's biomechanics for how it is measured).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from exertion.trainer import physiology as phys


@dataclass(frozen=True)
class MetabolicConstants:
    s: float
    c_up: float
    c_down: float

    @classmethod
    def published(cls, training_level: float) -> "MetabolicConstants":
        return TrendModel.published().constants(training_level)


def d_rcn(w, rcn, s, c_up, c_down):
    """The formula's change of rcn in one step of work ``w`` (scalars, or
    arrays of characters)."""
    if np.ndim(w) == 0 and np.ndim(rcn) == 0 and np.ndim(s) == 0:
        return c_up * (w - s) * (1.0 - rcn) ** 2 if w > s else c_down * (w - s) * rcn
    return np.where(w > s, c_up * (w - s) * (1.0 - rcn) ** 2, c_down * (w - s) * rcn)


def step_rcn(rcn: float, w: float, k: MetabolicConstants) -> float:
    return float(np.clip(rcn + d_rcn(w, rcn, k.s, k.c_up, k.c_down), 0.0, 1.0))


def simulate_rcn(w, k: MetabolicConstants, rcn0: float = 0.0) -> np.ndarray:
    """rcn after each step of work ``w`` (kept in [0, 1]: the loop feeds its
    own output back, so it must not drift out of range)."""
    out = np.empty(len(w))
    r = rcn0
    for i, wi in enumerate(np.asarray(w, dtype=float)):
        r = step_rcn(r, wi, k)
        out[i] = r
    return out


# -- refitting from data (as the thesis did) -----------------------------------

@dataclass(frozen=True)
class ParticipantFit:
    training_level: float
    constants: MetabolicConstants
    tree_threshold: float   # where the shallow tree split (the refined s starts here)
    steps: int


def fit_participant(w, rcn, training_level: float) -> ParticipantFit:
    """One participant: a depth-1 regression tree (scikit-learn) splits the
    rcn changes on w into a rising and a falling branch; the threshold is
    then refined, and each branch's constant fitted by least squares."""
    from sklearn.tree import DecisionTreeRegressor

    w = np.asarray(w, dtype=float)[:-1]
    r = np.asarray(rcn, dtype=float)
    d = np.diff(r)
    r = r[:-1]
    tree = DecisionTreeRegressor(max_depth=1, min_samples_leaf=max(5, len(w) // 20))
    tree.fit(w[:, None], d)
    t0 = float(tree.tree_.threshold[0]) if tree.tree_.node_count > 1 else float(np.median(w))

    def branch_fit(s):
        up = w > s
        x_up = (w[up] - s) * (1 - r[up]) ** 2
        x_dn = (w[~up] - s) * r[~up]
        c_up = float(np.dot(x_up, d[up]) / max(np.dot(x_up, x_up), 1e-12))
        c_dn = float(np.dot(x_dn, d[~up]) / max(np.dot(x_dn, x_dn), 1e-12))
        err = np.sum((d[up] - c_up * x_up) ** 2) + np.sum((d[~up] - c_dn * x_dn) ** 2)
        return err, c_up, c_dn

    grid = np.linspace(t0 - 15, t0 + 15, 121)
    errs = [branch_fit(s)[0] for s in grid]
    s = float(grid[int(np.argmin(errs))])
    fine = np.linspace(s - 0.25, s + 0.25, 51)
    s = float(fine[int(np.argmin([branch_fit(x)[0] for x in fine]))])
    _, c_up, c_dn = branch_fit(s)
    return ParticipantFit(training_level, MetabolicConstants(s, c_up, c_dn), t0, len(w))


@dataclass(frozen=True)
class TrendModel:
    """Constants as straight lines over training level (the thesis's model)."""

    s: tuple[float, float]        # intercept, slope
    c_up: tuple[float, float]
    c_down: tuple[float, float]

    def constants(self, training_level: float) -> MetabolicConstants:
        tl = float(training_level)
        return MetabolicConstants(self.s[0] + self.s[1] * tl, self.c_up[0] + self.c_up[1] * tl,
                                  self.c_down[0] + self.c_down[1] * tl)

    @classmethod
    def published(cls) -> "TrendModel":
        return cls((71.134, -0.42), (0.0056, -0.00043), (0.0009, 0.00025))


def fit_trend(fits: list[ParticipantFit]) -> TrendModel:
    tl = np.array([f.training_level for f in fits])

    def line(values):
        slope, intercept = np.polyfit(tl, values, 1)
        return float(intercept), float(slope)
    return TrendModel(line([f.constants.s for f in fits]),
                      line([f.constants.c_up for f in fits]),
                      line([f.constants.c_down for f in fits]))


def evaluate(w, rcn, k: MetabolicConstants, train_fraction: float = 2 / 3) -> dict:
    """The thesis's check: simulate the last third from the actual rcn where it
    starts; correlation and RMSE in % of the range."""
    w = np.asarray(w, dtype=float)
    rcn = np.asarray(rcn, dtype=float)
    cut = int(len(w) * train_fraction)
    sim = simulate_rcn(w[cut:-1], k, rcn0=float(rcn[cut]))
    truth = rcn[cut + 1:]
    r = float(np.corrcoef(sim, truth)[0, 1]) if np.std(sim) > 0 and np.std(truth) > 0 else \
        float("nan")
    return {"r": r, "rmse_pct": float(100 * np.sqrt(np.mean((sim - truth) ** 2)))}


def metabolic_outputs(rcn, participant, step_s: float = 1.0) -> dict[str, np.ndarray]:
    """Heart rate, VO2, EPOC, respiration and energy from rcn, by the
    physiology defaults (physiology.md); every output stays inside its
    physiological range however long the run (rcn is kept in [0, 1], EPOC
    saturates where accumulation and decay balance)."""
    p = participant
    male = p.sex == "male"
    r = np.clip(np.asarray(rcn, dtype=float), 0, 1)
    hr_max = phys.hr_max_tanaka(p.age)
    vo2max = phys.vo2max_jackson(p.age, p.bmi, male, p.training_level)
    hr_rest = phys.hr_rest_uth(hr_max, vo2max)
    hr = hr_rest + r * (hr_max - hr_rest)
    epoc = phys.epoc_series(r, step_s)
    return {"hr": hr, "rcn": r, "vo2": phys.vo2_from_rcn(r, vo2max), "epoc": epoc,
            "respiration": phys.respiration_from_rcn(r),
            "energy": phys.energy_keytel(hr, p.weight_kg, p.age, male)}


# -- the default that behaves ---------------------------------------------------------
# With the published constants, 1 s steps make every work definition
# misbehave (all-segment work saturates rcn in seconds; rest recovers in
# seconds). Checked against the physiology in system.md, the choice that
# behaves: w = the body's positive total-energy increments (Winter's work
# with transfer within and between segments, W_wb), as mean power in W over
# a 60 s step; the formula's change applies per minute (spread over the
# seconds). Then a walk settles low, jumping or running climbs over minutes,
# rest recovers over several minutes (tests/test_metabolic.py).
WORK_METHOD = "between"
STEP_S = 60.0


def rcn_from_power(power_w, k: MetabolicConstants, rcn0: float = 0.0,
                   step_s: float = STEP_S, dt: float = 1.0) -> np.ndarray:
    """rcn every ``dt`` seconds from mechanical power sampled every ``dt``:
    w is the power averaged over the trailing step, and each second applies
    dt / step of the formula's change per step."""
    p = np.asarray(power_w, dtype=float)
    n = max(1, int(round(step_s / dt)))
    c = np.concatenate([[0.0], np.cumsum(p)])
    idx = np.arange(1, len(p) + 1)
    lo = np.maximum(idx - n, 0)
    w = (c[idx] - c[lo]) / (idx - lo)
    out = np.empty(len(p))
    r = rcn0
    frac = dt / step_s
    for i, wi in enumerate(w.tolist()):
        r = float(np.clip(r + frac * d_rcn(wi, r, k.s, k.c_up, k.c_down), 0.0, 1.0))
        out[i] = r
    return out


def _simulate_span(w, rcn, k, a, b):
    sim = simulate_rcn(w[a:b - 1], k, rcn0=float(rcn[a]))
    truth = rcn[a + 1:b]
    r = float(np.corrcoef(sim, truth)[0, 1]) if np.std(sim) > 0 and np.std(truth) > 0 else \
        float("nan")
    return r, float(100 * np.sqrt(np.mean((sim - truth) ** 2)))


def compare_models(participants, folds: int = 10) -> dict:
    """The thesis's evaluation. ``participants``: [(w, rcn, training level)].

    - "per participant": constants fitted to each participant's first 2/3,
      tested on its last 1/3 (contiguous);
    - "pooled": one set of constants fitted to everyone's first 2/3;
    - "generic": the published trend lines (no fitting);
    - "10-fold": per participant, contiguous folds: fitted on nine, tested
      on the held-out one.
    Returns mean r and mean RMSE (% of range) per model."""
    rows = {"per participant": [], "pooled": [], "generic": [], "10-fold": []}
    train = []
    for w, rcn, tl in participants:
        w, rcn = np.asarray(w, float), np.asarray(rcn, float)
        cut = int(len(w) * 2 / 3)
        train.append((w[:cut], rcn[:cut], tl))
        own = fit_participant(w[:cut], rcn[:cut], tl).constants
        rows["per participant"].append(_simulate_span(w, rcn, own, cut, len(w)))
        rows["generic"].append(_simulate_span(w, rcn, TrendModel.published().constants(tl),
                                              cut, len(w)))
        edges = np.linspace(0, len(w), folds + 1).astype(int)
        for f in range(folds):
            a, b = edges[f], edges[f + 1]
            keep = np.ones(len(w), bool)
            keep[a:b] = False
            # fit on the other folds' steps (changes within each kept run)
            ww, rr = w[keep], rcn[keep]
            k = fit_participant(ww, rr, tl).constants
            rows["10-fold"].append(_simulate_span(w, rcn, k, a, b))
    pw = np.concatenate([t[0] for t in train])
    pr = np.concatenate([t[1] for t in train])
    pooled = fit_participant(pw, pr, float(np.mean([t[2] for t in train]))).constants
    for w, rcn, tl in participants:
        cut = int(len(w) * 2 / 3)
        rows["pooled"].append(_simulate_span(np.asarray(w, float), np.asarray(rcn, float),
                                             pooled, cut, len(w)))
    return {name: {"r": float(np.nanmean([x[0] for x in v])),
                   "rmse_pct": float(np.mean([x[1] for x in v]))} for name, v in rows.items()}
