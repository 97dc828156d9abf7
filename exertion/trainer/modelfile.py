"""Model files: a folder with a versioned manifest (JSON) and plain arrays
(NPZ, read with allow_pickle=False). Loading never executes code; the
manifest carries the arrays' SHA-256, so a tampered or truncated file is
refused with a clear error."""

from __future__ import annotations

import hashlib
import io
import json
import threading
from pathlib import Path

import numpy as np

from exertion.errors import InputError
from exertion.io.atomic import atomic_write_bytes, atomic_write_text
from exertion.trainer.metabolic import TrendModel

FORMAT = "exertion-model"
VERSION = 1


class ModelError(InputError):
    pass


_PUBLISHED = TrendModel.published()
METABOLIC_DEFAULT = {
    "model": "published", "work_method": "between", "step_s": 60.0,
    # constants as (intercept, slope) over the training level TL (system.md)
    "trend": {"s": list(_PUBLISHED.s), "c_up": list(_PUBLISHED.c_up),
              "c_down": list(_PUBLISHED.c_down)},
    "note": "the thesis's published constants from the training level; w = between-segment "
            "mechanical power averaged over the trailing 60 s (trainer/metabolic.py)"}


def save_model(folder, fits, inputs, provenance: dict, metabolic: dict | None = None,
               ranges: dict | None = None, evaluation: dict | None = None) -> Path:
    """Write a model folder. ``ranges`` are the inputs' training spans
    (predictions hold inputs at their edges); ``evaluation`` is kept as
    read-only information (CV tables)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    arrays, channels = {}, {}
    for f in fits:
        arrays[f"{f.channel}.support"] = f.svr.support_vectors_
        arrays[f"{f.channel}.dual"] = f.svr.dual_coef_.ravel()
        arrays[f"{f.channel}.mean"] = f.scaler.mean_
        arrays[f"{f.channel}.scale"] = f.scaler.scale_
        channels[f.channel] = {"C": f.C, "gamma": f.gamma, "intercept": float(f.svr.intercept_[0]),
                               "cv_rmse_0_100": round(100 * f.cv_rmse, 3)}
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    data = buf.getvalue()
    atomic_write_bytes(folder / "arrays.npz", data)
    manifest = {"format": FORMAT, "version": VERSION, "inputs": list(inputs),
                "input_ranges": ranges or {}, "channels": channels,
                "metabolic": metabolic or METABOLIC_DEFAULT,
                "provenance": provenance, "evaluation": evaluation or {},
                "arrays": {"file": "arrays.npz", "sha256": hashlib.sha256(data).hexdigest(),
                           "bytes": len(data)}}
    atomic_write_text(folder / "manifest.json", json.dumps(manifest, indent=2) + "\n")
    return folder


class Model:
    """A loaded model: plain arrays, prediction in numpy alone."""

    def __init__(self, manifest: dict, arrays: dict, folder: Path | None = None):
        self.manifest = manifest
        self.folder = folder
        self.inputs = manifest["inputs"]
        self.channels = list(manifest["channels"])
        self._a = arrays
        self._local = threading.local()
        r = manifest.get("input_ranges") or {}
        self.lo = np.array([r.get(k, [-np.inf, np.inf])[0] for k in self.inputs], float)
        self.hi = np.array([r.get(k, [-np.inf, np.inf])[1] for k in self.inputs], float)
        # per channel: scaled support vectors, their squared norms, and gamma
        self._ch = []
        for ch in self.channels:
            c = manifest["channels"][ch]
            sv = np.ascontiguousarray(self._a[f"{ch}.support"], dtype=float)
            self._ch.append((ch, self._a[f"{ch}.mean"], self._a[f"{ch}.scale"], sv,
                             np.sum(sv * sv, axis=1), self._a[f"{ch}.dual"],
                             float(c["intercept"]), float(c["gamma"])))

    @property
    def provenance(self) -> dict:
        return self.manifest.get("provenance", {})

    def outside(self, X) -> np.ndarray:
        """Rows with an input outside the training span."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return ((X < self.lo) | (X > self.hi)).any(axis=1)

    def predict(self, X, expressivity=None) -> dict[str, np.ndarray]:
        """Channel weights in [0, 1] per row of X (columns = ``inputs``).
        Inputs are held inside the training span (an RBF model far outside it
        falls back to its intercept, whatever the effort); each channel is
        multiplied by the character's expressivity (dict or sequence)."""
        X = np.clip(np.atleast_2d(np.asarray(X, dtype=float)), self.lo, self.hi)
        if isinstance(expressivity, dict):
            gain = [float(expressivity.get(ch, 1.0)) for ch in self.channels]
        elif expressivity is None:
            gain = [1.0] * len(self.channels)
        else:
            gain = [float(v) for v in expressivity]
            if len(gain) != len(self.channels):
                raise ValueError(f"expressivity has {len(gain)} values for "
                                 f"{len(self.channels)} channels ({', '.join(self.channels)})")
        from exertion.trainer.expression import rbf_predict

        work = getattr(self._local, "work", None)     # per thread: predict stays reentrant
        if work is None:
            work = self._local.work = {}
        out = {}
        for (ch, mean, scale, sv, sv2, dual, b, gamma), k in zip(self._ch, gain):
            buf = work.get(ch)
            if buf is None or buf.shape != (len(X), len(sv)):
                buf = work[ch] = np.empty((len(X), len(sv)))
            out[ch] = np.clip(k * rbf_predict(X, mean, scale, sv, dual, b, gamma, sv2, buf), 0, 1)
        return out


def load_model(folder) -> Model:
    folder = Path(folder)
    mf = folder / "manifest.json"
    try:
        manifest = json.loads(mf.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelError(f"{folder}: not a model folder (no manifest.json)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ModelError(f"{mf}: damaged manifest ({e})") from None
    if manifest.get("format") != FORMAT:
        raise ModelError(f"{mf}: not an exertion model manifest")
    if not isinstance(manifest.get("version"), int) or manifest["version"] > VERSION:
        raise ModelError(f"{mf}: model version {manifest.get('version')!r} is newer than this "
                         f"exertion reads ({VERSION})")
    info = manifest.get("arrays", {})
    path = folder / str(info.get("file", "arrays.npz"))
    if path.parent != folder:
        raise ModelError(f"{mf}: arrays file must sit in the model folder")
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ModelError(f"{folder}: {path.name} is missing") from None
    if hashlib.sha256(data).hexdigest() != info.get("sha256"):
        raise ModelError(f"{path}: contents do not match the manifest (tampered or truncated: "
                         f"{len(data)} bytes, {info.get('bytes')} expected)")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except ValueError as e:
        raise ModelError(f"{path}: not plain arrays ({e})") from None
    for ch in manifest.get("channels", {}):
        for part in ("support", "dual", "mean", "scale"):
            if f"{ch}.{part}" not in arrays:
                raise ModelError(f"{path}: {ch}.{part} is missing")
    try:
        return Model(manifest, arrays, folder)
    except (KeyError, TypeError, ValueError) as e:
        raise ModelError(f"{mf}: incomplete model ({e})") from None
