"""Hyper-parameter search speed: the thesis's coarse-to-fine search against
scikit-learn's exhaustive GridSearchCV over the same span (log10 C -1..3,
log10 gamma -4..0) at the fine step (0.125), on the same data and folds.

Data: the bundled samples exported at 2 Hz (the default model's table),
inputs work_j, power_w, rcn, epoc scaled; folds: 5 contiguous time blocks
per session. Both run with 2 workers. RMSE is compared on the same pooled
out-of-fold measure.

Goal (issue 9): >= 5x faster, CV RMSE within 2 %.

    python bench/train.py [--channels mouth_open,brows]
"""

import sys
import tempfile
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]


def main():
    import pandas as pd
    from sklearn.model_selection import GridSearchCV
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVR

    from exertion.cli import main as cli
    from exertion.trainer import expression as ex

    chans = ["mouth_stretch", "mouth_open", "eye_squint", "brows"]
    if "--channels" in sys.argv:
        chans = sys.argv[sys.argv.index("--channels") + 1].split(",")
    with tempfile.TemporaryDirectory() as tmp:
        table = Path(tmp) / "t.parquet"
        try:
            cli(["export", str(ROOT / "sample_sessions" / "cardio"),
                 str(ROOT / "sample_sessions" / "strength"), "--rate", "2", "-o", str(table)])
        except SystemExit:
            pass
        df = pd.read_parquet(table).sort_values(["session", "video_time_s"])
    inputs = list(ex.DEFAULT_INPUTS)
    df = df.dropna(subset=inputs + [f"{c}_norm" for c in chans])
    X = StandardScaler().fit_transform(df[inputs].to_numpy(float))
    folds = ex.block_folds(df["session"].to_numpy())
    cs, gs = ex.exhaustive_points()
    print(f"{len(X)} rows, {len(folds)} folds; coarse-to-fine vs exhaustive "
          f"{len(cs)}x{len(gs)} = {len(cs) * len(gs)} points")
    print(f"{'channel':15s} {'ours s':>7s} {'points':>6s} {'grid s':>7s} {'ratio':>6s} "
          f"{'ours RMSE':>9s} {'grid RMSE':>9s} {'diff %':>7s}")
    tot_a = tot_b = 0.0
    worst = 0.0
    for ch in chans:
        y = df[f"{ch}_norm"].to_numpy(float)
        t0 = time.perf_counter()
        C, g, err, tried = ex.search(X, y, folds, jobs=2)
        ta = time.perf_counter() - t0
        t0 = time.perf_counter()
        gsv = GridSearchCV(SVR(kernel="rbf", epsilon=ex.EPSILON, cache_size=500),
                           {"C": 10 ** cs, "gamma": 10 ** gs}, cv=folds,
                           scoring="neg_mean_squared_error", n_jobs=2, refit=False)
        gsv.fit(X, y)
        tb = time.perf_counter() - t0
        bp = gsv.best_params_
        grid_err = ex._cv_rmse(X, y, folds, bp["C"], bp["gamma"])
        diff = 100 * (err - grid_err) / grid_err
        worst = max(worst, diff)
        tot_a += ta
        tot_b += tb
        print(f"{ch:15s} {ta:7.1f} {len(tried):6d} {tb:7.1f} {tb / ta:6.1f} "
              f"{100 * err:9.2f} {100 * grid_err:9.2f} {diff:+7.2f}")
    print(f"total: ours {tot_a:.1f} s, exhaustive {tot_b:.1f} s: {tot_b / tot_a:.1f}x faster; "
          f"worst RMSE difference {worst:+.2f} % (goal >= 5x, within 2 %)")


if __name__ == "__main__":
    main()
