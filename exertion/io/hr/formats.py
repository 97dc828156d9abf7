"""Readers for FIT, TCX, Polar HRM, Suunto SML and Movescount XML logs."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from datetime import datetime
from pathlib import Path

import numpy as np

from exertion.io.hr.log import HeartRateLog, HRLogError, Series
from exertion.io.hr.repair import repair
from exertion.io.hr.rr import clean_rr, hr_from_rr


def _finish(path, fmt, start, t, hr, extra, warnings, rr=None, header=None):
    cols = {"hr": hr, **{k: v for k, (v, _) in extra.items()}}
    t, cols = repair(t, cols, warnings)
    units = {k: u for k, (_, u) in extra.items()}
    log = HeartRateLog(source=str(path), format=fmt, start=start,
                       hr=Series(t, cols.pop("hr").astype(float), "bpm"),
                       rr_ms=rr, header=header or {}, warnings=warnings)
    log.extra = {k: Series(t, v.astype(float), units[k]) for k, v in cols.items()}
    return log


def _from_rr(path, fmt, start, rr_ms, warnings, header=None):
    cleaned = clean_rr(rr_ms)
    warnings.append(cleaned.summary())
    t, hr = hr_from_rr(cleaned)
    if len(t) == 0:
        raise HRLogError(f"{path}: too few R-R intervals to derive a heart rate")
    warnings.append("heart rate derived from R-R intervals (1 s steps)")
    return _finish(path, fmt, start, t, hr, {}, warnings, np.asarray(rr_ms, float), header)


# -- FIT ---------------------------------------------------------------------

def read_fit(path: str | Path) -> HeartRateLog:
    import fitdecode

    path = Path(path)
    times, hr, resp, rr = [], [], [], []
    start = None
    warnings: list[str] = []
    try:
        with fitdecode.FitReader(str(path), check_crc=fitdecode.CrcCheck.WARN) as fit:
            for frame in fit:
                if not isinstance(frame, fitdecode.FitDataMessage):
                    continue
                if frame.name == "record":
                    ts = frame.get_value("timestamp", fallback=None)
                    h = frame.get_value("heart_rate", fallback=None)
                    if ts is None:
                        continue
                    if start is None:
                        start = ts
                    if h is None:
                        continue
                    times.append((ts - start).total_seconds())
                    hr.append(float(h))
                    r = frame.get_value("enhanced_respiration_rate", fallback=None)
                    resp.append(np.nan if r is None else float(r))
                elif frame.name == "hrv":
                    vals = frame.get_value("time", fallback=None) or ()
                    rr += [float(v) * 1000.0 for v in vals if v is not None and v < 65]
    except fitdecode.FitHeaderError as e:
        raise HRLogError(f"{path}: not a FIT file ({e})") from None
    except fitdecode.FitEOFError:
        raise HRLogError(f"{path}: truncated FIT file: it ends at byte "
                         f"{path.stat().st_size} in the middle of a record") from None
    except (fitdecode.FitCRCError, fitdecode.FitError) as e:
        raise HRLogError(f"{path}: damaged FIT file ({type(e).__name__}: {e})") from None
    start_dt = start if isinstance(start, datetime) else None
    if not times and rr:
        return _from_rr(path, "fit", start_dt, rr, warnings)
    if not times:
        raise HRLogError(f"{path}: no heart-rate records in this FIT file")
    extra = {}
    r = np.asarray(resp)
    if np.isfinite(r).any():
        extra["respiration"] = (r, "1/min")
    log = _finish(path, "fit", start_dt, times, hr, extra, warnings,
                  np.asarray(rr) if rr else None)
    if rr:
        cleaned = clean_rr(rr)
        log.warnings.append(cleaned.summary())
    return log


# -- TCX -----------------------------------------------------------------------

def read_tcx(path: str | Path) -> HeartRateLog:
    from tcxreader.tcxreader import TCXReader

    path = Path(path)
    try:
        data = TCXReader().read(str(path))
    except ET.ParseError as e:
        raise HRLogError(f"{path}: not valid XML (line {e.position[0]}, column "
                         f"{e.position[1]})") from None
    except Exception as e:
        raise HRLogError(f"{path}: not a readable TCX file ({type(e).__name__}: {e})") from None
    points = [p for p in data.trackpoints if p.time is not None]
    warnings: list[str] = []
    zeros = sum(1 for p in points if p.hr_value == 0)
    if zeros:
        warnings.append(f"{zeros} trackpoints with heart rate 0 skipped (Suunto writes them)")
    with_hr = [p for p in points if p.hr_value]
    if len(points) != len(with_hr) + zeros:
        warnings.append(f"{len(points) - len(with_hr) - zeros} trackpoints without heart rate")
    if not with_hr:
        raise HRLogError(f"{path}: no heart-rate values in this TCX file")
    start = points[0].time
    t = [(p.time - start).total_seconds() for p in with_hr]
    return _finish(path, "tcx", start, t, [float(p.hr_value) for p in with_hr], {}, warnings)


# -- Polar HRM -------------------------------------------------------------------

def read_hrm(path: str | Path, text: str | None = None) -> HeartRateLog:
    path = Path(path)
    text = text if text is not None else path.read_text(encoding="latin-1")
    sections: dict[str, list[tuple[int, str]]] = {}
    current = None
    for n, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if s.startswith("[") and s.endswith("]"):
            current = s[1:-1]
            sections[current] = []
        elif current is not None and s:
            sections[current].append((n, s))
    if "Params" not in sections or "HRData" not in sections:
        raise HRLogError(f"{path}: a Polar HRM file needs [Params] and [HRData] sections")
    params = {}
    for n, s in sections["Params"]:
        k, _, v = s.partition("=")
        params[k.strip()] = v.strip()
    try:
        interval = int(params.get("Interval", "1"))
        version = int(params.get("Version", "106"))
    except ValueError:
        raise HRLogError(f"{path}: [Params] Interval/Version are not numbers") from None
    start = None
    if "Date" in params and "StartTime" in params:
        try:
            start = datetime.strptime(params["Date"] + " " + params["StartTime"].split(".")[0],
                                      "%Y%m%d %H:%M:%S")
        except ValueError:
            raise HRLogError(f"{path}: [Params] Date/StartTime: expected yyyymmdd and "
                             f"hh:mm:ss.d, got {params['Date']!r} {params['StartTime']!r}") \
                from None
    rows = []
    for n, s in sections["HRData"]:
        try:
            rows.append([float(x) for x in s.split()])
        except ValueError:
            raise HRLogError(f"{path}: line {n}: expected numbers in [HRData], got {s!r}") \
                from None
    if not rows:
        raise HRLogError(f"{path}: [HRData] is empty")
    warnings: list[str] = []
    if interval == 238:  # R-R recording: first column is the interval in ms
        rr = np.asarray([r[0] for r in rows])
        return _from_rr(path, "hrm", start, rr, warnings, params)
    smode = params.get("SMode", "0")
    del version, smode  # HR is always the first column
    t = np.arange(len(rows)) * float(interval)
    return _finish(path, "hrm", start, t, [r[0] for r in rows], {}, warnings, header=params)


# -- Suunto Moveslink2 SML and Movescount XML ----------------------------------------

def _xml(path):
    try:
        return ET.parse(str(path)).getroot()
    except ET.ParseError as e:
        raise HRLogError(f"{path}: not valid XML (line {e.position[0]}, column "
                         f"{e.position[1]})") from None


def _strip(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def read_sml(path: str | Path) -> HeartRateLog:
    """Suunto Moveslink2 / Ambit .sml: SI units (HR in Hz)."""
    path = Path(path)
    root = _xml(path)
    t, hr, warnings = [], [], []
    start = None
    rr: list[float] = []
    for el in root.iter():
        tag = _strip(el.tag)
        if tag == "DateTime" and start is None and el.text:
            try:
                start = datetime.fromisoformat(el.text.strip().replace("Z", "+00:00"))
            except ValueError:
                pass
        elif tag == "Sample":
            vals = {_strip(c.tag): (c.text or "").strip() for c in el}
            if "HR" in vals and "Time" in vals:
                try:
                    t.append(float(vals["Time"]))
                    hr.append(float(vals["HR"]) * 60.0)
                except ValueError:
                    warnings.append(f"a sample with unreadable Time/HR skipped: {vals}")
        elif tag == "R-R":
            for c in el:
                if _strip(c.tag) == "Data" and c.text:
                    rr += [float(x) for x in c.text.split()]
    if not t and rr:
        return _from_rr(path, "sml", start, rr, warnings)
    if not t:
        raise HRLogError(f"{path}: no samples with HR in this SML file")
    return _finish(path, "sml", start, t, hr, {}, warnings, np.asarray(rr) if rr else None)


def read_movescount(path: str | Path) -> HeartRateLog:
    """Movescount v1 XML: <Samples><HR> a space-separated list at the header rate."""
    path = Path(path)
    root = _xml(path)
    warnings: list[str] = []
    hr_text = None
    rate = 1.0
    start = None
    for el in root.iter():
        tag = _strip(el.tag)
        if tag == "HR" and el.text and len(el.text.split()) > 1:
            hr_text = el.text
        elif tag in ("SampleRate", "SampleInterval") and el.text:
            try:
                v = float(el.text)
                rate = v if tag == "SampleRate" else 1.0 / v
            except ValueError:
                pass
        elif tag in ("Time", "LocalStartTime", "StartTime") and el.text and start is None:
            try:
                start = datetime.fromisoformat(el.text.strip())
            except ValueError:
                pass
    if hr_text is None:
        raise HRLogError(f"{path}: no <Samples><HR> list in this Movescount file")
    try:
        hr = np.asarray([float(x) for x in hr_text.split()])
    except ValueError:
        raise HRLogError(f"{path}: <HR> holds something other than numbers") from None
    t = np.arange(len(hr)) / rate
    ok = hr > 0
    if (~ok).any():
        warnings.append(f"{int((~ok).sum())} zero heart-rate samples skipped")
    return _finish(path, "movescount", start, t[ok], hr[ok], {}, warnings)
