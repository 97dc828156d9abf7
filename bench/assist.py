"""Assisted keying: how good the proposals are, and how fast.

1. The bundled samples (rendered faces with truth.json): RMSE of the
   proposals against the truth per channel, as proposed (full intensity at
   the participant's 99th percentile) and after one range drag (the best
   lo/hi, what an annotator's drag can reach), with the correlation.
2. ../shared/data/video/grid-bbaf2n.mpg (a real talking face): correlation
   of mouth aperture with the speech envelope (dB), at lag 0 and the best
   lag within +-200 ms.
3. Speed on one core (the process pinned to CPU 0): frames per second of
   decode + landmarks + measures on a 720p30 clip (the cardio sample's first
   10 s scaled up) against real time, with 640x480 as the baseline.
4. A scripted corrector: the keys needed to bring each channel within 0.05
   of the truth everywhere, starting from nothing against starting from the
   accepted proposals (one accept and one drag, then corrections).
5. Calibrated on the annotator's own keys (issue 36): on the first 60 s of
   the samples' keyer, RMSE against the truth on the rest, beside the
   uncalibrated proposals and the best single drag (fitted on the truth
   itself) in the same run; on the 18 poses of annotator ann_a only; the
   share of frames an accepted proposal leaves within 0.05 of the truth;
   the error where the proposals say they are sure and where unsure.
   On the GRID clip: a dozen poses keyed from the lips seen, and the
   calibrated mouth-open proposal against the speech on the rest.
6. A whole study (``--study DIR``, default out/bench-study, generated once
   with python -m exertion.samples.study DIR --participants 2 --video):
   frames per second per core here, and on a Dask LocalCluster of 1 and of
   2 workers, with the speed-up of 2 over 1.

Goals: speed >= 1x real time for 720p30 on one core (issue 15); calibrated
RMSE <= 0.08 for every channel of both samples (issue 36).

    python bench/assist.py [--quick] [--study DIR]
"""

import os
import sys
import time
from pathlib import Path

import numpy as np

from exertion.assist.landmarks import track_video
from exertion.assist.measures import measure
from exertion.assist.propose import Settings, propose, thin_keys
from exertion.io.session_file import load_session
from exertion.io.video import VideoSource
from exertion.samples.testvideo import copy_clip

ROOT = Path(__file__).resolve().parents[1]
CHANNELS = ["mouth_stretch", "mouth_open", "eye_squint", "brows"]
WITHIN = 0.05
TRACKS = {}         # sample -> (session, face track, proposals, truth), from section 1


def best_range(v, truth):
    """lo, hi minimising |lo + v (hi - lo) - truth| (least squares, clipped)."""
    ok = np.isfinite(v)
    A = np.column_stack([1 - v[ok], v[ok]])
    lo, hi = np.linalg.lstsq(A, truth[ok], rcond=None)[0]
    lo, hi = float(np.clip(lo, 0, 1)), float(np.clip(hi, 0, 1))
    return lo, max(hi, lo)


def corrections(truth, keys_t=None, keys_v=None, fps=30.0, limit=20000):
    """Keys a corrector adds (each at the frame furthest from the truth, set
    to the truth there) until the linear curve through the keys is within
    WITHIN everywhere."""
    t = np.arange(len(truth)) / fps
    kt = [] if keys_t is None else list(keys_t)
    kv = [] if keys_v is None else list(keys_v)
    keys = dict(zip(np.round(np.asarray(kt) * fps).astype(int).tolist(), kv))
    added = 0
    while added < limit:
        if keys:
            f = np.array(sorted(keys))
            curve = np.interp(t, f / fps, [keys[i] for i in f])
        else:
            curve = np.zeros(len(truth))
        err = np.abs(curve - truth)
        worst = int(np.argmax(err))
        if err[worst] <= WITHIN:
            return added
        keys[worst] = float(truth[worst])
        added += 1
    return added


