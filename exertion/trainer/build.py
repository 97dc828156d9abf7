"""From training tables to a model folder: train, say where the model came
from (provenance) and how well it did (evaluation), save it and its report.

Whether a model learnt from generated data comes from the sessions' own
metadata (``generated = true`` in their session.toml, carried in the
tables' metadata), never from their names.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from exertion._version import __version__
from exertion.io.tables import read_tables
from exertion.trainer.modelfile import save_model
from exertion.trainer.report import write_report
from exertion.trainer.training import check_tables, metabolic_section, train


@dataclass
class BuiltModel:
    result: object            # the TrainResult
    provenance: dict
    folder: Path
    report: Path


def _table_id(path) -> str:
    """A table by its file name and content hash, not its folder: a model
    (and its ONNX file) is shared, and a path of the training machine, often
    a temporary one, says nothing to whoever receives it."""
    import hashlib

    path = Path(path)
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return f"{path.name} (sha256 {digest.hexdigest()[:16]})"


def provenance(df, parts: list[dict], res, tables) -> dict:
    """Where a model came from: tables, rows, participants, sessions, whether
    every session was generated (all parts say so; unknown counts as real)."""
    sessions = sorted(df["session"].astype(str).unique())
    generated = bool(parts) and all(p.get("generated") is True for p in parts)
    return {"tables": [_table_id(t) for t in tables], "rows": int(len(df)),
            "rows_used": int(len(res.rows["key"])),
            "participants": sorted(df["participant"].astype(str).unique()),
            "sessions": sessions, "generated_data": generated,
            "row_step_s": res.row_step_s, "trained_with": f"exertion {__version__}",
            "search": res.search}


def evaluation(res) -> dict:
    """How well the model did: the CV RMSE of every model under every scheme
    (0-100) and the heart-rate check of the metabolic part."""
    return {"selection": res.selection,
            "cv_rmse_0_100": {ch: {m: {s: round(v, 2) for s, v in by.items()}
                                   for m, by in res.cv[ch].items()}
                              for ch in res.channels},
            "heart_rate": [{k: h[k] for k in ("session", "default_r", "default_rmse_bpm",
                                              "refit_r", "refit_rmse_bpm")}
                           for h in res.heart_rate]}


def channels_to_train(df, inputs, channels=None) -> int:
    """How many channel models a training will fit (checks the tables first)."""
    return len(check_tables(df, inputs, channels)[2])


def build_model(tables, output, inputs, channels=None, jobs: int = 1, max_rows: int = 2000,
                metabolic: str = "published", progress=None, on_start=None,
                scheduler: str | None = None) -> BuiltModel:
    """Train on the tables and write the model folder with its report.

    ``on_start(n)`` is called with the number of models before training;
    ``progress(what)`` after each."""
    df, parts = read_tables(tables)
    n = channels_to_train(df, inputs, channels)
    if on_start:
        on_start(n)
    res = train(df, inputs, channels, jobs, progress, max_rows, scheduler=scheduler)
    prov = provenance(df, parts, res, tables)
    save_model(output, res.fits, res.inputs, prov, metabolic_section(res, metabolic),
               ranges=res.ranges, evaluation=evaluation(res),
               dynamics=res.dynamics.to_manifest() if res.dynamics else None)
    report = write_report(res, Path(output), prov)
    return BuiltModel(res, prov, Path(output), report)
