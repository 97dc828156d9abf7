"""Continuous synthesis (issue 34) beside the per-second one it replaced,
in the same run, with the same bundled model.

Per shared BVH file (CMU jumps, CMU walk, the HumanIK walk), for every
channel: the largest change within 1/30 s and its 99th percentile, the
range of the effort channels, and how the per-second means correlate with
the per-second prediction (work in 1 s blocks held for the whole second,
the metabolic state stepped once a second, no face dynamics: what
``predict`` wrote before). Then the cross-validated RMSE on the samples
trained both ways (tables with per-second power vs continuous power), and
the crowd's cost per 60 Hz frame for 1000 characters with and without its
face dynamics.

Goals: within 1/30 s no change above 0.10 and a 99th percentile <= 0.035;
effort channels range >= 0.15 on the jumps; per-second means r >= 0.95;
CV RMSE no worse than 2 %; the crowd's frame <= 16 ms. Add ``--busy`` to
run a CPU-bound process beside it.

    python bench/continuity.py [--busy] [--no-train]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from exertion.io.bvh import read_bvh  # noqa: E402
from exertion.session import Participant  # noqa: E402
from exertion.trainer.biomech import energies, work  # noqa: E402
from exertion.trainer.metabolic import metabolic_outputs, rcn_from_power  # noqa: E402
from exertion.trainer.predict import (expression_inputs, load_default_model,  # noqa: E402
                                      model_constants, predict_motion)

SHARED = ROOT.parent / "shared" / "data" / "motion"
FILES = ("cmu-01_01-jumps.bvh", "cmu-12_01-walk.bvh", "humanik-bvhtoolbox-walk01.bvh")
EFFORT = ("mouth_stretch", "eye_squint", "brows")
PERSON = Participant("bench", "female", 30, 170, 60, 5)


def per_second(model, motion, p, rcn0=0.05):
    """The synthesis as it was: 1 s blocks held, the state stepped per second."""
    e = energies(motion, p.height_cm / 100, p.weight_kg, p.sex)
    t_s, _, power_s, _ = work(e, 1.0, "between")
    meta = model.manifest.get("metabolic") or {}
    k = model_constants(model, p.training_level)
    rcn_s = rcn_from_power(power_s, k, rcn0=rcn0, step_s=float(meta.get("step_s", 60.0)))
    outs = metabolic_outputs(np.concatenate([[rcn0], rcn_s]), p, 1.0)
    t = e.time
    knots = np.concatenate([[0.0], t_s + 1.0])
    state = {k_: np.interp(t, knots, v) for k_, v in outs.items()}
    state["power_w"] = power_s[np.minimum((t / 1.0).astype(int), len(t_s) - 1)]
    row = float(model.manifest.get("provenance", {}).get("row_step_s", 1.0))
    X = expression_inputs(model, {**state, "work_j": state["power_w"] * row})
    return t, model.predict(X)


def jumps_per_frame(t, v):
    k = max(1, int(round((1 / 30) / (t[1] - t[0]))))
    d = np.abs(v[k:] - v[:-k])
    return float(d.max()), float(np.percentile(d, 99))


def second_means(t, v):
    sec = (t // 1.0).astype(int)
    full = np.bincount(sec) >= 0.9 * np.median(np.bincount(sec))
    return (np.bincount(sec, v) / np.maximum(np.bincount(sec), 1))[full]


def curves_table(model):
    print("curves (per channel: max change in 1/30 s, its p99, range; r of per-second means)")
    print(f"{'file':34s} {'channel':14s} {'before max/p99':>15s} {'now max/p99':>13s} "
          f"{'range':>6s} {'r':>6s}")
    worst = {"max": 0.0, "p99": 0.0, "r": 1.0, "range": 1.0}
    for name in FILES:
        motion = read_bvh(SHARED / name)
        t0, before = per_second(model, motion, PERSON)
        now = predict_motion(model, motion, PERSON)
        for ch in model.channels:
            bm, bp = jumps_per_frame(t0, before[ch])
            nm, np99 = jumps_per_frame(now.time_s, now.curves[ch])
            a, b = second_means(now.time_s, now.curves[ch]), second_means(t0, before[ch])
            r = float(np.corrcoef(a, b)[0, 1]) if np.std(a) > 1e-6 and np.std(b) > 1e-6 \
                else float("nan")
            span = float(np.ptp(now.curves[ch]))
            print(f"{name:34s} {ch:14s} {bm:7.3f}/{bp:.3f} {nm:7.3f}/{np99:.3f} {span:6.3f} "
                  f"{r:6.3f}")
            worst["max"] = max(worst["max"], nm)
            worst["p99"] = max(worst["p99"], np99)
            if ch in EFFORT:
                if np.isfinite(r):
                    worst["r"] = min(worst["r"], r)
                if "jumps" in name:
                    worst["range"] = min(worst["range"], span)
    print(f"worst: max {worst['max']:.3f} (goal <= 0.10), p99 {worst['p99']:.3f} (goal <= "
          f"0.035), effort range on the jumps {worst['range']:.3f} (goal >= 0.15), r of the "
          f"effort channels {worst['r']:.3f} (goal >= 0.95)")
    dyn = model.dynamics
    print("face dynamics (rise / fall, s): " + ", ".join(
        f"{c} {dyn.rise_s[c]:g}/{dyn.fall_s[c]:g}" for c in model.channels))


def cv_rmse():
    """Both ways of computing the tables' power, trained the same way."""
    import tempfile

    from exertion.io import worklog
    from exertion.io.tables import read_tables, write_table
    from exertion.trainer.build_default import RATE
    from exertion.trainer.expression import DEFAULT_INPUTS
    from exertion.trainer.export import export_tables, plan_export
    from exertion.trainer.training import train

    samples = ROOT / "sample_sessions"
    out = {}
    smooth = worklog.WorkLog.smooth_power_at
    for label, how in (("per-second", worklog.WorkLog.power_at), ("continuous", smooth)):
        worklog.WorkLog.smooth_power_at = how
        try:
            with tempfile.TemporaryDirectory() as d:
                table, _ = export_tables(plan_export([samples / "cardio",
                                                      samples / "strength"]), RATE)
                write_table(table, Path(d) / "t.parquet")
                df, _ = read_tables([Path(d) / "t.parquet"])
                t0 = time.perf_counter()
                res = train(df, list(DEFAULT_INPUTS), jobs=2)
                out[label] = ({ch: res.cv[ch]["svr"][res.selection] for ch in res.channels},
                              time.perf_counter() - t0, res.selection)
        finally:
            worklog.WorkLog.smooth_power_at = smooth
    print(f"CV RMSE (0-100, SVR, {out['continuous'][2]} folds), samples at {RATE} Hz rows:")
    for ch in out["continuous"][0]:
        a, b = out["per-second"][0][ch], out["continuous"][0][ch]
        print(f"  {ch:14s} per-second {a:6.2f}   continuous {b:6.2f}   ratio {b / a:5.3f} "
              f"(goal <= 1.02)")
    print(f"  training took {out['per-second'][1]:.0f} s / {out['continuous'][1]:.0f} s")