def samples(quick):
    print("1. proposals against the truth (bundled samples; RMSE on the 0-1 scale)")
    rows = {}
    for name in ("cardio",) if quick else ("cardio", "strength"):
        s = load_session(ROOT / "sample_sessions" / name)
        import json

        truth = json.loads((s.folder / "truth.json").read_text())["curves"]
        with VideoSource(s.video, prefetch=False, cache_mb=16) as v:
            t0 = time.perf_counter()
            track = track_video(v)
            el = time.perf_counter() - t0
            fps, n = v.fps, v.frame_count
        p = propose(measure(track), CHANNELS, s.exercises, Settings())
        TRACKS[name] = (s, track, p, truth)
        print(f"   {name}: {n} frames in {el:.1f} s ({n / el:.0f} frames/s, 2 cores), "
              f"faces in {track.found.mean() * 100:.0f} %")
        print(f"   {'channel':14s} {'RMSE':>6s} {'after drag':>10s} {'r':>6s}   "
              f"keys to within {WITHIN}: from nothing / from proposals (+2 gestures)")
        for ch in CHANNELS:
            tv = np.asarray(truth[ch], dtype=float)[:n]
            pv = p.values[ch][:len(tv)]
            ok = np.isfinite(pv)
            rmse = float(np.sqrt(np.mean((pv[ok] - tv[ok]) ** 2)))
            lo, hi = best_range(pv, tv)
            dv = lo + pv * (hi - lo)
            rmse_d = float(np.sqrt(np.mean((dv[ok] - tv[ok]) ** 2)))
            r = float(np.corrcoef(pv[ok], tv[ok])[0, 1])
            scratch = corrections(tv, fps=fps)
            kt, kv = thin_keys(p.times[:len(tv)], dv, 0.01)
            fixed = corrections(tv, kt, kv, fps=fps)
            weak = " (flagged weak)" if p.scaling[ch].get("note") else ""
            print(f"   {ch:14s} {rmse:6.3f} {rmse_d:10.3f} {r:6.2f}   {scratch:5d} / {fixed:5d}"
                  f"   ratio {fixed / max(scratch, 1):.2f}{weak}")
            rows[(name, ch)] = (rmse, rmse_d, r, scratch, fixed)
    return rows


def speech_db(clip, fps, n):
    """The clip's sound level per video frame (dB RMS), on the video's clock."""
    from exertion.io.audio import read_audio

    a = read_audio(clip)
    hop, start, x = a.rate / fps, int(round(-a.start_s * a.rate)), a.samples
    env = np.array([np.sqrt(np.mean(x[max(0, start + int(i * hop)):
                                      max(1, start + int((i + 1) * hop))] ** 2) + 1e-12)
                    for i in range(n)])
    return 20 * np.log10(env)


def grid():
    print("2. a real talking face (GRID bbaf2n): mouth aperture against the speech envelope")
    clip = ROOT.parent / "shared" / "data" / "video" / "grid-bbaf2n.mpg"
    if not clip.exists():
        print("   ../shared/data is not here: skipped")
        return
    with VideoSource(clip, prefetch=False) as v:
        track = track_video(v)
        fps, n = v.fps, v.frame_count
    ap = measure(track).values["mouth_aperture"]
    db = speech_db(clip, fps, n)
    rs = {}
    for lag in range(-6, 7):
        a_, e_ = (ap[lag:], db[:n - lag]) if lag >= 0 else (ap[:n + lag], db[-lag:])
        ok = np.isfinite(a_)
        rs[lag] = float(np.corrcoef(a_[ok], e_[ok])[0, 1])
    best = max(rs, key=rs.get)
    print(f"   faces in {track.found.mean() * 100:.0f} % of {n} frames; r at lag 0 = {rs[0]:.2f}, "
          f"best r = {rs[best]:.2f} with the mouth {abs(best) / fps * 1000:.0f} ms "
          f"{'after' if best > 0 else 'before'} the sound")


