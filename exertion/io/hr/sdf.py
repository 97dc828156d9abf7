"""Suunto t6 / t6c SDF (Suunto Training Manager), written by hand: no
package reads it.

Three sections: ``[HEADER]`` key=value, ``[POINTS]`` CSV rows tagged
"T6LOG" (samples) or "T6LAP" (events), ``[CUSTOM1]`` R-R intervals in ms.
"""

from __future__ import annotations

import csv
import io
from datetime import datetime
from pathlib import Path

import numpy as np

from exertion.io.atomic import atomic_write_bytes
from exertion.io.hr.assemble import finish, recorded_rr, shorter_than_header
from exertion.io.hr.log import HeartRateLog, HRLogError
from exertion.io.hr.table import read_log_text

MAX_ROWS = 10_000_000
# T6LOG column -> (name, unit); 6 is heart rate.
COLUMNS = {7: ("epoc", "ml/kg"), 8: ("respiration", "1/min"), 9: ("ventilation", "l/min"),
           10: ("vo2", "ml/kg/min"), 11: ("energy", "kcal/min")}


def looks_like_sdf(head: str) -> bool:
    return head.lstrip("\ufeff").lstrip().startswith("[HEADER]") and "[POINTS]" in head


def _time(date: str, clock: str, where: str) -> datetime:
    try:
        return datetime.strptime(f"{date} {clock}", "%d.%m.%Y %H:%M.%S")
    except ValueError:
        raise HRLogError(f"{where}: expected a date dd.mm.yyyy and a time hh:mm.ss, "
                         f"got {date!r} {clock!r}") from None


def read_sdf(path: str | Path, text: str | None = None) -> HeartRateLog:
    path = Path(path)
    if text is None:
        text, _ = read_log_text(path)
    section = None
    header: dict[str, str] = {}
    rows: list[tuple[int, list[str]]] = []
    rr: list[float] = []
    for n, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line:
            continue
        if line.startswith("[") and line.endswith("]"):
            section = line[1:-1].upper()
            continue
        if section == "HEADER":
            key, sep, value = line.partition("=")
            if not sep:
                raise HRLogError(f"{path}: line {n}: expected KEY=value in [HEADER], got {line!r}")
            header[key.strip().upper()] = value.strip()
        elif section == "POINTS":
            try:
                rows.append((n, next(csv.reader(io.StringIO(line)))))
            except csv.Error as e:
                raise HRLogError(f"{path}: line {n}: not a readable [POINTS] row ({e})") \
                    from None
        elif section == "CUSTOM1":
            try:
                rr.append(float(line))
            except ValueError:
                raise HRLogError(f"{path}: line {n}: expected an R-R interval in ms, "
                                 f"got {line[:40]!r}") from None
        else:
            raise HRLogError(f"{path}: line {n}: data before any [SECTION] header")
        if len(rows) > MAX_ROWS:
            raise HRLogError(f"{path}: more than {MAX_ROWS} [POINTS] rows: not a t6 log")
    if "STARTTIME" not in header:
        raise HRLogError(f"{path}: [HEADER] has no STARTTIME")
    try:
        start = datetime.strptime(header["STARTTIME"], "%d.%m.%Y %H:%M.%S")
    except ValueError:
        raise HRLogError(f"{path}: [HEADER] STARTTIME: expected dd.mm.yyyy hh:mm.ss, "
                         f"got {header['STARTTIME']!r}") from None
    times, hr, extra = [], [], {k: [] for k in COLUMNS}
    warnings = []
    for n, row in rows:
        if not row or row[0] != "T6LOG":
            continue
        where = f"{path}: line {n}"
        if len(row) < 12:
            raise HRLogError(f"{where}: a T6LOG row needs at least 12 columns, got {len(row)}")
        t = (_time(row[1], row[2], where) - start).total_seconds()
        try:
            values = [float(row[6])] + [float(row[k]) for k in COLUMNS]
        except ValueError:
            raise HRLogError(f"{where}: expected numbers in columns 7-12, got "
                             f"{str(row[6:12])[:80]}") from None
        times.append(t)
        hr.append(values[0])
        for k, v in zip(COLUMNS, values[1:]):
            extra[k].append(v)
    if not times:
        raise HRLogError(f"{path}: [POINTS] has no T6LOG samples")
    log = finish(path, "sdf", start, times, hr,
                 {name: (extra[k], unit) for k, (name, unit) in COLUMNS.items()}, warnings,
                 header=header)
    log.rr_ms = recorded_rr(rr, log.warnings, path)
    t = log.hr.times
    duration = header.get("DURATION", "")
    try:
        said = float(duration.replace(",", "."))
    except ValueError:
        said = None
    step = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    has = float(t[-1] - min(t[0], 0.0) + step)
    if log.rr_ms is not None:
        has = max(has, float(np.sum(log.rr_ms)) / 1000.0)
    shorter_than_header(duration, said, has, step, "[HEADER] DURATION", log.warnings)
    return log


