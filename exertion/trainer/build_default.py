"""Rebuild the model bundled with exertion from the bundled sample sessions:

    python -m exertion.trainer.build_default [--report DIR]

It exports both samples at 2 Hz, trains with the defaults of `exertion
train`, and writes exertion/trainer/default_model (manifest + arrays; the
report goes to DIR if asked). The provenance says the data are generated.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

RATE = "2"


def build(report_dir: Path | None = None) -> Path:
    from exertion.cli import main
    from exertion.trainer.predict import default_model_path

    samples = Path(__file__).resolve().parents[2] / "sample_sessions"
    target = default_model_path()
    with tempfile.TemporaryDirectory() as tmp:
        table = Path(tmp) / "samples.parquet"
        model = Path(tmp) / "model"
        for args in (["export", str(samples / "cardio"), str(samples / "strength"),
                      "--rate", RATE, "-o", str(table)],
                     ["train", str(table), "-o", str(model), "--jobs", "2"]):
            try:
                main(args)
            except SystemExit as e:
                if e.code:
                    raise
        target.mkdir(parents=True, exist_ok=True)
        for name in ("manifest.json", "arrays.npz"):
            shutil.copy2(model / name, target / name)
        if report_dir is not None:
            shutil.copytree(model, report_dir, dirs_exist_ok=True)
    return target


if __name__ == "__main__":
    args = sys.argv[1:]
    rep = Path(args[args.index("--report") + 1]) if "--report" in args else None
    print(build(rep))