def speed():
    import tempfile

    print("3. speed on one core (pinned to CPU 0): decode + landmarks + measures")
    src = ROOT / "sample_sessions" / "cardio" / "video.mp4"
    before = os.sched_getaffinity(0)
    with tempfile.TemporaryDirectory() as d:
        clips = {}
        for size in ((640, 480), (1280, 720)):
            clips[size] = Path(d) / f"{size[1]}p.mp4"
            copy_clip(src, clips[size], 10.0, size)
        os.sched_setaffinity(0, {0})
        try:
            res = {}
            for size, path in clips.items():
                with VideoSource(path, prefetch=False) as v:
                    t0 = time.perf_counter()
                    track = track_video(v)
                    measure(track)
                    el = time.perf_counter() - t0
                    res[size] = v.frame_count / el
        finally:
            os.sched_setaffinity(0, before)
    base = res[(640, 480)]
    for size, fps in res.items():
        print(f"   {size[0]}x{size[1]}: {fps:.0f} frames/s = {fps / 30:.1f}x real time at 30 fps"
              f" ({fps / base:.2f} of 640x480)")
    hd = res[(1280, 720)] / 30
    print(f"   goal >= 1x real time for 720p30 on one core: {hd:.1f}x "
          f"{'met' if hd >= 1 else 'MISSED'}")


def _scores(v, tv, mask):
    ok = np.isfinite(v) & mask
    if not ok.any():
        return float("nan"), float("nan")
    e = v[ok] - tv[ok]
    return float(np.sqrt(np.mean(e ** 2))), float(np.mean(np.abs(e) <= WITHIN))


def calibration():
    from exertion.assist.calibrate import calibrate, features, propose_calibrated
    from exertion.io.annotation_file import read_annotation

    print("5. calibrated on the annotator's own keys (RMSE against the truth; share of frames "
          f"within {WITHIN})")
    worst = 0.0
    for name, (s, track, p, truth) in TRACKS.items():
        fm = measure(track)
        feats = features(fm)
        n = len(fm.found)
        t = np.arange(n) / fm.frame_rate
        keyer = read_annotation(s.annotation_path("keyer"), s.channels)[0]
        poses = read_annotation(s.folder / "annotations" / "poses" / "poses18" / "ann_a.json",
                                s.channels)[0]
        runs = {"first 60 s": (keyer, (0.0, 60.0), t > 60.0),
                "18 poses": (poses, None, np.ones(n, bool))}
        print(f"   {name}: {'channel':14s} {'as proposed':>11s} {'best drag':>9s} "
              f"{'60 s':>6s} {'within':>6s} {'sure/unsure':>13s} {'18 poses':>8s} {'within':>6s}")
        res = {}
        for label, (ann, span, rest) in runs.items():
            cal = calibrate(feats, fm.frame_rate, ann, CHANNELS, span)
            res[label] = (propose_calibrated(feats, fm, cal, CHANNELS), rest)
            for note in cal.notes:
                print(f"   {name}, {label}: {note}")
        for ch in CHANNELS:
            tv = np.asarray(truth[ch], dtype=float)[:n]
            rest60 = runs["first 60 s"][2]
            raw, _ = _scores(p.values[ch], tv, rest60)
            lo, hi = best_range(p.values[ch], tv)
            drag, _ = _scores(lo + p.values[ch] * (hi - lo), tv, rest60)
            (c60, u60), _ = res["first 60 s"]
            e60, w60 = _scores(c60.values[ch], tv, rest60)
            sure, _ = _scores(c60.values[ch], tv, rest60 & ~u60[ch])
            unsure, _ = _scores(c60.values[ch], tv, rest60 & u60[ch])
            (cp, _), _ = res["18 poses"]
            ep, wp = _scores(cp.values[ch], tv, np.ones(n, bool))
            worst = max(worst, e60, ep)
            print(f"   {'':{len(name)}s}  {ch:14s} {raw:11.3f} {drag:9.3f} {e60:6.3f} "
                  f"{w60 * 100:5.0f}% {sure:6.3f}/{unsure:6.3f} {ep:8.3f} {wp * 100:5.0f}%")
        share = np.mean([(res['first 60 s'][0][1][c] & runs['first 60 s'][2]).sum()
                         / runs['first 60 s'][2].sum() for c in CHANNELS])
        print(f"   {'':{len(name)}s}  unsure after the first 60 s: {share * 100:.0f} % of the "
              "frames (mean over channels)")
    print(f"   goal RMSE <= 0.08 for every channel of both samples: worst {worst:.3f} "
          f"{'met' if worst <= 0.08 else 'MISSED'}")


