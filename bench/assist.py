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

Goal (issue 15): speed >= 1x real time for 720p30 on one core.

    python bench/assist.py [--quick]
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


def grid():
    print("2. a real talking face (GRID bbaf2n): mouth aperture against the speech envelope")
    from exertion.io.audio import read_audio

    clip = ROOT.parent / "shared" / "data" / "video" / "grid-bbaf2n.mpg"
    if not clip.exists():
        print("   ../shared/data is not here: skipped")
        return
    with VideoSource(clip, prefetch=False) as v:
        track = track_video(v)
        fps, n = v.fps, v.frame_count
    ap = measure(track).values["mouth_aperture"]
    a = read_audio(clip)
    hop, start, x = a.rate / fps, int(round(-a.start_s * a.rate)), a.samples
    env = np.array([np.sqrt(np.mean(x[max(0, start + int(i * hop)):
                                      max(1, start + int((i + 1) * hop))] ** 2) + 1e-12)
                    for i in range(n)])
    db = 20 * np.log10(env)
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


def main():
    quick = "--quick" in sys.argv
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    samples(quick)
    grid()
    speed()
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
