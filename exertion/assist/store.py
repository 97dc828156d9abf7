"""A session's face track on disk: measured once, refitted many times.

Landmarks are the slow part (a model pass over every frame); calibration
and its refits are seconds. So the track is kept in the session folder,
``assist/landmarks.npz`` (numpy arrays and a JSON header, read without
pickle), and found again as long as the video is the same one (its name,
size, frame count and rate; not its modification time, so a copied
session keeps its track).

The video is tracked in chunks of ``CHUNK_FRAMES`` frames, each from a
fresh model (tracking carries from frame to frame within a chunk only),
and each chunk is written as it completes (``assist/landmarks.partial/``):
an interrupted pass resumes at the first missing chunk, and chunks run on
other machines (Dask) give exactly the frames a pass here gives.
"""

from __future__ import annotations

import io
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np

from exertion.assist.landmarks import POINTS, FaceTrack
from exertion.errors import SessionError
from exertion.io.atomic import atomic_write_bytes

CHUNK_FRAMES = 900          # 30 s at 30 fps
FOLDER = "assist"
TRACK = "landmarks.npz"
PARTIAL = "landmarks.partial"
FORMAT = "exertion-face-track"
MAX_FRAMES = 10_000_000     # ~4 days at 30 fps: more is not a session's video


def video_key(video) -> dict:
    """What identifies the video a track belongs to (an io VideoSource)."""
    p = Path(video.path)
    return {"video": p.name, "bytes": p.stat().st_size, "frames": int(video.frame_count),
            "fps": round(float(video.fps), 6), "points": list(POINTS)}


def chunks(frames: int) -> list[tuple[int, int]]:
    return [(a, min(a + CHUNK_FRAMES, frames)) for a in range(0, frames, CHUNK_FRAMES)]


# what numpy, zipfile and json raise on a file that is not one of ours
UNREADABLE = (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError, TypeError,
              json.JSONDecodeError, UnicodeDecodeError, NotImplementedError, RuntimeError)


def _unreadable(label: str, e: Exception) -> SessionError:
    return SessionError(f"{label}: not a readable face track ({type(e).__name__}: "
                        f"{str(e)[:80]})")


def _npz_bytes(header: dict, points: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, header=np.array(json.dumps(header)), points=points)
    return buf.getvalue()


def _read_npz(path: Path, label: str) -> tuple[dict, np.ndarray]:
    """(header, points) of one of our files; SessionError naming the problem."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if set(z.files) != {"header", "points"}:
                raise SessionError(f"{label}: not a face track (arrays {sorted(z.files)})")
            header = json.loads(str(z["header"][()]))
            points = z["points"]
    except SessionError:
        raise
    except UNREADABLE as e:
        raise _unreadable(label, e) from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise SessionError(f"{label}: not a face track (no {FORMAT!r} header)")
    if (points.dtype != np.float32 or points.ndim != 3
            or points.shape[1:] != (len(POINTS), 3) or len(points) > MAX_FRAMES):
        raise SessionError(f"{label}: points of shape {points.shape} ({points.dtype}); "
                           f"expected (frames, {len(POINTS)}, 3) float32")
    return header, points


def _same_video(header: dict, key: dict) -> bool:
    return all(header.get(k) == v for k, v in key.items())


def track_file(folder: Path) -> Path:
    return Path(folder) / FOLDER / TRACK


def has_track(folder: Path, key: dict) -> bool:
    """A track of this video is kept (its header read, not its points)."""
    path = track_file(folder)
    if not path.is_file():
        return False
    label = f"{FOLDER}/{TRACK}"
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["header"][()]))
    except UNREADABLE as e:
        raise _unreadable(label, e) from None
    return isinstance(header, dict) and header.get("format") == FORMAT \
        and _same_video(header, key)


def read_track(folder: Path, key: dict) -> FaceTrack | None:
    """The session's track of this video, or None when there is none or it
    belongs to another video (the video was replaced: measure again)."""
    path = track_file(folder)
    if not path.is_file():
        return None
    header, points = _read_npz(path, f"{FOLDER}/{TRACK}")
    if not _same_video(header, key):
        return None
    if len(points) != key["frames"]:
        raise SessionError(f"{FOLDER}/{TRACK}: {len(points)} frames of points for a video of "
                           f"{key['frames']}")
    size = header.get("size")
    w, h = (size if isinstance(size, list) and len(size) == 2 else (0, 0))
    return FaceTrack(points, float(key["fps"]), int(w or 0), int(h or 0))


def write_track(folder: Path, key: dict, track: FaceTrack) -> Path:
    path = track_file(folder)
    path.parent.mkdir(exist_ok=True)
    header = {"format": FORMAT, **key, "size": [track.width, track.height]}
    atomic_write_bytes(path, _npz_bytes(header, track.points))
    return path


class Partial:
    """The chunks of an unfinished pass over one video."""

    def __init__(self, folder: Path, key: dict):
        self.dir = Path(folder) / FOLDER / PARTIAL
        self.key = key
        self.all = chunks(key["frames"])

    def _path(self, start: int) -> Path:
        return self.dir / f"{start:09d}.npz"

    def done(self) -> dict[int, np.ndarray]:
        """The chunks already written for this video (another video's are
        forgotten; a damaged chunk is measured again)."""
        out = {}
        for a, b in self.all:
            p = self._path(a)
            if not p.is_file():
                continue
            try:
                header, points = _read_npz(p, f"{FOLDER}/{PARTIAL}/{p.name}")
            except SessionError:
                continue
            if _same_video(header, self.key) and header.get("start") == a \
                    and len(points) == b - a:
                out[a] = points
        return out

    def missing(self) -> list[tuple[int, int]]:
        have = self.done()
        return [(a, b) for a, b in self.all if a not in have]

    def save(self, start: int, points: np.ndarray) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        header = {"format": FORMAT, **self.key, "start": start}
        atomic_write_bytes(self._path(start), _npz_bytes(header, points))

    def merged(self) -> np.ndarray | None:
        """Every chunk in order, or None while one is missing."""
        have = self.done()
        if any(a not in have for a, _ in self.all):
            return None
        if not self.all:
            return np.zeros((0, len(POINTS), 3), np.float32)
        return np.concatenate([have[a] for a, _ in self.all])

    def clear(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)
