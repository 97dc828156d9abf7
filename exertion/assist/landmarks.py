"""Face landmarks per video frame, from MediaPipe's Face Mesh.

MediaPipe 0.10.21 is the last release whose wheel carries the face models
(``face_landmark_with_attention.tflite`` and a face detector) and the
legacy ``solutions`` API that runs them; later ones need a model file
downloaded at run time. Its metadata pins numpy<2 and pulls in jax and a
second OpenCV, none of which Face Mesh uses, so it is installed without
its dependencies (README); ``[assist]`` brings the few it does need.

Only the points the measures use are kept (``POINTS``): a 45-minute video
is then ~40 MB of landmarks, not ~0.5 GB.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass

import numpy as np

from exertion.errors import ExertionError

MODEL_PACKAGE = "mediapipe"
MODEL_VERSION = "0.10.21"
MODEL_NAME = "MediaPipe Face Mesh (face_landmark_with_attention.tflite, 478 points)"
INSTALL = (f"pip install 'exertion[assist]' && pip install --no-deps "
           f"{MODEL_PACKAGE}=={MODEL_VERSION}")

# Points that move with the head but hardly with the expression: the pose
# is fitted to them (nose bridge and tip, eye corners, forehead, temples,
# cheekbones; not the jaw or the lips).
RIGID = (1, 4, 5, 6, 168, 197, 195, 33, 133, 362, 263, 10, 151, 9, 109, 338, 67, 297, 103,
         332, 54, 284, 21, 251, 127, 356, 234, 454, 93, 323)
# The points the measures read (lips inner and outer, mouth corners, lids,
# brows inner to outer, below the nose, the chin).
MEASURED = (13, 14, 61, 291, 159, 145, 386, 374, 105, 334, 66, 296, 107, 336,
            0, 17, 2, 152, 55, 285, 46, 276)
POINTS = RIGID + tuple(p for p in MEASURED if p not in RIGID)
INDEX = {p: i for i, p in enumerate(POINTS)}
QUIET_FRAMES = 10     # frames over which the graph's threads log as they start


class AssistUnavailable(ExertionError):
    """The face-landmark model is not installed."""

    exit_code = 2


def model_version() -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(MODEL_PACKAGE)
    except PackageNotFoundError:
        return None


@contextlib.contextmanager
def _quiet_native_stderr():
    """MediaPipe's C++ side writes its start-up chatter (TFLite delegate,
    absl warnings) straight to file descriptor 2; keep it off the user's
    terminal while the graph starts."""
    try:
        fd = os.dup(2)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            try:
                yield
            finally:
                _flush_c_stdio()        # what C buffered goes to /dev/null, not later to the user
                os.dup2(fd, 2)
    finally:
        os.close(fd)


def _flush_c_stdio():
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def load_model():
    """The Face Mesh module, or AssistUnavailable saying how to install it."""
    os.environ.setdefault("GLOG_minloglevel", "2")
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
    try:
        with _quiet_native_stderr():
            from mediapipe.python.solutions import face_mesh
    except ImportError as e:
        raise AssistUnavailable(
            f"exertion assist needs the face-landmark model ({MODEL_PACKAGE} {MODEL_VERSION}, "
            f"not installed: {e.name or e}); install it with: {INSTALL}") from None
    except Exception as e:     # a broken install: protobuf too new, a missing .so
        raise AssistUnavailable(f"{MODEL_PACKAGE} is installed but does not load "
                                f"({type(e).__name__}: {e}); reinstall with: {INSTALL}") from None
    return face_mesh


@dataclass
class FaceTrack:
    """The kept points of every frame: (n, len(POINTS), 3) in pixels (x right,
    y down, z towards the camera scaled as x); NaN where no face was found."""

    points: np.ndarray
    frame_rate: float
    width: int
    height: int

    @property
    def found(self) -> np.ndarray:
        return np.isfinite(self.points[:, 0, 0])


class FaceMesh:
    """One tracking face-landmark model (a context manager)."""

    def __init__(self, min_confidence: float = 0.5):
        face_mesh = load_model()
        self.min_confidence = min_confidence
        # the graph's threads log as they start, after the constructor has
        # returned: fd 2 stays quiet from here over the first frames
        self._quiet = _quiet_native_stderr()
        self._quiet.__enter__()
        self._quiet_frames = QUIET_FRAMES
        try:
            self._mesh = face_mesh.FaceMesh(
                static_image_mode=False, max_num_faces=1, refine_landmarks=True,
                min_detection_confidence=min_confidence,
                min_tracking_confidence=min_confidence)
        except Exception as e:
            self._unquiet()
            raise AssistUnavailable(f"{MODEL_PACKAGE}'s face mesh does not start "
                                    f"({type(e).__name__}: {e}); reinstall with: "
                                    f"{INSTALL}") from None

    def _unquiet(self):
        if self._quiet is not None:
            q, self._quiet = self._quiet, None
            q.__exit__(None, None, None)

    def points(self, rgb: np.ndarray) -> np.ndarray | None:
        """The kept points of one RGB frame (pixels), or None without a face."""
        h, w = rgb.shape[:2]
        try:
            result = self._mesh.process(rgb)
        except BaseException:
            self._unquiet()
            raise
        if self._quiet is not None:
            self._quiet_frames -= 1
            if self._quiet_frames <= 0:
                self._unquiet()
        faces = result.multi_face_landmarks
        if not faces:
            return None
        lm = faces[0].landmark
        return np.array([(lm[i].x * w, lm[i].y * h, -lm[i].z * w) for i in POINTS],
                        dtype=np.float32)

    def close(self):
        self._unquiet()
        self._mesh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def track_frames(video, start: int, stop: int, progress=None,
                 min_confidence: float = 0.5) -> np.ndarray:
    """The kept points of frames [start, stop) of ``video`` (an io
    VideoSource), tracked from a fresh model: (stop - start, len(POINTS), 3),
    NaN where no face. ``progress(n)`` is called after each frame."""
    stop = min(stop, video.frame_count)
    pts = np.full((max(stop - start, 0), len(POINTS), 3), np.nan, dtype=np.float32)
    with FaceMesh(min_confidence) as mesh:
        for i, rgb in video.iter_frames(start, stop):
            p = mesh.points(rgb)
            if p is not None:
                pts[i - start] = p
            if progress is not None:
                progress(1)
    return pts


def track_video(video, progress=None, min_confidence: float = 0.5) -> FaceTrack:
    """Landmarks of every frame of ``video``, in one pass."""
    pts = track_frames(video, 0, video.frame_count, progress, min_confidence)
    return FaceTrack(pts, video.fps, video.info.width, video.info.height)
