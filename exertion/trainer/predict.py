"""Synthesis: a character's motion, body and fitness -> metabolic state ->
blend-shape curves, per frame.

motion -> between-segment power in 1 s steps (biomechanics) -> rcn by the
model's metabolic part -> HR, VO2, EPOC, respiration -> the expression
models' inputs per frame -> each channel times the character's
expressivity, in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from exertion.session import Participant
from exertion.trainer.modelfile import Model, load_model

STEP_S = 1.0
REST_RCN = 0.05     # a character starts rested unless told otherwise


def default_model_path() -> Path:
    return Path(str(resources.files("exertion.trainer") / "default_model"))


def load_default_model() -> Model:
    """The model bundled with exertion: trained by the project on its own
    generated sample sessions (see its manifest's provenance)."""
    return load_model(default_model_path())


@dataclass
class Prediction:
    time_s: np.ndarray              # per frame
    curves: dict[str, np.ndarray]   # channel -> [0, 1] per frame
    state: dict[str, np.ndarray]    # hr, rcn, vo2, epoc, respiration, energy, power_w per frame
    clipped_frames: int             # frames whose inputs lay outside the training span
    notes: list[str]


def model_constants(model: Model, training_level: float):
    """The formula's constants for a training level, from the model's
    metabolic part (its trend lines; the published ones if it has none),
    rates kept >= 0 (a refitted line may cross zero at extreme levels)."""
    from exertion.trainer.metabolic import MetabolicConstants, TrendModel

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
        from exertion.trainer.modelfile import ModelError

        raise ModelError(f"the model needs inputs a motion cannot give: {', '.join(missing)}")
    return np.column_stack([columns[k] for k in model.inputs])


def metabolic_rcn(model: Model, power_s: np.ndarray, training_level: float,
                  rcn0: float) -> np.ndarray:
    """rcn after each 1 s step of power, by the model's metabolic part."""
    from exertion.trainer.metabolic import rcn_from_power, simulate_rcn

    meta = model.manifest.get("metabolic") or {}
    k = model_constants(model, training_level)
    if meta.get("model") == "fitted":
        step = float(meta.get("step_s", 1.0))
        n = max(1, int(round(step / STEP_S)))
        # one formula step per `step` seconds, on that step's mean power
        m = len(power_s) // n * n
        w = power_s[:m].reshape(-1, n).mean(axis=1) if m else power_s[:0]
        r = simulate_rcn(w, k, rcn0)
        out = np.repeat(r, n)
        if len(out) < len(power_s):
            out = np.concatenate([out, np.full(len(power_s) - len(out),
                                               out[-1] if len(out) else rcn0)])
        return out
    return rcn_from_power(power_s, k, rcn0=rcn0, step_s=float(meta.get("step_s", 60.0)),
                          dt=STEP_S)


def predict_motion(model: Model, motion, participant: Participant, loads=None,
                   expressivity=None, rcn0: float = REST_RCN, mapping_file=None) -> Prediction:
    from exertion.trainer.biomech import energies, work
    from exertion.trainer.metabolic import metabolic_outputs

    p = participant
    e = energies(motion, p.height_cm / 100, p.weight_kg, p.sex, loads or None, mapping_file)
    t_s, _, power_s, _ = work(e, STEP_S, "between")
    rcn_s = metabolic_rcn(model, power_s, p.training_level, rcn0)
    # the state at 0 and at the end of each step; frames in between interpolate
    outs = metabolic_outputs(np.concatenate([[rcn0], rcn_s]), p, STEP_S)
    t = e.time
    knots = np.concatenate([[0.0], t_s + STEP_S])
    step_of = np.minimum((t / STEP_S).astype(int), len(t_s) - 1)
    state = {k: np.interp(t, knots, v) for k, v in outs.items()}
    state["power_w"] = power_s[step_of]
    row_step = float(model.manifest.get("provenance", {}).get("row_step_s", 1.0))
    columns = {"work_j": state["power_w"] * row_step, "power_w": state["power_w"],
               "rcn": state["rcn"], "epoc": state["epoc"], "hr": state["hr"],
               "vo2": state["vo2"], "respiration": state["respiration"],
               "energy": state["energy"]}
    X = expression_inputs(model, columns)
    clipped = int(model.outside(X).sum())
    notes = list(e.notes)
    if clipped:
        notes.append(f"{clipped} of {len(t)} frames had inputs outside the model's training "
                     "span; they were held at its edge")
    curves = model.predict(X, expressivity)
    return Prediction(t, curves, state, clipped, notes)
