"""Model files: a folder with a versioned manifest (JSON) and plain arrays
(NPZ, read with allow_pickle=False). Loading never executes code; the
manifest carries the arrays' SHA-256, so a tampered or truncated file is
refused with a clear error."""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path

import numpy as np

from exertion.errors import InputError
from exertion.io.atomic import atomic_write_bytes, atomic_write_text

FORMAT = "exertion-model"
VERSION = 1


class ModelError(InputError):
    pass


def save_model(folder, fits, inputs, provenance: dict, metabolic: dict | None = None) -> Path:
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
                "channels": channels, "metabolic": metabolic or {},
                "provenance": provenance,
                "arrays": {"file": "arrays.npz", "sha256": hashlib.sha256(data).hexdigest(),
                           "bytes": len(data)}}
    atomic_write_text(folder / "manifest.json", json.dumps(manifest, indent=2) + "\n")
    return folder


class Model:
    def __init__(self, manifest: dict, arrays: dict):
        self.manifest = manifest
        self.inputs = manifest["inputs"]
        self.channels = list(manifest["channels"])
        self._a = arrays

    def predict(self, X) -> dict[str, np.ndarray]:
        from exertion.trainer.expression import rbf_predict

        X = np.atleast_2d(np.asarray(X, dtype=float))
        out = {}
        for ch in self.channels:
            c = self.manifest["channels"][ch]
            out[ch] = np.clip(rbf_predict(X, self._a[f"{ch}.mean"], self._a[f"{ch}.scale"],
                                          self._a[f"{ch}.support"], self._a[f"{ch}.dual"],
                                          c["intercept"], c["gamma"]), 0, 1)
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
    return Model(manifest, arrays)