def write_sdf(path: str | Path, start: datetime, times, hr, extra: dict, rr_ms=None,
              header: dict | None = None, interval: int = 2) -> None:
    """Write a log in the Suunto t6 SDF layout (as Training Manager does:
    CRLF lines, latin-1). ``extra`` maps epoc/respiration/ventilation/vo2/
    energy to arrays sampled at ``times``."""
    from datetime import timedelta

    times = np.asarray(times, dtype=float)
    hr = np.asarray(hr, dtype=float)
    duration = float(np.sum(rr_ms) / 1000.0) if rr_ms is not None else float(times[-1])
    h = {"FILEVERSION": "1", "TYPE": "59", "SOURCE": "File",
         "NAME": start.strftime("%m/%d/%Y %I:%M:%S"), "INTERVAL": str(interval),
         "DURATION": f"{duration:.1f}", "MAXHR": f"{hr.max():.0f}", "MINHR": f"{hr.min():.0f}",
         "AVGHR": f"{hr.mean():.0f}", "STARTTIME": start.strftime("%d.%m.%Y %H:%M.%S")}
    if "epoc" in extra:
        h["PEAKEPOC"] = f"{np.max(extra['epoc']):.0f}"
    if "respiration" in extra:
        h["MAXBREATHINGFREQUENCY"] = f"{np.max(extra['respiration']):.0f}"
    if "ventilation" in extra:
        h["MAXVENTILATION"] = f"{np.max(extra['ventilation']):.0f}"
    if "vo2" in extra:
        h["MAXOXYGENCONSUMPTION"] = f"{np.max(extra['vo2']):.0f}"
    if "energy" in extra:
        h["TOTENERGYCONSUMPTION"] = f"{np.sum(extra['energy']) * interval / 60:.0f}"
    h.update(header or {})
    lines = ["[HEADER]"] + [f"{k}={v}" for k, v in h.items()] + ["[POINTS]"]
    zero = np.zeros(len(times))
    col = {name: np.asarray(extra.get(name, zero), dtype=float)
           for name, _ in COLUMNS.values()}
    for i, t in enumerate(times):
        when = start + timedelta(seconds=float(t))
        lines.append(
            f'"T6LOG",{when:%d.%m.%Y},{when:%H:%M.%S},0,0.000,0,{hr[i]:.0f},'
            f'{col["epoc"][i]:.3f},{col["respiration"][i]:.0f},{col["ventilation"][i]:.0f},'
            f'{col["vo2"][i]:.3f},{col["energy"][i]:.5f},0,0,0.00,0.000,0,24')
    end = start + timedelta(seconds=duration)
    lines.append(f'"T6LAP",{end:%d.%m.%Y},{end:%H:%M.%S},{duration:.1f},0,0,0,"Log stopped",'
                 f'{duration:.1f},0,0,0,{hr[-1]:.0f},{hr.mean():.0f},0,0,0,0')
    if rr_ms is not None:
        lines.append("[CUSTOM1]")
        lines += [f"{x:.0f}" for x in rr_ms]
    atomic_write_bytes(path, ("\r\n".join(lines) + "\r\n").encode("latin-1"))
