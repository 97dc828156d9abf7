"""Video access speed on a long-GOP file: time to a frame for random seeks
and for stepping back 1 and 10 frames, against naive OpenCV seeking
(CAP_PROP_POS_FRAMES) in the same run.

The file: 720p30 H.264, GOP 250 (as action cameras write), 2 minutes,
generated here with frames that carry their index, so every answer is also
checked for being the exact frame.

Goals (issue 3): p95 <= 16 ms for stepping; random seeks >= 5x faster than
naive OpenCV (with the all-intra proxy; without it both decode from the
keyframe and the figure shows that).

    python bench/video_seek.py [--seconds 120]
"""

import argparse
import random
import tempfile
import time
from pathlib import Path

import numpy as np

from exertion.io.video import VideoSource, make_proxy
from exertion.samples.testvideo import read_index, write_index_video


def stats(times):
    a = np.asarray(times) * 1000
    return np.percentile(a, 50), np.percentile(a, 95)


def fmt(name, t, base=None):
    p50, p95 = stats(t)
    line = f"  {name:38s} p50 {p50:7.1f} ms   p95 {p95:7.1f} ms"
    if base is not None:
        b50, b95 = stats(base)
        line += f"   naive/ours: p50 {b50 / p50:5.1f}x  p95 {b95 / p95:5.1f}x"
    return line


def naive_frame(cap, i):
    import cv2

    cap.set(cv2.CAP_PROP_POS_FRAMES, i)
    ok, img = cap.read()
    return img if ok else None


DROPS = {}


def report_reverse(reverse):
    print("playing backwards (a 60 Hz display; a frame not decoded by its tick is dropped):")
    for speed, (shown, dropped, waits) in reverse.items():
        p50, p95 = stats(waits)
        print(f"  -{speed}x: {shown} frames shown, {dropped} dropped "
              f"({100 * dropped / max(shown, 1):.0f} %), time to the frame p50 {p50:.1f} / "
              f"p95 {p95:.1f} ms, longest {max(waits) * 1000:.0f} ms; goal no drops: "
              f"{'met' if dropped == 0 else 'MISSED'}" +
              (f" (frames {', '.join(map(str, DROPS[speed][:6]))})" if DROPS.get(speed) else ""))


