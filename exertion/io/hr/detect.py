"""Format detection from content, and the one entry point."""

from __future__ import annotations

from pathlib import Path

from exertion.io.hr.log import HeartRateLog, HRLogError
from exertion.io.hr.sdf import looks_like_sdf, read_sdf

READERS = {"sdf": read_sdf}


def detect_format(path: str | Path) -> str:
    path = Path(path)
    try:
        head = path.read_bytes()[:4096]
    except OSError as e:
        raise HRLogError(f"{path}: cannot read ({e.strerror})") from None
    if len(head) >= 12 and head[8:12] == b".FIT":
        return "fit"
    text = head.decode("latin-1")
    if looks_like_sdf(text):
        return "sdf"
    if "<TrainingCenterDatabase" in text:
        return "tcx"
    if "[Params]" in text:
        return "hrm"
    raise HRLogError(f"{path}: not a heart-rate log format exertion recognises")


def read_hr_log(path: str | Path, format: str = "auto") -> HeartRateLog:
    path = Path(path)
    if not path.is_file():
        raise HRLogError(f"{path}: no such file")
    fmt = detect_format(path) if format == "auto" else format
    reader = READERS.get(fmt)
    if reader is None:
        raise HRLogError(f"{path}: {fmt} logs cannot be read by this version yet")
    return reader(path)
