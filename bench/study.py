"""A study's size against export and training time (issue 16): studies of 1,
10 and 40 generated participants (``exertion.samples.study``), exported
to one table and trained on.

Export should grow linearly with participants (its time per participant
printed: the baseline is the 1-participant study of the same run);
training thins the rows (2000 by default), so its search time should stay
about flat.

    python bench/study.py [--sizes 1,10,40]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from exertion.io.tables import write_table  # noqa: E402
from exertion.samples.study import generate_study  # noqa: E402
from exertion.trainer.build import build_model  # noqa: E402
from exertion.trainer.export import export_tables, plan_export  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="1,10,40")
    a = ap.parse_args()
    sizes = [int(x) for x in a.sizes.split(",")]
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    base = None
    with tempfile.TemporaryDirectory() as d:
        for n in sizes:
            t0 = time.perf_counter()
            study = generate_study(Path(d) / f"s{n}", n)
            gen = time.perf_counter() - t0
            folders = sorted(str(p) for p in study.iterdir() if p.is_dir())
            t0 = time.perf_counter()
            plan = plan_export(folders, "keyer")
            table, _ = export_tables(plan, rate=1)
            out = Path(d) / f"t{n}.parquet"
            write_table(table, out)
            export = time.perf_counter() - t0
            per = export / n
            base = base or per
            t0 = time.perf_counter()
            built = build_model([str(out)], Path(d) / f"m{n}", ["work_j", "power_w", "rcn", "epoc"],
                                ["mouth_open"])
            train = time.perf_counter() - t0
            search = sum(built.result.search["seconds"].values())
            print(f"{n:3d} participants: generated in {gen:5.1f} s; export {export:6.2f} s "
                  f"({per * 1000:6.0f} ms per participant, {per / base:4.2f}x the "
                  f"1-participant rate; {len(table.columns['session'])} "
                  f"rows); train mouth_open {train:5.1f} s, of it the C/gamma search "
                  f"{search:5.1f} s ({len(built.result.rows['key'])} rows used)")


if __name__ == "__main__":
    main()
