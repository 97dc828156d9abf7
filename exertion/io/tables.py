"""Writing training tables: CSV with a JSON sidecar of units and
definitions, Parquet with the same metadata embedded, ARFF for Weka."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from exertion.errors import InputError
from exertion.io.atomic import atomic_write_bytes, atomic_write_text
from exertion.io.jsonsafe import dumps
from exertion.session import EXERCISE_KINDS, LOAD_PLACES, SEXES

FORMATS = ("csv", "parquet", "arff")


def format_for(path: Path, fmt: str | None) -> str:
    if fmt:
        return fmt
    ext = path.suffix.lower().lstrip(".")
    if ext in FORMATS:
        return ext
    raise InputError(f"{path}: say --format csv, parquet or arff (or use that file ending)")


def write_table(table, path: str | Path, fmt: str | None = None) -> list[Path]:
    import pandas as pd

    path = Path(path)
    fmt = format_for(path, fmt)
    df = pd.DataFrame(table.columns)
    meta = dumps(table.meta, indent=2)
    if fmt == "csv":
        buf = io.StringIO()
        df.to_csv(buf, index=False, float_format="%.9g")
        atomic_write_text(path, buf.getvalue())
        side = path.with_suffix(path.suffix + ".json")
        atomic_write_text(side, meta + "\n")
        return [path, side]
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        tbl = pa.Table.from_pandas(df, preserve_index=False)
        tbl = tbl.replace_schema_metadata({**(tbl.schema.metadata or {}),
                                           b"exertion": meta.encode()})
        sink = pa.BufferOutputStream()
        pq.write_table(tbl, sink)
        atomic_write_bytes(path, sink.getvalue().to_pybytes())
        return [path]
    if fmt == "arff":
        atomic_write_text(path, arff_text(table.columns, meta))
        return [path]
    raise InputError(f"unknown format {fmt!r} (csv, parquet or arff)")


# Text columns whose values come from a fixed set: every export declares the
# whole set, so two files (a training and a test table) share one header, as
# Weka requires of a train/test pair.
FIXED_LABELS = {"sex": SEXES, "exercise_kind": EXERCISE_KINDS + ("rest",),
                "load_where": LOAD_PLACES}


def _arff_quote(value: str) -> str:
    """One ARFF label, always double-quoted: scipy.io.arff guesses its quoting
    from the first data row, so a value is quoted whether or not it needs it.
    Readers disagree on escapes (Weka undoes a backslash, scipy keeps it), so
    a label holds none: a backslash becomes '/', a double quote "'"."""
    text = " ".join(str(value).replace("\\", "/").replace('"', "'").split())
    return f'"{text}"'


def arff_text(columns: dict, description: str) -> str:
    """An ARFF table Weka and scipy.io.arff both read: text columns nominal
    (scipy reads no string attribute), every label quoted, an empty text
    value (no exercise, no load) missing ('?'), non-finite numbers missing."""
    lines = ["% exertion training table"] + [f"% {ln}" for ln in description.splitlines()]
    lines += ["@RELATION exertion", ""]
    cells = []
    for name, col in columns.items():
        if col.dtype == object:
            texts = [str(v) for v in col]
            labels = list(FIXED_LABELS.get(name, ()))
            labels += sorted({v for v in texts if v and v not in labels})
            if not labels:                 # nothing but empty values: still a valid nominal
                labels = ["none"]
            lines.append(f"@ATTRIBUTE {name} "
                         f"{{{','.join(_arff_quote(v) for v in labels)}}}")
            cells.append([_arff_quote(v) if v else "?" for v in texts])
        else:
            lines.append(f"@ATTRIBUTE {name} NUMERIC")
            v = np.asarray(col, float)
            cells.append([f"{x:.9g}" if np.isfinite(x) else "?" for x in v])
    lines += ["", "@DATA"]
    lines += [",".join(row) for row in zip(*cells)]
    return "\n".join(lines) + "\n"


def _table_meta(path: Path) -> dict:
    """The metadata written beside or inside a table ({} when it has none)."""
    try:
        if path.suffix.lower() == ".parquet":
            import pyarrow.parquet as pq

            raw = (pq.read_schema(path).metadata or {}).get(b"exertion")
            return json.loads(raw) if raw else {}
        side = path.with_suffix(path.suffix + ".json")
        return json.loads(side.read_text(encoding="utf-8")) if side.is_file() else {}
    except (OSError, ValueError):
        return {}


def check_finite(frame, path: Path, csv: bool = False) -> None:
    """No infinite number in a table's numeric columns (an empty cell, NaN,
    marks a missing value and is fine): the first is named by column and row."""
    numeric = frame.select_dtypes(include="number")
    if numeric.empty:
        return
    bad = np.isinf(numeric.to_numpy(dtype=float))
    if not bad.any():
        return
    r, c = map(int, np.argwhere(bad)[0])
    col, value = numeric.columns[c], numeric.iat[r, c]
    line = f" (line {r + 2})" if csv else ""
    raise InputError(f"{path}: column {col}, row {r + 1}{line}: {value} is not a finite number "
                     f"({int(bad.sum())} such cell{'s' if bad.sum() != 1 else ''}); a training "
                     "table holds finite numbers, with an empty cell where a value is missing")


def read_tables(paths) -> tuple["object", list[dict]]:
    """Training tables (CSV or Parquet) as one DataFrame, with the metadata of
    every part they were exported from (session, annotator, generated, ...)."""
    import pandas as pd
    import pyarrow as pa

    frames, parts = [], []
    for p in map(Path, paths):
        kind = p.suffix.lower()
        if kind not in (".parquet", ".csv"):
            raise InputError(f"{p}: use a .parquet or .csv training table")
        try:
            frame = pd.read_parquet(p) if kind == ".parquet" else pd.read_csv(p)
        except (OSError, ValueError, pa.ArrowException) as e:
            first = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise InputError(f"{p}: not a readable training table ({first})") from None
        check_finite(frame, p, csv=kind == ".csv")
        frames.append(frame)
        meta = _table_meta(p)
        parts += [m for m in meta.get("parts", []) if isinstance(m, dict)] \
            if isinstance(meta, dict) else []
    return pd.concat(frames, ignore_index=True), parts
