"""Training-table export speed: a 45 min session at 60 fps (162,000 rows).

Built from a synthetic session in memory (participant, exercises, a
heart-rate log every 2 s, four keyed channels of 10,000 keys each), then
written as Parquet and CSV. Baseline in the same run: the same rows built
one by one in Python (timed on 5,000 rows, scaled).

Goal (issue 7): <= 2 s.

    python bench/export.py
"""

import tempfile
import time
from pathlib import Path

import numpy as np

from exertion import Annotation
from exertion.editor import Editor
from exertion.io.hr.log import HeartRateLog, Series
from exertion.io.tables import write_table
from exertion.session import Exercise, Participant, Session, Sync
from exertion.trainer.tables import build_table


def main():
    rng = np.random.default_rng(0)
    fps, minutes = 60.0, 45
    dur = minutes * 60
    s = Session(Path("bench-session"), Participant("B1", "male", 30, 180, 78, 5),
                exercises=[Exercise(i * 300, i * 300 + 240, f"set {i}", "strength", 10,
                                    "both_hands", 12) for i in range(9)],
                sync=Sync(2.0, "auto", 1.0))
    t_log = np.arange(0, dur, 2.0)
    log = HeartRateLog("bench", "sdf", None, Series(t_log, 90 + 40 * rng.random(len(t_log)),
                                                    "bpm"))
    a = Annotation("bench", frame_rate=fps)
    e = Editor(a)
    for ch in ("mouth_stretch", "mouth_open", "eye_squint", "brows"):
        kt = np.sort(rng.choice(int(dur * fps), 10_000, replace=False)) / fps
        e.write_run(ch, kt, rng.random(10_000))
    t0 = time.perf_counter()
    table = build_table(s, a, log, fps, int(dur * fps), rate="video")
    built = time.perf_counter() - t0
    tmp = Path(tempfile.mkdtemp(prefix="exertion-export-"))
    t0 = time.perf_counter()
    write_table(table, tmp / "t.parquet")
    parquet = time.perf_counter() - t0
    t0 = time.perf_counter()
    write_table(table, tmp / "t.csv")
    csv = time.perf_counter() - t0

    # baseline: row by row
    n = 5000
    t0 = time.perf_counter()
    rows = []
    for i in range(n):
        tt = table.columns["video_time_s"][i]
        hr = float(np.interp(tt - 2.0, log.hr.times, log.hr.values))
        row = {"t": tt, "hr": hr}
        for ch in ("mouth_stretch", "mouth_open", "eye_squint", "brows"):
            row[ch] = a.tracks[ch].value_at(tt)
        rows.append(row)
    per_row = (time.perf_counter() - t0) / n
    naive = per_row * table.rows
    total = built + parquet
    print(f"{table.rows:,} rows x {len(table.columns)} columns: built in {built:.2f} s, "
          f"Parquet written in {parquet:.2f} s, CSV in {csv:.2f} s")
    print(f"row-by-row baseline (5,000 rows timed): {naive:.1f} s for all rows "
          f"({naive / built:.0f}x the vectorised build)")
    print(f"goal <= 2 s (build + Parquet): {'met' if total <= 2 else 'MISSED'} ({total:.2f} s)")


if __name__ == "__main__":
    main()
