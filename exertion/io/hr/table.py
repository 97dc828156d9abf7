"""Suunto-style table exports (what Suunto Monitor / Training Manager show):
one row per sample, French or English headers, ``;``/tab/``,`` separators,
comma decimals, cp1252 or UTF-16 with BOM. Nothing is assumed: encoding,
separator and decimal mark are detected, columns found by their names."""

from __future__ import annotations

import csv
import io
import re
import unicodedata
from datetime import datetime
from pathlib import Path

import numpy as np

from exertion.io.hr.assemble import finish
from exertion.io.hr.log import HRLogError

# field: (header patterns, unit)
FIELDS = {
    "log_time": (r"^(log ?time|temps( du journal| ecoule)?|elapsed( time)?|duree|duration|"
                 r"tps|chrono)", "s"),
    "clock": (r"^(heure|time of day|calendar|date|horodatage|time)$", ""),
    "hr": (r"^(fc|hr|heart ?rate|frequence cardiaque|pulse|puls)\b", "bpm"),
    "epoc": (r"^(delta ?o2|epoc)", "ml/kg"),
    "ventilation": (r"^(ventilation|ve)\b", "l/min"),
    "respiration": (r"^(frequence respiratoire|resp(iration)?( rate)?|breathing( rate)?|fr)\b",
                    "1/min"),
    "vo2": (r"^(con ?o2|vo2|oxygen consumption|consommation o2)", "ml/kg/min"),
    "energy": (r"^(con ?e|energy|energie|kcal)\b", "kcal"),
}


def _plain(s: str) -> str:
    s = unicodedata.normalize("NFKD", s).encode("ascii", "ignore").decode()
    return re.sub(r"\s*\(.*?\)\s*", "", s).strip().lower()


def decode_text(raw: bytes, path) -> tuple[str, str]:
    """Text in whatever encoding a tool wrote it: UTF-16 or UTF-8 by their
    BOM, else UTF-8, else cp1252. Bytes that do not decode (the odd last byte
    of UTF-16 is dropped, bad UTF-8 after a BOM is read as cp1252, what
    still does not decode becomes U+FFFD), never an exception."""
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        even = raw[:len(raw) - len(raw) % 2]       # a torn last byte is no character
        return even.decode("utf-16", errors="replace"), "utf-16"
    if raw.startswith(b"\xef\xbb\xbf"):
        try:
            return raw[3:].decode("utf-8"), "utf-8-sig"
        except UnicodeDecodeError:                # the BOM lied: a Windows code page
            return raw[3:].decode("cp1252", errors="replace"), "cp1252 (after a UTF-8 BOM)"
    try:
        return raw.decode("utf-8"), "utf-8"
    except UnicodeDecodeError:
        return raw.decode("cp1252", errors="replace"), "cp1252"


def read_log_text(path: Path) -> tuple[str, str]:
    """A text log's content and the encoding found (``decode_text``)."""
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise HRLogError(f"{path}: cannot read ({e.strerror or e})") from None
    return decode_text(raw, path)


def looks_like_table(text: str) -> bool:
    first = text.lstrip("\ufeff").splitlines()[0] if text.strip() else ""
    cells = [_plain(c) for c in re.split(r"[;\t,]", first)]
    return any(re.match(FIELDS["hr"][0], c) for c in cells) and len(cells) >= 2


def _seconds(value: str, where: str) -> float:
    v = value.strip().replace(",", ".")
    parts = v.split(":")
    try:
        if len(parts) == 1:
            return float(v)
        secs = 0.0
        for p in parts:
            secs = secs * 60 + float(p)
        return secs
    except ValueError:
        raise HRLogError(f"{where}: expected a time like 00:00:15,0, got {value!r}") from None


def read_table(path: str | Path):
    path = Path(path)
    text, encoding = read_log_text(path)
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if len(lines) < 2:
        raise HRLogError(f"{path}: a table needs a header line and at least one row")
    try:
        dialect = csv.Sniffer().sniff(lines[0] + "\n" + lines[1], delimiters=";\t,")
        sep = dialect.delimiter
    except csv.Error:
        sep = ";" if lines[0].count(";") else ("\t" if "\t" in lines[0] else ",")
    try:
        rows = list(csv.reader(io.StringIO("\n".join(lines)), delimiter=sep))
    except csv.Error as e:
        raise HRLogError(f"{path}: not a readable table ({e})") from None
    header = [_plain(h) for h in rows[0]]
    cols: dict[str, int] = {}
    for field, (pattern, _) in FIELDS.items():
        for i, h in enumerate(header):
            if i not in cols.values() and re.match(pattern, h):
                cols[field] = i
                break
    if "hr" not in cols:
        raise HRLogError(f"{path}: line 1: no heart-rate column (headers: {', '.join(rows[0])})")
    decimal_comma = sep != ","
    warnings: list[str] = []
    t, values = [], {f: [] for f in cols if f not in ("log_time", "clock")}
    start = None
    for n, row in enumerate(rows[1:], start=2):
        where = f"{path}: line {n}"
        if len(row) < len(header):
            if n == len(rows):       # a last line cut off while it was written
                warnings.append(f"line {n} is incomplete (cut off?): skipped")
                break
            raise HRLogError(f"{where}: {len(row)} columns, the header has {len(header)}")
        if "log_time" in cols:
            t.append(_seconds(row[cols["log_time"]], where))
        else:
            t.append(float(n - 2))
        if start is None and "clock" in cols:
            for fmt in ("%d-%m-%y %H:%M", "%d.%m.%Y %H:%M:%S", "%d/%m/%Y %H:%M:%S",
                        "%Y-%m-%d %H:%M:%S", "%d-%m-%Y %H:%M"):
                try:
                    start = datetime.strptime(row[cols["clock"]].strip(), fmt)
                    break
                except ValueError:
                    continue
        for f in values:
            cell = row[cols[f]].strip()
            if decimal_comma:
                cell = cell.replace(",", ".")
            try:
                values[f].append(float(cell) if cell else np.nan)
            except ValueError:
                raise HRLogError(f"{where}: column {rows[0][cols[f]]!r}: expected a number, "
                                 f"got {row[cols[f]]!r}") from None
    if "log_time" not in cols:
        warnings.append("no log-time column: rows taken as 1 s apart")
    hr = np.asarray(values.pop("hr"))
    ok = np.isfinite(hr) & (hr > 0)
    if (~ok).any():
        warnings.append(f"{int((~ok).sum())} rows without a heart rate skipped")
    t = np.asarray(t)[ok]
    extra = {f: (np.asarray(v)[ok], FIELDS[f][1]) for f, v in values.items()}
    log = finish(path, "table", start, t, hr[ok], extra, warnings)
    log.header = {"encoding": encoding, "separator": {";": ";", "\t": "tab", ",": ","}[sep],
                  "decimal": "," if decimal_comma else "."}
    return log
