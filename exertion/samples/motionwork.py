"""What a motion capture of a sample scenario would measure: each phase is
acted by the procedural skeleton (rest, a walk or run at the exercise's
treadmill speed, dumbbell curls at the phase's rep rate with its load) and
its between-segment power computed by the trainer's biomechanics, in 1 s
steps with a little tracking noise.

The procedural body moves more smoothly than a person (no trunk rotation,
no heel strike), so its power is scaled to a real capture: walking at
1.14 m/s it gives 0.245 J/kg/m between segments, CMU walk 12_01 (the same
biomechanics, 1.78 m, 75 kg) 0.663 J/kg/m; hence REAL_BODY = 2.7."""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import numpy as np

from exertion.io.bvh import read_bvh
from exertion.samples.mocap import activity, write_bvh
from exertion.samples.scenarios import Scenario
from exertion.trainer.biomech import energies, work
from exertion.trainer.metabolic import WORK_METHOD

RATE = 30.0
REAL_BODY = 2.7
_KMH = re.compile(r"(\d+(?:\.\d+)?)\s*km/h")
_SHARE = {"both_hands": {"left": 0.5, "right": 0.5}, "left_hand": {"left": 1.0},
          "right_hand": {"right": 1.0}, "back": {"back": 1.0}}


def _phase_motion(sc: Scenario, ph):
    ex = next((e for e in sc.exercises if e.start_s <= ph.start_s < e.end_s), None)
    if ph.intensity <= 0 or ex is None:
        return "rest", {}, {}
    if ph.rep_period_s:
        loads = {k: ex.load_kg * v for k, v in _SHARE.get(ex.where or "", {}).items()}
        return "curl", {"rep_hz": 1.0 / ph.rep_period_s}, loads
    m = _KMH.search(ex.name)
    speed = float(m.group(1)) / 3.6 if m else 1.0 + 2.0 * ph.intensity
    return "run", {"speed": speed}, {}


def scenario_power(sc: Scenario) -> np.ndarray:
    """Power (W) per 1 s step over the whole scenario."""
    p = sc.participant
    rng = np.random.default_rng(sc.seed + 1)
    n = int(round(sc.duration_s))
    power = np.zeros(n)
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "phase.bvh"
        for ph in sc.phases:
            a, b = int(round(ph.start_s)), int(round(ph.end_s))
            kind, kw, loads = _phase_motion(sc, ph)
            root, rot = activity(kind, b - a + 1, RATE, rng, **kw)
            write_bvh(f, root, rot, RATE)
            e = energies(read_bvh(f), p.height_cm / 100, p.weight_kg, p.sex, loads or None)
            _, _, pw, _ = work(e, 1.0, WORK_METHOD)
            seg = np.resize(pw, b - a) if len(pw) < b - a else pw[:b - a]
            power[a:b] = seg
    noise = np.convolve(rng.normal(0, 1.5, n), np.ones(3) / 3, mode="same")
    return np.maximum(REAL_BODY * power + noise, 0.0)