def grid_calibrated():
    from exertion.annotation import Annotation
    from exertion.assist.calibrate import calibrate, features, propose_calibrated
    from exertion.assist.propose import Settings as S, propose as prop
    from exertion.channels import DEFAULT_CHANNELS
    from exertion.track import Track

    clip = ROOT.parent / "shared" / "data" / "video" / "grid-bbaf2n.mpg"
    if not clip.exists():
        return
    print("   GRID, calibrated: 12 poses in the first half keyed from the lips seen "
          "(the uncalibrated proposal there), r with the speech on the second half")
    with VideoSource(clip, prefetch=False) as v:
        track = track_video(v)
        fps, n = v.fps, v.frame_count
    fm = measure(track)
    raw = prop(fm, ["mouth_open"], (), S()).values["mouth_open"]
    half = n // 2
    frames = np.linspace(5, half - 5, 12).round().astype(int)
    frames = frames[np.isfinite(raw[frames])]
    ann = Annotation("grid", DEFAULT_CHANNELS, {"mouth_open": Track(
        frames / fps, raw[frames], frame_rate=fps)}, fps)
    feats = features(fm)
    cal = calibrate(feats, fps, ann, ["mouth_open"])
    v_cal = propose_calibrated(feats, fm, cal, ["mouth_open"])[0].values["mouth_open"]
    db = speech_db(clip, fps, n)
    for label, series in (("uncalibrated", raw), ("calibrated", v_cal)):
        best = -1.0
        for lag in range(-6, 7):
            a_ = series[half + max(lag, 0):n + min(lag, 0)]
            e_ = db[half - min(lag, 0):n - max(lag, 0)]
            ok = np.isfinite(a_)
            best = max(best, float(np.corrcoef(a_[ok], e_[ok])[0, 1]))
        print(f"   {label:12s} mouth open: best r with the speech (+-200 ms) = {best:.2f}")


def study_speed(folder: Path):
    import shutil
    import tempfile

    from exertion.assist.pipeline import job_for, track_jobs
    from exertion.io.session_file import load_session
    from exertion.io.study_file import load_study

    print(f"6. a whole study ({folder}): landmarks of every session's video")
    if not (folder / "study.toml").exists():
        print(f"   no study there: python -m exertion.samples.study {folder} --participants 2 "
              "--video (about 8 minutes here)")
        return
    import distributed

    study = load_study(folder)
    res = {}
    for label, workers in (("here", 0), ("Dask 1 worker", 1), ("Dask 2 workers", 2)):
        with tempfile.TemporaryDirectory() as d:
            copy = Path(d) / "study"
            shutil.copytree(folder, copy, ignore=shutil.ignore_patterns("assist", "annotations"))
            jobs = [job_for(load_session(copy / n)) for n in study.sessions]
            frames = sum(j.frames for j in jobs)
            load = os.getloadavg()[0]
            if workers == 0:
                t0 = time.perf_counter()
                track_jobs(jobs)
                el = time.perf_counter() - t0
            else:
                with distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                              processes=True, host="127.0.0.1",
                                              dashboard_address=None) as cluster:
                    t0 = time.perf_counter()
                    track_jobs(jobs, scheduler=cluster.scheduler_address)
                    el = time.perf_counter() - t0
        res[label] = el
        per = (f"{frames / el / workers:5.0f} per worker (one thread, one core each)" if workers
               else "one process, its model's threads on both cores")
        print(f"   {label:15s} {frames} frames in {el:6.1f} s: {frames / el:5.0f} frames/s, "
              f"{per} (load before {load:.2f})")
    print(f"   speed-up of 2 workers over 1: {res['Dask 1 worker'] / res['Dask 2 workers']:.2f}x "
          f"(2 cores)")


def main():
    quick = "--quick" in sys.argv
    study = (Path(sys.argv[sys.argv.index("--study") + 1]) if "--study" in sys.argv
             else ROOT / "out" / "bench-study")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    samples(quick)
    grid()
    speed()
    calibration()
    grid_calibrated()
    if not quick:
        study_speed(study)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
