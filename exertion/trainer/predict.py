"""Synthesis: a character's motion, body and fitness -> metabolic state ->
blend-shape curves, per frame, continuous.

motion -> between-segment work in 1 s blocks (biomechanics), made a
continuous power on every frame (each second's mean is its block's power)
-> rcn by the model's metabolic part, integrated frame by frame -> HR, VO2,
EPOC, respiration -> the expression models' drive per frame -> each
channel times the character's expressivity, in [0, 1] -> the face's own
dynamics (rise and fall time constants, ``dynamics.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from exertion.io.atomic import atomic_write_text
from exertion.io.bvh import repeat as repeat_motion
from exertion.io.worklog import block_power
from exertion.io.jsonsafe import dumps
from exertion.session import Participant
from exertion.trainer.biomech import energies, work
from exertion.trainer.metabolic import (MetabolicConstants, TrendModel, metabolic_outputs,
                                        rcn_from_power)
from exertion.trainer.modelfile import Model, ModelError, load_model
from exertion.trainer.skeleton import map_skeleton

STEP_S = 1.0
REST_RCN = 0.05     # a character starts rested unless told otherwise


def default_model_path() -> Path:
    return Path(str(resources.files("exertion.trainer") / "default_model"))


def load_default_model() -> Model:
    """The model bundled with exertion: trained by the project on its own
    generated sample sessions (see its manifest's provenance)."""
    return load_model(default_model_path())


STATE = ("hr", "rcn", "vo2", "epoc", "respiration", "energy", "power_w")
UNITS = {"hr": "bpm", "rcn": "fraction of the heart-rate reserve", "vo2": "ml/kg/min",
         "epoc": "ml/kg", "respiration": "breaths/min", "energy": "kcal/min", "power_w": "W",
         "channels": "0-1"}


@dataclass
class Prediction:
    """Per-frame curves of a motion, and the metabolic state behind them."""

    time_s: np.ndarray              # per frame
    curves: dict[str, np.ndarray]   # channel -> [0, 1] per frame
    state: dict[str, np.ndarray]    # hr, rcn, vo2, epoc, respiration, energy, power_w per frame
    clipped_frames: int             # frames whose inputs lay outside the training span
    notes: list[str]
    events: list = field(default_factory=list)   # [(time_s, kind)]: blinks, breaths (variation)

    def columns(self) -> dict[str, np.ndarray]:
        """time_s, frame, each channel, then the state, per frame."""
        cols = {"time_s": self.time_s, "frame": np.arange(len(self.time_s))}
        cols.update(self.curves)
        cols.update({k: self.state[k] for k in STATE})
        return cols

    def document(self, motion: str, model: Model, character: dict) -> dict:
        """The JSON document ``predict -o curves.json`` writes."""
        return {"motion": motion, "model": str(model.folder), "provenance": model.provenance,
                "character": character, "units": UNITS,
                "frames": {k: (np.asarray(v, float) if k == "time_s" else
                               np.round(np.asarray(v, float), 5)).tolist()
                           for k, v in self.columns().items()},
                "events": [{"time_s": float(t), "kind": k} for t, k in self.events]}

    def summary(self) -> dict:
        """Heart rate and rcn from start to end; each channel's first and last
        quarter and peak (0-1)."""
        n = len(self.time_s)
        q = max(1, n // 4)
        return {"frames": n, "duration_s": float(self.time_s[-1]) if n else 0.0,
                "hr": (float(self.state["hr"][0]), float(self.state["hr"][-1]),
                       float(self.state["hr"].max())),
                "rcn": (float(self.state["rcn"][0]), float(self.state["rcn"][-1])),
                "channels": {ch: (float(v[:q].mean()), float(v[-q:].mean()), float(v.max()))
                             for ch, v in self.curves.items()}}


def write_prediction(pred: Prediction, path, motion: str, model: Model, character: dict) \
        -> Path:
    """Write the curves as CSV or JSON (by the file's ending), atomically."""
    import pandas as pd

    path = Path(path)
    if path.suffix.lower() == ".csv":
        cols = pred.columns()
        # times at full precision (the shortest text that reads back the same
        # number): at 5 digits a 120 fps take came back at 120.482 fps, and
        # past ~100 s neighbouring frames got the same time
        cols["time_s"] = [repr(float(t)) for t in cols["time_s"]]
        atomic_write_text(path, pd.DataFrame(cols).to_csv(index=False, float_format="%.5g"))
    else:
        atomic_write_text(path, dumps(pred.document(motion, model, character)) + "\n")
    return path


def model_constants(model: Model, training_level: float):
    """The formula's constants for a training level, from the model's
    metabolic part (its trend lines; the published ones if it has none),
    rates kept >= 0 (a refitted line may cross zero at extreme levels)."""
    tr = (model.manifest.get("metabolic") or {}).get("trend")
    trend = TrendModel(tuple(tr["s"]), tuple(tr["c_up"]), tuple(tr["c_down"])) if tr \
        else TrendModel.published()
    k = trend.constants(training_level)
    return MetabolicConstants(k.s, max(k.c_up, 0.0), max(k.c_down, 0.0))


def expression_inputs(model: Model, columns: dict) -> np.ndarray:
    """The model's input matrix from named columns (a ModelError naming what
    is missing, never a silent stand-in)."""
    missing = [k for k in model.inputs if k not in columns]
    if missing:
        raise ModelError(f"the model needs inputs a motion cannot give: {', '.join(missing)}")
    return np.column_stack([columns[k] for k in model.inputs])


def formula_step(model: Model) -> float:
    """The metabolic formula's step (s): 60 s published, 1 s for a refit that
    does not say, else the model's own."""
    meta = model.manifest.get("metabolic") or {}
    return float(meta.get("step_s", 1.0 if meta.get("model") == "fitted" else 60.0))


def metabolic_rcn(model: Model, power: np.ndarray, training_level: float, rcn0: float,
                  dt: float = STEP_S) -> np.ndarray:
    """rcn after each step of ``dt`` s of power (one per frame), by the
    model's metabolic part: w is the power over the trailing formula step
    (60 s published; the refit's own step), and each step applies dt / step
    of the formula's change (the crowd advances the same way, frame by frame)."""
    k = model_constants(model, training_level)
    return rcn_from_power(power, k, rcn0=rcn0, step_s=formula_step(model), dt=dt)


def frame_power(e, step_s: float = STEP_S) -> np.ndarray:
    """A motion's power on every frame: between-segment work in ``step_s``
    blocks, made continuous by ``block_power`` (each block's mean is its
    power, so the per-second values are today's), not held per block."""
    t_s, w_s, _, _ = work(e, step_s, "between")
    return block_power(t_s, w_s, e.time, step_s)


def predict_motion(model: Model, motion, participant: Participant, loads=None,
                   expressivity=None, rcn0: float = REST_RCN, mapping_file=None,
                   repeat: int = 1, variation: float = 0.0, seed: int = 0) -> Prediction:
    """The curves of a motion (played ``repeat`` times back to back, its
    horizontal travel carried on) for a participant; ``variation`` (0-1)
    adds seeded noise, blinks and breath events (``variation.py``)."""
    p = participant
    sk = map_skeleton(motion, mapping_file)
    motion = repeat_motion(motion, repeat, sk.horizontal)
    e = energies(motion, p.height_cm / 100, p.weight_kg, p.sex, loads or None, skeleton=sk)
    t = e.time
    dt = float(t[1] - t[0]) if len(t) > 1 else STEP_S
    power = frame_power(e)
    # the metabolic state integrated frame by frame, from rcn0 at time 0
    rcn = metabolic_rcn(model, power, p.training_level, rcn0, dt)
    rcn = np.concatenate([[rcn0], rcn[:-1]])
    state = metabolic_outputs(rcn, p, dt)
    state["power_w"] = power
    row_step = float(model.manifest.get("provenance", {}).get("row_step_s", 1.0))
    columns = {"work_j": power * row_step, "power_w": power,
               "rcn": state["rcn"], "epoc": state["epoc"], "hr": state["hr"],
               "vo2": state["vo2"], "respiration": state["respiration"],
               "energy": state["energy"]}
    X = expression_inputs(model, columns)
    clipped = int(model.outside(X).sum())
    notes = list(e.notes)
    if clipped:
        notes.append(f"{clipped} of {len(t)} frames had inputs outside the model's training "
                     "span; they were held at its edge")
    curves = model.dynamics.run(model.predict(X, expressivity), dt)
    bad = [k for k, v in {**curves, **state}.items() if not np.all(np.isfinite(v))]
    if bad:
        raise ModelError(f"{model.folder}: the prediction of {', '.join(bad)} is not a finite "
                         "number on every frame (the model or the motion holds values it "
                         "cannot use); nothing written")
    events = []
    if variation > 0:
        from exertion.trainer.variation import vary

        curves, added, events = vary(t, curves, state["rcn"], state["respiration"],
                                     variation, seed)
        curves.update(added)
    return Prediction(t, curves, state, clipped, notes, events)