def main():
    import cv2

    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=int, default=120)
    ap.add_argument("--reverse-only", action="store_true", help="only the backwards playback")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="exertion-seek-"))
    n = args.seconds * 30
    t0 = time.perf_counter()
    video = write_index_video(tmp / "gop250.mp4", n, 1280, 720, fps=30, gop=250, bframes=2)
    print(f"made {video.name}: {n} frames 1280x720, GOP 250, in {time.perf_counter() - t0:.1f} s")

    # which decoder: sequential throughput of PyAV and OpenCV
    src = VideoSource(video, prefetch=False)
    t0 = time.perf_counter()
    for i in range(300):
        src.frame(i)
    pyav = 300 / (time.perf_counter() - t0)
    src.close()
    cap = cv2.VideoCapture(str(video))
    t0 = time.perf_counter()
    for i in range(300):
        cap.read()
    ocv = 300 / (time.perf_counter() - t0)
    print(f"sequential decode to RGB: PyAV {pyav:.0f} fps, OpenCV {ocv:.0f} fps "
          "(PyAV chosen: exact timestamps and keyframe flags)")

    rng = random.Random(7)
    seeks = [rng.randrange(n) for _ in range(40)]
    cap = cv2.VideoCapture(str(video))
    naive_seek, wrong_naive = [], 0
    for i in seeks:
        t = time.perf_counter()
        img = naive_frame(cap, i)
        naive_seek.append(time.perf_counter() - t)
        wrong_naive += img is None or read_index(img[..., ::-1]) != i

    def run_seeks(source):
        out, wrong = [], 0
        for i in seeks:
            t = time.perf_counter()
            img = source.frame(i)
            out.append(time.perf_counter() - t)
            wrong += read_index(img) != i
        return out, wrong

    def run_steps(source, start, step, count, gap_s):
        """A user holding the key: one step every gap_s, prefetch hinted."""
        out, wrong = [], 0
        i = start
        source.frame(i)
        source.hint(i, -1)
        time.sleep(0.5)
        for _ in range(count):
            i -= step
            t = time.perf_counter()
            img = source.frame(i)
            out.append(time.perf_counter() - t)
            wrong += read_index(img) != i
            source.hint(i, -1)
            time.sleep(max(gap_s - out[-1], 0))
        return out, wrong

    def naive_steps(start, step, count):
        cap = cv2.VideoCapture(str(video))
        out = []
        i = start
        naive_frame(cap, i)
        for _ in range(count):
            i -= step
            t = time.perf_counter()
            naive_frame(cap, i)
            out.append(time.perf_counter() - t)
        return out

    def reverse_play(source, speed, seconds=6.0, start=None):
        """Playing backwards at ``speed``: a 60 Hz display asks for the frame
        at each tick, as the annotator's frame worker does (and hints the
        prefetcher backwards). A frame not decoded by its tick is dropped:
        counted, and the time it took."""
        i0 = start if start is not None else n - 1
        source.frame(i0)
        source.hint(i0, -1)
        time.sleep(0.3)
        t0 = time.perf_counter()
        shown, dropped, waits, last = 0, 0, [], None
        drops = DROPS.setdefault(speed, [])
        tick = 0
        while True:
            tick += 1
            due = t0 + tick / 60
            time.sleep(max(due - time.perf_counter(), 0))
            i = int(i0 - (time.perf_counter() - t0) * 30 * speed)
            if i < 0 or time.perf_counter() - t0 > seconds:
                break
            if i == last:
                continue
            ready = source.cached(i)
            t = time.perf_counter()
            source.frame(i)
            waits.append(time.perf_counter() - t)
            source.hint(i, -1)
            shown += 1
            dropped += not ready
            if not ready:
                drops.append(i)
            last = i
        return shown, dropped, waits

    reverse = {}
    for speed in (1, 2, 4):
        with VideoSource(video) as rsrc:
            reverse[speed] = reverse_play(rsrc, speed, start=n - 1 - 60 * speed)
    if args.reverse_only:
        report_reverse(reverse)
        return
    src = VideoSource(video)
    ours_seek, wrong = run_seeks(src)
    start = n // 2 + 17
    back1, w1 = run_steps(src, start, 1, 300, 1 / 20)
    back10, w10 = run_steps(src, start - 2000 if start > 2100 else n - 1, 10, 60, 1 / 8)
    src.close()
    nb1 = naive_steps(start, 1, 30)
    nb10 = naive_steps(start, 10, 30)

    t0 = time.perf_counter()
    proxy = make_proxy(video, tmp / "gop250.intra.mp4", height=720)
    made = time.perf_counter() - t0
    psrc = VideoSource(video, proxy=proxy)
    proxy_seek, pwrong = run_seeks(psrc)
    psrc.close()

    print(f"random seeks ({len(seeks)}), time to the exact frame:")
    print(fmt("naive OpenCV CAP_PROP_POS_FRAMES", naive_seek) +
          (f"   ({wrong_naive} wrong frames)" if wrong_naive else ""))
    print(fmt("VideoSource, keyframe index + cache", ours_seek, naive_seek))
    print(fmt("VideoSource + all-intra proxy", proxy_seek, naive_seek) +
          f"   (proxy made in {made:.1f} s, {proxy.stat().st_size / 1e6:.0f} MB)")
    print("stepping back (a held key: 1 frame at 20 Hz, 10 frames at 8 Hz):")
    print(fmt("naive OpenCV, back 1", nb1))
    print(fmt("VideoSource, back 1", back1, nb1))
    print(fmt("naive OpenCV, back 10", nb10))
    print(fmt("VideoSource, back 10", back10, nb10))
    report_reverse(reverse)
    p95_step = max(stats(back1)[1], stats(back10)[1])
    ratio = stats(naive_seek)[0] / stats(proxy_seek)[0]
    print(f"goal p95 <= 16 ms for stepping: {'met' if p95_step <= 16 else 'MISSED'} "
          f"({p95_step:.1f} ms); random seeks >= 5x faster than naive: "
          f"{'met' if ratio >= 5 else 'MISSED'} ({ratio:.1f}x with the proxy)")
    print(f"exact frames: {len(seeks) * 2 + len(back1) + len(back10) - wrong - pwrong - w1 - w10} "
          f"of {len(seeks) * 2 + len(back1) + len(back10)}")


if __name__ == "__main__":
    main()
