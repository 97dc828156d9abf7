"""Model files: a folder with a versioned manifest (JSON) and plain arrays
(NPZ, read with allow_pickle=False). Loading never executes code; the
manifest carries the arrays' SHA-256, so a tampered or truncated file is
refused with a clear error."""

from __future__ import annotations

import hashlib
import io
import json
import threading
import zipfile
from pathlib import Path

import numpy as np

from exertion.errors import InputError
from exertion.io.atomic import atomic_write_bytes, atomic_write_text
from exertion.io.checks import finite_number
from exertion.io.jsonsafe import dumps
from exertion.trainer.expression import rbf_predict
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
               ranges: dict | None = None, evaluation: dict | None = None,
               dynamics: dict | None = None) -> Path:
    """Write a model folder. ``ranges`` are the inputs' training spans
    (predictions hold inputs at their edges); ``evaluation`` is kept as
    read-only information (CV tables); ``dynamics`` the face's time
    constants (``FaceDynamics.to_manifest``)."""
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
                **({"dynamics": dynamics} if dynamics else {}),
                "arrays": {"file": "arrays.npz", "sha256": hashlib.sha256(data).hexdigest(),
                           "bytes": len(data)}}
    atomic_write_text(folder / "manifest.json", dumps(manifest, indent=2) + "\n")
    return folder


class Model:
    """A loaded expression model: plain arrays, prediction in numpy alone.

    Parameters
    ----------
    manifest : dict
        The checked manifest (inputs and their training span, channels with
        C, gamma and intercept, the metabolic part, provenance, evaluation).
    arrays : dict of str to ndarray
        Per channel: support vectors, dual coefficients, input mean and scale.
    folder : Path, optional
        Where it was read from.

    Attributes
    ----------
    inputs, channels : list of str
    lo, hi : ndarray
        The inputs' training span; inputs are held inside it.

    See Also
    --------
    load_model : read and check a model folder (never executes code).
    exertion.trainer.predict.predict_motion : curves for a whole motion.
    """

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

    @property
    def dynamics(self):
        """The face's rise and fall time constants (instant where the model
        file has none)."""
        from exertion.trainer.dynamics import FaceDynamics

        return FaceDynamics.from_manifest(self.manifest)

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


def check_manifest(m, mf: Path) -> None:
    """Every field a model needs, of the right kind and in range (a manifest
    whose checksum matches can still be malformed)."""
    def bad(what):
        raise ModelError(f"{mf}: {what}")
    if not isinstance(m, dict):
        bad("not a JSON object (a model manifest is one)")
    if m.get("format") != FORMAT:
        bad("not an exertion model manifest")
    v = m.get("version")
    if not isinstance(v, int) or isinstance(v, bool) or v < 1:
        bad(f"version {v!r}: expected a whole number of at least 1")
    if v > VERSION:
        bad(f"model version {v} is newer than this exertion reads ({VERSION})")
    inputs = m.get("inputs")
    if not (isinstance(inputs, list) and inputs and all(isinstance(k, str) and k for k in inputs)
            and len(set(inputs)) == len(inputs)):
        bad("inputs: expected a list of distinct input names")
    chans = m.get("channels")
    if not isinstance(chans, dict) or not chans:
        bad("channels: expected at least one channel")
    for ch, c in chans.items():
        if not isinstance(c, dict):
            bad(f"channels.{ch}: expected an object")
        for k in ("C", "gamma"):
            if not (finite_number(c.get(k)) and c[k] > 0):
                bad(f"channels.{ch}.{k}: expected a positive number, got {c.get(k)!r}")
        if not finite_number(c.get("intercept")):
            bad(f"channels.{ch}.intercept: expected a number, got {c.get('intercept')!r}")
    ranges = m.get("input_ranges", {})
    if not isinstance(ranges, dict):
        bad("input_ranges: expected an object")
    for k, r in ranges.items():
        if not (isinstance(r, list) and len(r) == 2 and all(finite_number(x) for x in r)
                and r[0] <= r[1]):
            bad(f"input_ranges.{k}: expected [low, high]")
    meta = m.get("metabolic", METABOLIC_DEFAULT)
    if not isinstance(meta, dict):
        bad("metabolic: expected an object")
    if meta.get("model", "published") not in ("published", "fitted"):
        bad(f"metabolic.model: {meta.get('model')!r} (published or fitted)")
    if not (finite_number(meta.get("step_s", 60.0)) and meta.get("step_s", 60.0) > 0):
        bad("metabolic.step_s: expected a positive number of seconds")
    trend = meta.get("trend")
    if trend is not None:
        if not isinstance(trend, dict):
            bad("metabolic.trend: expected an object")
        for k in ("s", "c_up", "c_down"):
            t = trend.get(k)
            if not (isinstance(t, list) and len(t) == 2 and all(finite_number(x) for x in t)):
                bad(f"metabolic.trend.{k}: expected [intercept, slope]")
    dyn = m.get("dynamics", {})
    per = dyn.get("channels", {}) if isinstance(dyn, dict) else None
    if not isinstance(per, dict):
        bad("dynamics: expected an object with channels")
    for ch, c in per.items():
        for k in ("rise_s", "fall_s"):
            v = c.get(k, 0.0) if isinstance(c, dict) else None
            if not (finite_number(v) and 0 <= v <= 600):
                bad(f"dynamics.channels.{ch}.{k}: expected a time constant from 0 to 600 s, "
                    f"got {v!r}")
    for k in ("provenance", "evaluation"):
        if not isinstance(m.get(k, {}), dict):
            bad(f"{k}: expected an object")
    info = m.get("arrays")
    if not isinstance(info, dict) or not isinstance(info.get("sha256"), str):
        bad("arrays: expected the arrays file's name and sha256")
    name = info.get("file", "arrays.npz")
    if not isinstance(name, str) or Path(name).name != name or name in ("", ".", ".."):
        bad("arrays.file: the arrays file must sit in the model folder")


