"""Live synthesis speed (issue 17): per 60 Hz frame, 1000 characters' faces
(Crowd.step) plus their VMC bundles and Live Link packets encoded; and the
frame pacing of one character streamed over loopback.

Goals: synthesis + encoding per frame p95 <= 16 ms; pacing jitter (how late
each frame leaves after its deadline) p95 <= 2 ms. The baseline in the
same run: python-osc's own builder encoding the same bundles, and a sleep of
one period per frame (drift) against the clock-paced loop.

    python bench/live.py [--characters 1000] [--seconds 10]
"""

from __future__ import annotations

import argparse
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from exertion.arkit import shape_array  # noqa: E402
from exertion.io.live import VmcEncoder, livelink_packets, shape_values, stream_names  # noqa
from exertion.pacing import Pacer  # noqa: E402
from exertion.trainer.crowd import Crowd  # noqa: E402
from exertion.trainer.predict import load_default_model  # noqa: E402


def synthesis(n: int, frames: int):
    """Per frame: (synthesis + encoding ms, sending ms) for n characters."""
    model = load_default_model()
    rng = np.random.default_rng(1)
    crowd = Crowd(model, rng.uniform(2, 9, n), rng.uniform(20, 60, n), rng.random(n) < 0.5,
                  rng.uniform(155, 195, n), rng.uniform(50, 100, n))
    names_map = stream_names("arkit")
    names = list(shape_values(names_map, {c: 0.5 for c in model.channels}))
    weights = {nm: [(c, w) for c, es in names_map.items() for s, w in es
                    if s == nm and c in model.channels]
               for nm in names}
    enc = VmcEncoder(names)
    subjects = [f"c{k:05d}" for k in range(n)]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink = ("127.0.0.1", 9)                     # discard port: nobody listens
    made, sent = [], []
    power = rng.uniform(50, 400, n)
    for f in range(frames):
        t0 = time.perf_counter()
        w = crowd.step(power * (1 + 0.3 * np.sin(f / 60)), 1 / 60)       # (n, channels)
        cols = {c: w[:, i] for i, c in enumerate(model.channels)}
        vals = np.column_stack([np.clip(sum(wt * cols[c] for c, wt in weights[nm]), 0, 1)
                                for nm in names])
        arkit = shape_array(cols)
        bundles = enc.bundles(vals)
        packets = livelink_packets(arkit, f, 60, subjects)
        t1 = time.perf_counter()
        for k in range(n):
            try:
                sock.sendto(bundles[k].tobytes(), sink)
                sock.sendto(packets[k].tobytes(), sink)
            except OSError:
                pass
        made.append(t1 - t0)
        sent.append(time.perf_counter() - t1)
    sock.close()
    return np.array(made) * 1000, np.array(sent) * 1000, vals[:50], names


def python_osc_baseline(vals, names):
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    t0 = time.perf_counter()
    for row in vals:
        b = OscBundleBuilder(IMMEDIATELY)
        for n, v in zip(names, row):
            m = OscMessageBuilder("/VMC/Ext/Blend/Val")
            m.add_arg(n)
            m.add_arg(float(v), "f")
            b.add_content(m.build())
        b.add_content(OscMessageBuilder("/VMC/Ext/Blend/Apply").build())
        b.build()
    ours0 = time.perf_counter()
    enc = VmcEncoder(names)
    for row in vals:
        enc.bundle(row.tolist())
    return (ours0 - t0) / len(vals) * 1e6, (time.perf_counter() - ours0) / len(vals) * 1e6


def pacing(seconds: float, rate: float = 60.0):
    """Lateness of each frame after its deadline: clock-paced, and a naive
    sleep(period) loop's drift from the same deadlines."""
    p = Pacer(rate)
    late = []
    for i in range(int(seconds * rate)):
        late.append(p.wait(i))
        time.sleep(0.002)                       # the frame's own work
    start = time.perf_counter()
    naive = []
    for i in range(int(seconds * rate)):
        naive.append(time.perf_counter() - (start + i / rate))
        time.sleep(1 / rate)
        time.sleep(0.002)
    return np.array(late) * 1000, np.array(naive) * 1000


def performer(seconds: float = 5.0):
    """ms per pose for a VMC performer's skeleton -> power (LivePower), against
    the offline biomechanics of the whole take at once (per frame)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from vmc_performer import pose

    from exertion.io.vmc_in import Pose, poses_to_motion
    from exertion.trainer.biomech import energies, work
    from exertion.trainer.live_power import LivePower
    from exertion.trainer.skeleton import map_skeleton

    lp = LivePower(1.75, 70, "male")
    poses, ts = [], []
    for k in range(int(seconds * 60)):
        p = Pose()
        p.bones, p.time = pose(k / 60, 1.0), k / 60
        poses.append(p)
        t0 = time.perf_counter()
        lp.push(p)
        ts.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    m = poses_to_motion(poses, 1 / 60)
    work(energies(m, 1.75, 70, "male", skeleton=map_skeleton(m)), 1.0, "between")
    offline = (time.perf_counter() - t0) / len(poses)
    return np.array(ts[20:]) * 1000, offline * 1000


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--characters", type=int, default=1000)
    ap.add_argument("--seconds", type=float, default=10.0)
    a = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    ms, send, vals, names = synthesis(a.characters, 240)
    p50, p95 = np.percentile(ms[20:], [50, 95])
    print(f"{a.characters} characters, one 60 Hz frame, synthesis + VMC + Live Link encoding: "
          f"p50 {p50:.1f} ms, p95 {p95:.1f} ms; goal p95 <= 16 ms: "
          f"{'met' if p95 <= 16 else 'MISSED'}")
    print(f"  sending their {2 * a.characters} UDP datagrams (loopback, outside the goal): "
          f"p50 {np.percentile(send[20:], 50):.1f} ms, p95 {np.percentile(send[20:], 95):.1f} ms")
    theirs, ours = python_osc_baseline(vals, names)
    print(f"one VMC bundle ({len(names)} shapes): python-osc's builder {theirs:.1f} us, "
          f"exertion's encoder {ours:.1f} us ({theirs / ours:.1f}x faster)")
    ms_pose, offline = performer()
    print(f"a VMC performer's pose -> power (live biomechanics on a 0.25 s window): p50 "
          f"{np.percentile(ms_pose, 50):.1f} ms, p95 {np.percentile(ms_pose, 95):.1f} ms per "
          f"pose, against {offline:.2f} ms per frame offline on the whole take "
          f"({np.percentile(ms_pose, 50) / offline:.0f}x: the window is recomputed each pose); "
          f"goal p95 <= 16.7 ms (a 60 Hz performer): "
          f"{'met' if np.percentile(ms_pose, 95) <= 1000 / 60 else 'MISSED'}")
    late, naive = pacing(a.seconds)
    print(f"pacing one character at 60 Hz for {a.seconds:g} s: lateness p50 "
          f"{np.percentile(late, 50):.2f} ms, p95 {np.percentile(late, 95):.2f} ms, max "
          f"{late.max():.2f} ms; goal p95 <= 2 ms: "
          f"{'met' if np.percentile(late, 95) <= 2 else 'MISSED'} | a sleep per frame drifts "
          f"to {naive[-1]:.0f} ms behind by the end")


if __name__ == "__main__":
    main()