def crowd_cost(n=1000, frames=600):
    from exertion.trainer.crowd import Crowd
    from exertion.trainer.dynamics import FaceDynamics

    model = load_default_model()
    rng = np.random.default_rng(1)
    timings = {}
    for label in ("instant face", "with dynamics"):
        crowd = Crowd(model, rng.uniform(2, 9, n), 30, rng.random(n) < 0.5, 175, 70)
        if label == "instant face":
            crowd.dynamics = FaceDynamics.instant(model.channels)
        power = rng.uniform(50, 400, n)
        for f in range(60):                                   # warm up first
            crowd.step(power, 1 / 60)
        ts = []
        for f in range(frames):
            t0 = time.perf_counter()
            crowd.step(power * (1 + 0.3 * np.sin(f / 60)), 1 / 60)
            ts.append(time.perf_counter() - t0)
        timings[label] = (1000 * np.median(ts), 1000 * np.percentile(ts, 95))
    base = timings["instant face"][0]
    for label, (med, p95) in timings.items():
        print(f"crowd of {n} at 60 Hz, {label:13s}: median {med:5.2f} ms, p95 {p95:5.2f} ms "
              f"(goal <= 16 ms; x{med / base:.2f} the instant face)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--busy", action="store_true", help="a CPU-bound process beside it")
    ap.add_argument("--no-train", action="store_true", help="skip the two trainings")
    args = ap.parse_args()
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if args.busy else None
    try:
        print(f"load {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
              + (", a busy process beside" if busy else ""))
        model = load_default_model()
        curves_table(model)
        crowd_cost()
        if not args.no_train:
            cv_rmse()
        print(f"load {os.getloadavg()[0]:.2f} at the end")
    finally:
        if busy:
            busy.kill()


if __name__ == "__main__":
    main()
