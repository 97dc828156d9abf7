"""Readers for FIT, TCX, Polar HRM, Suunto SML and Movescount XML logs."""

from __future__ import annotations

import struct
import warnings
import xml.etree.ElementTree as ET
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
from defusedxml import DefusedXmlException
from defusedxml import ElementTree as SafeET

from exertion.io.hr.assemble import finish, from_rr, recorded_rr, shorter_than_header
from exertion.io.hr.log import HeartRateLog, HRLogError
from exertion.io.hr.table import read_log_text


# -- FIT ---------------------------------------------------------------------

FIT_EPOCH = datetime(1989, 12, 31, tzinfo=timezone.utc)


def _fit_time(ts):
    """(datetime, is it a real date): fitdecode gives datetimes, but a
    timestamp below 0x10000000 is seconds since the device started (FIT's
    relative time), which fitdecode leaves as an integer."""
    if isinstance(ts, datetime):
        return ts, True
    if isinstance(ts, (int, float)) and not isinstance(ts, bool) and 0 <= ts < 2 ** 32:
        return FIT_EPOCH + timedelta(seconds=float(ts)), ts >= 0x10000000
    return None, False


def _fit_number(v):
    if isinstance(v, (tuple, list)):
        v = next((x for x in v if x is not None), None)
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return float(v)
    return None


def _fit_rr(value) -> list[float]:
    """hrv.time: a tuple of R-R intervals in s, or one value (Suunto)."""
    vals = value if isinstance(value, (tuple, list)) else (value,)
    return [float(v) * 1000.0 for v in vals
            if isinstance(v, (int, float)) and not isinstance(v, bool) and v < 65]


def _fit_messages(path, notes):
    import fitdecode

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with fitdecode.FitReader(str(path), check_crc=fitdecode.CrcCheck.WARN) as fit:
                for frame in fit:
                    if isinstance(frame, fitdecode.FitDataMessage):
                        yield frame
        finally:
            if any("crc" in str(w.message).lower() for w in caught):
                notes.append("CRC mismatch: the file may be damaged (read anyway)")
            for w in caught:
                if "crc" not in str(w.message).lower():
                    notes.append(f"FIT reader: {str(w.message).splitlines()[0][:120]}")


def read_fit(path: str | Path) -> HeartRateLog:
    import fitdecode

    path = Path(path)
    times, hr, resp, rr = [], [], [], []
    start = None
    dated = True
    notes: list[str] = []
    try:
        for frame in _fit_messages(path, notes):
            if frame.name == "record":
                ts, real = _fit_time(frame.get_value("timestamp", fallback=None))
                dated = dated and (real or ts is None)
                h = _fit_number(frame.get_value("heart_rate", fallback=None))
                if ts is None:
                    continue
                if start is None:
                    start = ts
                if h is None:
                    continue
                times.append((ts - start).total_seconds())
                hr.append(h)
                r = _fit_number(frame.get_value("enhanced_respiration_rate", fallback=None))
                resp.append(np.nan if r is None else r)
            elif frame.name == "hrv":
                rr += _fit_rr(frame.get_value("time", fallback=None))
    except fitdecode.FitHeaderError as e:
        raise HRLogError(f"{path}: not a FIT file ({e})") from None
    except fitdecode.FitEOFError:
        raise HRLogError(f"{path}: truncated FIT file: it ends at byte "
                         f"{path.stat().st_size} in the middle of a record") from None
    except (fitdecode.FitError, ValueError, TypeError, KeyError, IndexError, OverflowError,
            ZeroDivisionError, AttributeError, struct.error, UnicodeDecodeError,
            AssertionError) as e:   # fitdecode asserts on some damaged records
        raise HRLogError(f"{path}: damaged FIT file ({type(e).__name__}: "
                         f"{str(e).splitlines()[0][:120] if str(e) else 'no detail'})") from None
    except OSError as e:
        raise HRLogError(f"{path}: cannot read ({e.strerror or e})") from None
    if not dated:
        notes.append("timestamps count from the device's start (FIT relative time): no "
                     "calendar start")
        start = None
    if not times and rr:
        return from_rr(path, "fit", start, rr, notes)
    if not times:
        raise HRLogError(f"{path}: no heart-rate records in this FIT file")
    extra = {}
    r = np.asarray(resp)
    if np.isfinite(r).any():
        extra["respiration"] = (r, "1/min")
    log = finish(path, "fit", start, times, hr, extra, notes)
    log.rr_ms = recorded_rr(rr, log.warnings, path)
    return log


# -- TCX -----------------------------------------------------------------------

