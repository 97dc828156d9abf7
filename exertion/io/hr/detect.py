"""Format detection from content (not only the file name), and the one
entry point."""

from __future__ import annotations

from pathlib import Path

from exertion.io.hr.formats import read_fit, read_hrm, read_movescount, read_sml, read_tcx
from exertion.io.hr.log import HeartRateLog, HRLogError
from exertion.io.hr.sdf import looks_like_sdf, read_sdf
from exertion.io.hr.table import decode_text, looks_like_table, read_table


def _readers():
    return {"sdf": read_sdf, "fit": read_fit, "tcx": read_tcx, "hrm": read_hrm,
            "sml": read_sml, "movescount": read_movescount, "table": read_table}


def detect_format(path: str | Path) -> str:
    path = Path(path)
    try:
        head = path.read_bytes()[:65536]
    except OSError as e:
        raise HRLogError(f"{path}: cannot read ({e.strerror})") from None
    if not head:
        raise HRLogError(f"{path}: empty file")
    if len(head) >= 12 and head[8:12] == b".FIT":
        return "fit"
    text, _ = decode_text(head, path)
    if looks_like_sdf(text):
        return "sdf"
    if "<TrainingCenterDatabase" in text:
        return "tcx"
    if "[Params]" in text and "[HRData]" in text:
        return "hrm"
    if "<sml" in text or "<DeviceLog" in text:
        return "sml"
    if "<MovesCount" in text:
        return "movescount"
    if looks_like_table(text):
        return "table"
    raise HRLogError(f"{path}: not a heart-rate log exertion recognises (Suunto SDF or table "
                     "export, FIT, TCX, Polar HRM, Suunto SML, Movescount XML)")


def read_hr_log(path: str | Path, format: str = "auto") -> HeartRateLog:
    """Read a heart-rate log, whatever the monitor wrote.

    Parameters
    ----------
    path : str or Path
        Suunto SDF or table export, FIT, TCX, Polar HRM, Suunto SML or
        Movescount XML.
    format : str
        ``"auto"`` (detected from the content, not the name) or one of
        ``sdf, table, fit, tcx, hrm, sml, movescount``.

    Returns
    -------
    HeartRateLog
        Samples on the log's own clock (s from its start), with units;
        ``warnings`` says what was repaired (sorted, de-duplicated,
        impossible values dropped, R-R cleaned, gaps, a log shorter than its
        header says).

    Raises
    ------
    HRLogError
        The file cannot be read as a heart-rate log; the message names the
        file and, where it can, the line.
    """
    path = Path(path)
    if not path.is_file():
        raise HRLogError(f"{path}: no such file")
    fmt = detect_format(path) if format == "auto" else format
    reader = _readers().get(fmt)
    if reader is None:
        raise HRLogError(f"{path}: unknown format {fmt!r}")
    return reader(path)
