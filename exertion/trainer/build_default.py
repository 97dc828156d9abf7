"""Rebuild the model bundled with exertion from the bundled sample sessions:

    python -m exertion.trainer.build_default [--report DIR]

It exports both samples at 10 Hz, trains with the defaults of `exertion
train` (through the library, as the command does; the search and the fit
on 600 rows evenly, the face's dynamics on all), and writes
exertion/trainer/default_model (manifest + arrays; the report goes to DIR
if asked). The provenance says the data are generated, because the sample
sessions say so.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

from exertion.io.atomic import atomic_write_text
from exertion.io.jsonsafe import dumps
from exertion.io.tables import write_table
from exertion.trainer.build import build_model
from exertion.trainer.export import export_tables, plan_export
from exertion.trainer.expression import DEFAULT_INPUTS
from exertion.trainer.predict import default_model_path

RATE = "10"         # rows every 0.1 s: the face's dynamics are fitted on all of them
ROWS = 600          # ... while the C/gamma search and the fit use this many (evenly)
TABLES = (f"sample_sessions/cardio and sample_sessions/strength, exported at {RATE} Hz",)
JOBS = 2


def build(report_dir: Path | None = None) -> Path:
    samples = Path(__file__).resolve().parents[2] / "sample_sessions"
    target = default_model_path()
    with tempfile.TemporaryDirectory() as tmp:
        table_path = Path(tmp) / "samples.parquet"
        model = Path(tmp) / "model"
        table, _ = export_tables(plan_export([samples / "cardio", samples / "strength"]), RATE)
        write_table(table, table_path)
        build_model([table_path], model, list(DEFAULT_INPUTS), jobs=JOBS, max_rows=ROWS)
        target.mkdir(parents=True, exist_ok=True)
        manifest = json.loads((model / "manifest.json").read_text())
        manifest["provenance"]["tables"] = list(TABLES)       # not the temporary file
        atomic_write_text(target / "manifest.json", dumps(manifest, indent=2) + "\n")
        shutil.copy2(model / "arrays.npz", target / "arrays.npz")
        if report_dir is not None:
            shutil.copytree(model, report_dir, dirs_exist_ok=True)
    return target


if __name__ == "__main__":
    args = sys.argv[1:]
    rep = Path(args[args.index("--report") + 1]) if "--report" in args else None
    print(build(rep))