def read_tcx(path: str | Path) -> HeartRateLog:
    from tcxreader.tcxreader import TCXReader

    path = Path(path)
    _xml(path)  # refuses entity bombs and external entities before tcxreader parses it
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
    return finish(path, "tcx", start, t, [float(p.hr_value) for p in with_hr], {}, warnings)


# -- Polar HRM -------------------------------------------------------------------

def _hms(text: str) -> float | None:
    """``hh:mm:ss.d`` in seconds (None if it is not that)."""
    try:
        h, m, sec = text.strip().split(":")
        return int(h) * 3600 + int(m) * 60 + float(sec)
    except ValueError:
        return None


def read_hrm(path: str | Path, text: str | None = None) -> HeartRateLog:
    path = Path(path)
    if text is None:
        text, _ = read_log_text(path)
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
    except ValueError:
        raise HRLogError(f"{path}: [Params] Interval: {params.get('Interval')!r} is not a "
                         "whole number") from None
    if interval != 238 and not 1 <= interval <= 3600:
        raise HRLogError(f"{path}: [Params] Interval={interval}: expected 1-3600 s between "
                         "samples, or 238 for R-R data")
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
            raise HRLogError(f"{path}: line {n}: expected numbers in [HRData], got "
                             f"{s[:60]!r}") from None
    if not rows:
        raise HRLogError(f"{path}: [HRData] is empty")
    warnings: list[str] = []
    length = params.get("Length")
    if interval == 238:  # R-R recording: first column is the interval in ms
        rr = np.asarray([r[0] for r in rows])
        ok = rr[np.isfinite(rr) & (rr > 0)]
        shorter_than_header(length, _hms(length or ""), float(ok.sum()) / 1000, 2.0,
                            "[Params] Length", warnings)
        return from_rr(path, "hrm", start, rr, warnings, params)
    t = np.arange(len(rows)) * float(interval)   # HR is always the first column
    shorter_than_header(length, _hms(length or ""), float(len(rows) * interval), interval,
                        "[Params] Length", warnings)
    return finish(path, "hrm", start, t, [r[0] for r in rows], {}, warnings, header=params)


# -- Suunto Moveslink2 SML and Movescount XML ----------------------------------------

def _xml(path):
    """The XML root, parsed safely: a file from a stranger can hold entity
    bombs or external entities (defusedxml refuses them)."""
    try:
        return SafeET.parse(str(path)).getroot()
    except ET.ParseError as e:
        raise HRLogError(f"{path}: not valid XML (line {e.position[0]}, column "
                         f"{e.position[1]})") from None
    except DefusedXmlException as e:
        raise HRLogError(f"{path}: XML with entities or a DTD, refused "
                         f"({type(e).__name__})") from None
    except OSError as e:
        raise HRLogError(f"{path}: cannot read ({e.strerror or e})") from None
    except (LookupError, ValueError, RecursionError) as e:   # an unknown declared encoding
        raise HRLogError(f"{path}: not readable XML ({str(e)[:80]})") from None


def _strip(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def read_sml(path: str | Path) -> HeartRateLog:
    """Suunto Moveslink2 / Ambit .sml: SI units (HR in Hz)."""
    path = Path(path)
    root = _xml(path)
    t, hr, warnings = [], [], []
    start = None
    rr: list[float] = []
    bad_samples = 0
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
                    sample = float(vals["Time"]), float(vals["HR"]) * 60.0
                    t.append(sample[0])
                    hr.append(sample[1])
                except ValueError:
                    bad_samples += 1
        elif tag == "R-R":
            for c in el:
                if _strip(c.tag) == "Data" and c.text:
                    try:
                        rr += [float(x) for x in c.text.split()]
                    except ValueError:
                        warnings.append("an R-R list that does not parse as numbers: skipped")
    if bad_samples:
        warnings.append(f"{bad_samples} samples whose Time or HR is not a number skipped")
    if not t and rr:
        return from_rr(path, "sml", start, rr, warnings)
    if not t:
        raise HRLogError(f"{path}: no samples with HR in this SML file")
    return finish(path, "sml", start, t, hr, {}, warnings,
                  recorded_rr(rr, warnings, path, summary=False))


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
            except ValueError:
                v = float("nan")
            if np.isfinite(v) and 1e-3 <= v <= 3600:
                rate = v if tag == "SampleRate" else 1.0 / v
            else:
                warnings.append(f"<{tag}> {el.text.strip()[:20]!r} is not a usable sample "
                                "rate or interval: 1 sample per second taken")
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
    ok = hr != 0
    if (~ok).any():
        warnings.append(f"{int((~ok).sum())} zero heart-rate samples skipped")
    return finish(path, "movescount", start, t[ok], hr[ok], {}, warnings)
