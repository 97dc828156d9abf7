"""Biomechanics speed: 10 min of motion at 120 Hz with 31 joints (the CMU
jump take, ../shared/data/motion/, repeated to 72,000 frames): forward
kinematics, segment energies and work per second. Baseline in the same run:
forward kinematics frame by frame in Python (timed on 500 frames, scaled).

Goal (issue 8): <= 1 s.

    python bench/biomech.py
"""

import time
from pathlib import Path

import numpy as np

from exertion.io.bvh import read_bvh
from exertion.trainer.biomech import energies, work
from exertion.trainer.kinematics import _rot

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "motion" / "cmu-01_01-jumps.bvh"


def fk_loop(m, frames):
    out = []
    for f in frames:
        pos, rot = [], []
        for j in m.joints:
            R = np.eye(3)
            t = np.zeros(3)
            for k, ch in enumerate(j.channels):
                v = f[j.first_channel + k]
                if ch.lower().endswith("rotation"):
                    R = R @ _rot(ch[0].lower(), np.array(v))
                else:
                    t["xyz".index(ch[0].lower())] = v
            if j.parent < 0:
                pos.append(j.offset + t)
                rot.append(R)
            else:
                pos.append(pos[j.parent] + rot[j.parent] @ j.offset)
                rot.append(rot[j.parent] @ R)
        out.append(pos)
    return out


def main():
    if not DATA.exists():
        print(f"{DATA} not found: nothing measured")
        return
    m = read_bvh(DATA)
    energies(m, 1.78, 75, "male")  # warm up: imports (scipy.signal) are not the figure
    reps = int(np.ceil(72_000 / len(m.frames)))
    m.frames = np.tile(m.frames, (reps, 1))[:72_000]
    t0 = time.perf_counter()
    e = energies(m, 1.78, 75, "male", {"left": 5, "right": 5})
    t1 = time.perf_counter()
    _, w, p, _ = work(e)
    t2 = time.perf_counter()
    n = 500
    t3 = time.perf_counter()
    fk_loop(m, m.frames[:n])
    loop = (time.perf_counter() - t3) / n * len(m.frames)
    total = t2 - t0
    print(f"{len(m.frames):,} frames x {len(m.joints)} joints ({len(m.frames) / 120 / 60:.0f} min "
          f"at 120 Hz): energies {t1 - t0:.2f} s, work per second {t2 - t1:.3f} s, total "
          f"{total:.2f} s")
    print(f"frame-by-frame Python forward kinematics alone: {loop:.1f} s "
          f"({loop / total:.0f}x our whole pipeline)")
    print(f"goal <= 1 s: {'met' if total <= 1 else 'MISSED'}")


if __name__ == "__main__":
    main()
