"""Synthesis cost per frame: the bundled model's four channels (and the
metabolic step) for 1, 100 and 1000 characters at once.

Ours: the model's plain-array predictor (numpy), plus one vectorised step
of the metabolic formula for every character. Baselines in the same run:
scikit-learn's SVR.predict on the same support vectors, and calling our
predictor once per character (a naive engine loop). Also the exported ONNX
graph in ONNX Runtime (what an engine would run), when installed, and
Crowd.step: the real per-frame call of a game (every character's power in,
metabolic state advanced at 60 fps, weights out).

Goal (issue 9): 1000 characters in <= 16 ms.

    python bench/predict.py
"""

import time

import numpy as np


def timeit(fn, repeat=50):
    fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1000 * float(np.median(ts)), 1000 * float(np.percentile(ts, 95))


def _default_table():
    import tempfile
    from pathlib import Path

    import pandas as pd

    from exertion.cli import main as cli
    from exertion.trainer.build_default import RATE

    root = Path(__file__).resolve().parents[1] / "sample_sessions"
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp) / "t.parquet"
        try:
            cli(["export", str(root / "cardio"), str(root / "strength"), "--rate", RATE,
                 "-o", str(t)])
        except SystemExit:
            pass
        df = pd.read_parquet(t)
    # the rows the bundled model's fit used: in time order per session and
    # annotator, thinned evenly to build_default's ROWS (as training does)
    from exertion.trainer.build_default import ROWS

    df = df.assign(_key=df["session"].astype(str) + "/" + df["annotator"].astype(str))
    df = df.sort_values(["_key", "video_time_s"], kind="stable")
    targets = [c for c in df.columns if c.endswith("_norm")]
    df = df.dropna(subset=["work_j", "power_w", "rcn", "epoc", *targets])
    if len(df) > ROWS:
        df = df.iloc[np.unique(np.linspace(0, len(df) - 1, ROWS).round().astype(int))]
    return df


def main():
    from sklearn.svm import SVR

    from exertion.trainer.crowd import Crowd
    from exertion.trainer.metabolic import MetabolicConstants
    from exertion.trainer.predict import load_default_model

    m = load_default_model()
    lo, hi = m.lo, m.hi
    rng = np.random.default_rng(0)
    # scikit-learn SVRs fitted on the table the bundled model was trained on,
    # with its C and gamma (the same support vectors, up to solver tolerance)
    sk = []
    df = _default_table()
    Xt = df[m.inputs].to_numpy(float)
    for ch, mean, scale, sv, _, dual, b, gamma in m._ch:
        c = m.manifest["channels"][ch]
        s = SVR(kernel="rbf", C=c["C"], gamma=gamma, epsilon=0.02)
        s.fit((Xt - mean) / scale, df[f"{ch}_norm"].to_numpy(float))
        sk.append((s, mean, scale))
    nsv = sum(len(x[3]) for x in m._ch)
    print(f"bundled model: {len(m.channels)} channels, {nsv} support vectors in all, "
          f"inputs {', '.join(m.inputs)}")
    k = MetabolicConstants.published(5)
    try:
        import onnxruntime as ort

        from exertion.trainer.onnx_export import to_onnx

        sess = ort.InferenceSession(to_onnx(m), providers=["CPUExecutionProvider"])
    except ImportError:
        sess = None
    print(f"{'characters':>10s} {'ours p50':>9s} {'p95':>6s} {'sklearn p50':>11s} "
          f"{'loop p50':>9s} {'ONNX RT p50':>11s} {'Crowd.step':>10s} {'p95':>6s}  (ms per frame)")
    for n in (1, 100, 1000):
        X = lo + rng.uniform(0, 1, (n, len(lo))) * (hi - lo)
        rcn = rng.uniform(0, 1, n)
        w = rng.uniform(0, 400, n)

        def ours():
            d = np.where(w > k.s, k.c_up * (w - k.s) * (1 - rcn) ** 2,
                         k.c_down * (w - k.s) * rcn) / 60.0
            np.clip(rcn + d, 0, 1)
            return m.predict(X)

        def sklearn():
            Xc = np.clip(X, lo, hi)
            return [np.clip(s.predict((Xc - mean) / scale), 0, 1) for s, mean, scale in sk]

        def loop():
            return [m.predict(X[i:i + 1]) for i in range(n)]
        a50, a95 = timeit(ours)
        b50, _ = timeit(sklearn)
        c50, _ = timeit(loop, 5 if n > 100 else 20)
        gain = np.ones(len(m.channels), np.float32)
        X32 = X.astype(np.float32)
        state = {"face_in": np.zeros((n, len(m.channels)), np.float32),
                 "dt": np.array([1 / 60], np.float32)}
        d50 = timeit(lambda: sess.run(None, {"inputs": X32, "expressivity": gain, **state}))[0] \
            if sess else float("nan")
        check = max(float(np.max(np.abs(ours()[ch] - v))) for ch, v in zip(m.channels, sklearn()))
        crowd = Crowd(m, rng.integers(0, 11, n), rng.uniform(18, 70, n), rng.random(n) < 0.5,
                      rng.uniform(150, 200, n), rng.uniform(50, 110, n))
        power = rng.uniform(0, 400, n)
        e50, e95 = timeit(lambda: crowd.step(power, 1 / 60), 120)
        print(f"{n:10d} {a50:9.3f} {a95:6.3f} {b50:11.3f} {c50:9.2f} {d50:11.3f} "
              f"{e50:10.3f} {e95:6.3f}   "
              f"(max |ours - sklearn| {check:.1e})")
    print("goal: 1000 characters <= 16 ms")


if __name__ == "__main__":
    main()
