"""A model's prediction for a keyed session (the annotator's ghost curve):
the session's own inputs (its motion work, the heart-rate log's rcn and
EPOC, as the training tables have them) through the model and the face's
dynamics, as synthesis runs them, in the
participant's normalised units. The view multiplies by the annotator's
current maximum per channel (expressivity) when it draws."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exertion.errors import InputError
from exertion.trainer.tables import build_table

RATE_HZ = 4.0


@dataclass
class Ghost:
    times: np.ndarray                 # video clock
    normalised: dict[str, np.ndarray] # channel -> model output in [0, 1] (expressivity 1)
    note: str = ""


def session_ghost(session, annotation, log, fps: float, frames: int, model) -> Ghost:
    table = build_table(session, annotation, log, fps, frames, rate=str(RATE_HZ))
    cols = table.columns
    missing = [k for k in model.inputs if k not in cols]
    if missing:
        raise InputError(f"the model needs inputs this session lacks: {', '.join(missing)}")
    X = np.column_stack([np.asarray(cols[k], dtype=float) for k in model.inputs])
    ok = np.isfinite(X).all(axis=1)
    if not ok.any():
        src = table.meta.get("sources", {}).get("work_j", "")
        raise InputError(f"{session.folder}: no time has every model input "
                         f"({', '.join(model.inputs)}; work: {src or 'absent'})")
    t = np.asarray(cols["video_time_s"], dtype=float)
    out = model.dynamics.run(model.predict(np.where(ok[:, None], X, 0.0)), 1.0 / RATE_HZ)
    normalised = {ch: np.where(ok, v, np.nan) for ch, v in out.items()}
    note = "" if ok.all() else \
        f"no prediction where inputs are missing ({100 * (~ok).mean():.0f} %)"
    return Ghost(t, normalised, note)


def scaled(ghost: Ghost, channel: str, keyed_max: float | None) -> np.ndarray:
    """The ghost in the annotator's units: times their maximum keyed value
    (1 when nothing is keyed yet)."""
    k = keyed_max if keyed_max is not None and np.isfinite(keyed_max) and keyed_max > 0 else 1.0
    return np.clip(k * ghost.normalised[channel], 0, 1)