def check_arrays(arrays: dict, manifest: dict, path: Path) -> None:
    """Every channel's arrays: numbers, finite, of the shapes the inputs give."""
    d = len(manifest["inputs"])
    for ch in manifest["channels"]:
        parts = {}
        for part in ("support", "dual", "mean", "scale"):
            a = arrays.get(f"{ch}.{part}")
            if a is None:
                raise ModelError(f"{path}: {ch}.{part} is missing")
            if a.dtype.kind not in "fiu":
                raise ModelError(f"{path}: {ch}.{part} holds {a.dtype} values, not numbers")
            if not np.all(np.isfinite(a)):
                raise ModelError(f"{path}: {ch}.{part} holds NaN or infinite values")
            parts[part] = a
        sv, dual, mean, scale = (parts[k] for k in ("support", "dual", "mean", "scale"))
        if sv.ndim != 2 or sv.shape[1] != d or len(sv) == 0:
            raise ModelError(f"{path}: {ch}.support has shape {sv.shape}, expected (n, {d})")
        if dual.shape != (len(sv),):
            raise ModelError(f"{path}: {ch}.dual has shape {dual.shape}, expected ({len(sv)},)")
        for part, a in (("mean", mean), ("scale", scale)):
            if a.shape != (d,):
                raise ModelError(f"{path}: {ch}.{part} has shape {a.shape}, expected ({d},)")
        if np.any(scale <= 0):
            raise ModelError(f"{path}: {ch}.scale has a zero or negative scale")


def load_model(folder) -> Model:
    """A model folder, checked: manifest fields, the arrays' checksum, their
    kinds, shapes and values; every problem refused by name."""
    folder = Path(folder)
    mf = folder / "manifest.json"
    try:
        manifest = json.loads(mf.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelError(f"{folder}: not a model folder (no manifest.json)") from None
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as e:
        raise ModelError(f"{mf}: damaged manifest ({str(e)[:120]})") from None
    except OSError as e:
        raise ModelError(f"{mf}: cannot read ({e.strerror or e})") from None
    check_manifest(manifest, mf)
    info = manifest["arrays"]
    path = folder / info.get("file", "arrays.npz")
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ModelError(f"{folder}: {path.name} is missing") from None
    except OSError as e:
        raise ModelError(f"{path}: cannot read ({e.strerror or e})") from None
    if hashlib.sha256(data).hexdigest() != info.get("sha256"):
        raise ModelError(f"{path}: contents do not match the manifest (tampered or truncated: "
                         f"{len(data)} bytes, {info.get('bytes')} expected)")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
        raise ModelError(f"{path}: not plain arrays ({str(e)[:120]})") from None
    check_arrays(arrays, manifest, path)
    return Model(manifest, arrays, folder)
