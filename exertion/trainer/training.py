"""Training from exported tables: the per-channel SVRs, their
cross-validation under both schemes, the baselines beside them, and the
heart-rate check of the metabolic model, in one result the report and the
model file are written from."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from exertion.errors import InputError
from exertion.session import Participant
from exertion.trainer import expression as ex
from exertion.trainer import physiology as phys
from exertion.trainer.baselines import (GameRule, MultiOutput, boosted_trees,
                                        select_multi_output)
from exertion.trainer.metabolic import (MetabolicConstants, ParticipantFit, fit_participant,
                                        fit_trend, rcn_from_power, simulate_rcn)
from exertion.trainer.modelfile import METABOLIC_DEFAULT

MAX_ROWS = 2000          # rows the search, the baselines and the final fit use
MIN_PRESENT = 0.9        # an input must have values in this share of rows
MODELS = ("svr", "game_rule", "boosted_trees", "multi_output")
MODEL_LABELS = {"svr": "SVR per channel", "game_rule": "game rule (rcn ramp)",
                "boosted_trees": "boosted trees", "multi_output": "multi-output kernel ridge"}
SHORT_LABELS = {"svr": "SVR", "game_rule": "game rule", "boosted_trees": "boosted trees",
                "multi_output": "multi-output"}


@dataclass
class TrainResult:
    inputs: list[str]
    channels: list[str]
    fits: list
    selection: str
    schemes: list[str]
    cv: dict                  # channel -> model -> scheme -> RMSE on 0-100
    oof: dict                 # scheme -> model -> channel -> out-of-fold predictions (rows)
    rows: dict                # the used rows: session, participant, time, hr, targets ...
    ranges: dict              # input -> [min, max] seen in training
    rows_total: int
    rows_usable: int
    multi_output_params: tuple
    heart_rate: list = field(default_factory=list)   # per session: measured vs predicted
    row_step_s: float = 1.0   # the tables' time step (work_j is work per row)
    medians: dict = field(default_factory=dict)      # input -> median in training
    notes: list = field(default_factory=list)
    seconds: float = 0.0
    search: dict = field(default_factory=dict)     # where the C/gamma search ran, how long
    dynamics: object = None   # the face's fitted rise and fall constants (FaceDynamics)

    def winners(self, scheme: str) -> dict:
        return {ch: min(MODELS, key=lambda m: self.cv[ch][m][scheme]) for ch in self.channels}


def usable_inputs(df, wanted) -> tuple[list[str], list[str]]:
    missing = [c for c in wanted if c not in df.columns]
    if missing:
        raise InputError(f"inputs not in the tables: {', '.join(missing)}")
    use = [c for c in wanted if df[c].notna().mean() >= MIN_PRESENT]
    notes = [f"input {c} left out: missing in {100 * df[c].isna().mean():.0f} % of rows"
             for c in wanted if c not in use]
    if not use:
        raise InputError(f"no input column has values in {100 * MIN_PRESENT:.0f} % of rows")
    return use, notes


def table_channels(df, channels=None) -> list[str]:
    chans = list(channels) if channels else [k[:-5] for k in df.columns if k.endswith("_norm")]
    for ch in chans:
        if f"{ch}_norm" not in df.columns:
            raise InputError(f"no column {ch}_norm in the tables (channels there: "
                             f"{', '.join(k[:-5] for k in df.columns if k.endswith('_norm'))})")
    if not chans:
        raise InputError("the tables have no channel columns (<channel>_norm)")
    return chans


def check_tables(df, inputs=ex.DEFAULT_INPUTS, channels=None):
    """(inputs used, notes, channels) or an InputError saying what is wrong."""
    for col in ("session", "participant", "video_time_s"):
        if col not in df.columns:
            raise InputError(f"the tables have no {col} column: write them with exertion export")
    use, notes = usable_inputs(df, inputs)
    return use, notes, table_channels(df, channels)


def train(df, inputs=ex.DEFAULT_INPUTS, channels=None, jobs: int = 1, progress=None,
          max_rows: int = MAX_ROWS, select: str = "auto", scheduler: str | None = None) \
        -> TrainResult:
    """``scheduler``: a Dask scheduler's address for the C/gamma search
    (cluster.py); else ``jobs`` local processes."""
    from exertion.trainer.cluster import search_on

    with search_on(scheduler, jobs) as (n_jobs, place):
        res = _train(df, inputs, channels, n_jobs, progress, max_rows, select, place)
    res.search = place.to_dict()
    return res


def _train(df, inputs, channels, jobs, progress, max_rows, select, place) -> TrainResult:
    started = time.perf_counter()
    use, notes, chans = check_tables(df, inputs, channels)
    targets = [f"{c}_norm" for c in chans]
    key = df["session"].astype(str)
    if "annotator" in df.columns:
        key = key + "/" + df["annotator"].astype(str)
    df = df.assign(_key=key).sort_values(["_key", "video_time_s"], kind="stable")
    ok = df[use + targets].notna().all(axis=1).to_numpy()
    usable = int(ok.sum())
    if usable < 30:
        raise InputError(f"only {usable} rows have every input and channel: at least 30 needed")
    d = df[ok]
    if len(d) > max_rows:
        pick = np.unique(np.linspace(0, len(d) - 1, max_rows).round().astype(int))
        d = d.iloc[pick]
        notes.append(f"{usable} usable rows thinned evenly to {len(d)} for the search and fit")
    X = d[use].to_numpy(float)
    Y = d[targets].to_numpy(float)
    groups = d["participant"].astype(str).to_numpy()
    sessions = d["_key"].to_numpy()
    schemes = ex.cv_schemes(groups, sessions)
    sel = ex.selection_scheme(schemes, groups) if select == "auto" else select
    if sel not in schemes:
        raise InputError(f"cannot select on {sel}: the tables have one participant")
    if "participants" not in schemes:
        notes.append("one participant: leave-one-participant-out is not possible")
    elif sel == "blocks":
        notes.append(f"{len(np.unique(groups))} participants: C and gamma are chosen on the "
                     "time blocks; leave-one-participant-out is reported beside them")
    from sklearn.preprocessing import StandardScaler

    Xs = StandardScaler().fit_transform(X)
    tick = progress or (lambda *_: None)
    fits, cv = [], {ch: {m: {} for m in MODELS} for ch in chans}
    oof = {s: {m: {} for m in MODELS} for s in schemes}
    rcn_col = use.index("rcn") if "rcn" in use else None
    if rcn_col is None:
        notes.append("rcn is not an input: the game rule has nothing to ramp on")
    for j, ch in enumerate(chans):
        y = Y[:, j]
        with place.timed(f"search and fit {ch}"):
            f = ex.fit_channel(X, y, schemes[sel], ch, jobs)
        fits.append(f)
        if f.at_edge:
            notes.append(f"{ch}: the best C/gamma (C {f.C:.3g}, gamma {f.gamma:.3g}) lies on "
                         "the search grid's edge")
        for s, folds in schemes.items():
            preds = {
                "svr": ex.oof_predict(lambda: ex._svr(f.C, f.gamma), Xs, y, folds),
                "game_rule": (ex.oof_predict(lambda: GameRule(rcn_col), X, y, folds)
                              if rcn_col is not None else np.full(len(y), np.nan)),
                "boosted_trees": ex.oof_predict(boosted_trees, X, y, folds),
            }
            for m, p in preds.items():
                oof[s][m][ch] = p
                cv[ch][m][s] = 100 * ex.rmse(p, y)
        tick(ch)
    mo = select_multi_output(X, Y, schemes[sel])
    for s, folds in schemes.items():
        P = ex.oof_predict(lambda: MultiOutput(*mo), X, Y, folds)
        for j, ch in enumerate(chans):
            oof[s]["multi_output"][ch] = P[:, j]
            cv[ch]["multi_output"][s] = 100 * ex.rmse(P[:, j], Y[:, j])
    tick("multi-output")
    rows = {"session": d["session"].astype(str).to_numpy(), "key": sessions,
            "participant": groups, "video_time_s": d["video_time_s"].to_numpy(float),
            "targets": {ch: Y[:, j] for j, ch in enumerate(chans)}}
    # the span predictions hold inputs inside: where the training data lie
    # (1st-99th percentile), not the odd extreme a transition left
    ranges = {c: [float(np.percentile(X[:, i], 1)), float(np.percentile(X[:, i], 99))]
              for i, c in enumerate(use)}
    res = TrainResult(use, chans, fits, sel, list(schemes), cv, oof, rows, ranges, len(df),
                      usable, mo, notes=notes)
    res.medians = {c: float(np.median(X[:, i])) for i, c in enumerate(use)}
    res.dynamics = face_dynamics(df[ok], use, targets, fits, ranges)
    res.heart_rate = heart_rate_check(df)
    steps = [np.median(np.diff(g["video_time_s"].to_numpy(float)))
             for _, g in df.groupby("_key") if len(g) > 1]
    res.row_step_s = round(float(np.median(steps)), 6) if steps else 1.0
    res.seconds = time.perf_counter() - started
    return res


def face_dynamics(d, use, targets, fits, ranges):
    """The face's rise and fall constants, fitted on every usable row in time
    order (not only the thinned ones the search used): the keyed values
    against the fitted models' drive, as ``Model.predict`` computes it
    (inputs held inside their training span, weights in [0, 1])."""
    from exertion.trainer.dynamics import fit_dynamics

    X = d[use].to_numpy(float)
    lo = np.array([ranges[c][0] for c in use])
    hi = np.array([ranges[c][1] for c in use])
    Xc = np.clip(X, lo, hi)
    drive = {f.channel: np.clip(f.svr.predict(f.scaler.transform(Xc)), 0, 1) for f in fits}
    target = {f.channel: d[t].to_numpy(float) for f, t in zip(fits, targets)}
    return fit_dynamics(drive, target, d["video_time_s"].to_numpy(float), d["_key"].to_numpy())


def heart_rate_check(df) -> list[dict]:
    """Per session: heart rate from the motion's power by the metabolic
    default (published constants, between-segment power over 60 s) and by
    the formula refitted to this session, each run freely from the first
    measured value, against the measured heart rate."""
    out = []
    need = ("power_w", "hr", "rcn", "age", "sex", "height_cm", "weight_kg", "training_level")
    if any(c not in df.columns for c in need):
        return out
    for key, g in df.groupby("_key", sort=True):
        g = g.sort_values("video_time_s")
        ok = g["power_w"].notna() & g["hr"].notna()
        if ok.sum() < 20:
            continue
        g = g[ok]
        t = g["video_time_s"].to_numpy(float)
        dt = float(np.median(np.diff(t)))
        first = g.iloc[0]
        p = Participant(str(first["participant"]), str(first["sex"]), float(first["age"]),
                        float(first["height_cm"]), float(first["weight_kg"]),
                        float(first["training_level"]))
        hr_max = phys.hr_max_tanaka(p.age)
        hr_rest = phys.hr_rest_uth(hr_max, phys.vo2max_jackson(p.age, p.bmi, p.sex == "male",
                                                                p.training_level))
        power = g["power_w"].to_numpy(float)
        rcn = g["rcn"].to_numpy(float)
        hr = g["hr"].to_numpy(float)
        k = MetabolicConstants.published(p.training_level)
        default = rcn_from_power(power, k, rcn0=float(rcn[0]), dt=dt)
        fit = fit_participant(power, rcn, p.training_level)
        refit = np.concatenate([[rcn[0]], simulate_rcn(power[:-1], fit.constants,
                                                       rcn0=float(rcn[0]))])

        def stats(r):
            pred = hr_rest + r * (hr_max - hr_rest)
            c = float(np.corrcoef(pred, hr)[0, 1]) if np.std(pred) > 0 else float("nan")
            return pred, c, float(np.sqrt(np.mean((pred - hr) ** 2)))
        d_hr, d_r, d_e = stats(default)
        f_hr, f_r, f_e = stats(refit)
        out.append({"session": key, "participant": p.id,
                    "training_level": p.training_level, "time": t, "measured": hr,
                    "default": d_hr, "refit": f_hr,
                    "default_r": d_r, "default_rmse_bpm": d_e, "refit_r": f_r,
                    "refit_rmse_bpm": f_e, "step_s": dt,
                    "refit_constants": {"s": fit.constants.s, "c_up": fit.constants.c_up,
                                        "c_down": fit.constants.c_down}})
    return out


def metabolic_section(res, use: str) -> dict:
    """The model's metabolic part: the published default, or (``fitted``)
    the formula refitted to the training sessions, as trend lines over the
    training level when three or more levels were seen (the thesis's model),
    else the mean constants for every level. The per-session refits are kept either way."""
    fitted = [{"session": h["session"], "participant": h["participant"],
               "training_level": h["training_level"], "step_s": h["step_s"],
               **{k: round(v, 6) for k, v in h["refit_constants"].items()},
               "hr_r": round(h["refit_r"], 3), "hr_rmse_bpm": round(h["refit_rmse_bpm"], 2)}
              for h in res.heart_rate]
    if use == "published":
        return {**METABOLIC_DEFAULT, "fitted_sessions": fitted}
    if not fitted:
        raise InputError("--metabolic fitted: the tables have no sessions with both work and "
                         "heart rate to fit the formula on")

    fits = [ParticipantFit(f["training_level"], MetabolicConstants(f["s"], f["c_up"],
                                                                   f["c_down"]), f["s"], 0)
            for f in fitted]
    if len({f.training_level for f in fits}) >= 3:   # two points make any line
        tr = fit_trend(fits)
        lines = {"s": list(tr.s), "c_up": list(tr.c_up), "c_down": list(tr.c_down)}
    else:
        lines = {k: [float(np.mean([getattr(f.constants, k) for f in fits])), 0.0]
                 for k in ("s", "c_up", "c_down")}
    return {"model": "fitted", "work_method": "between", "step_s": float(fitted[0]["step_s"]),
            "trend": lines, "fitted_sessions": fitted,
            "note": "the formula refitted to the training sessions (intercept, slope over the "
                    "training level); w = the motion's power in each step"}
