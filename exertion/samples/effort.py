"""Ground truth for a sample: effort -> metabolism -> facial curves.

The curves follow the drivers observed in the thesis (system.md):
mouth stretch with instant effort and fatigue; mouth open late, with
breathing and fatigue; eye squint with effort up to a fatigue level, then
relaxing to a small constant squint; brows down with effort, up with
fatigue. Work is expressed in the metabolic formula's own units relative
to its threshold ``s`` (w = s + 30 (intensity - 0.3)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exertion.samples.scenarios import Scenario
from exertion.trainer import physiology as phys
from exertion.trainer.metabolic import MetabolicConstants, simulate_rcn

FPS = 30.0


@dataclass
class Truth:
    t_s: np.ndarray        # 1 s steps, video clock
    intensity_s: np.ndarray
    rcn_s: np.ndarray
    hr_s: np.ndarray
    fatigue_s: np.ndarray
    epoc_s: np.ndarray
    frame_t: np.ndarray    # frame times, video clock
    effort_f: np.ndarray   # instant effort per frame (rep pulses)
    curves: dict           # channel -> per-frame values
    hr_rest: float
    hr_max: float
    vo2max: float


def intensity(sc: Scenario, t: np.ndarray, pulses: bool) -> np.ndarray:
    out = np.zeros_like(t)
    for ph in sc.phases:
        m = (t >= ph.start_s) & (t < ph.end_s)
        x = np.full(m.sum(), ph.intensity)
        if pulses and ph.rep_period_s:
            phase = ((t[m] - ph.start_s) / ph.rep_period_s) % 1.0
            # concentric lift in the first half of each rep: effort peaks
            x = ph.intensity * (0.45 + 0.55 * np.sin(np.pi * np.clip(phase * 2, 0, 1)) ** 2)
        out[m] = x
    return out


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    k = np.hanning(2 * n + 1)
    k /= k.sum()
    return np.convolve(np.pad(x, n, mode="edge"), k, mode="valid")


def simulate(sc: Scenario) -> Truth:
    p = sc.participant
    male = p.sex == "male"
    hr_max = phys.hr_max_tanaka(p.age)
    vo2max = phys.vo2max_jackson(p.age, p.bmi, male, p.training_level)
    hr_rest = phys.hr_rest_uth(hr_max, vo2max)
    k = MetabolicConstants.published(p.training_level)

    t_s = np.arange(0, sc.duration_s, 1.0)
    inten = intensity(sc, t_s, pulses=False)
    w = k.s + 30.0 * (inten - 0.3)
    rcn = simulate_rcn(w, k, rcn0=0.05)
    rng = np.random.default_rng(sc.seed)
    noise = np.convolve(rng.normal(0, 1.2, len(t_s)), np.ones(5) / 5, mode="same")
    hr = hr_rest + rcn * (hr_max - hr_rest) + noise
    # EPOC: first-order accumulation, faster at high intensity, decaying at rest
    epoc = np.zeros(len(t_s))
    e = 0.0
    for i, r in enumerate(rcn):
        e += 0.9 * max(r - 0.35, 0.0) ** 2 - e / 600.0
        epoc[i] = max(e, 0.0)
    fatigue = np.clip(epoc / 12.0, 0, 1)

    frame_t = np.arange(0, round(sc.duration_s * FPS)) / FPS
    eff = _smooth(intensity(sc, frame_t, pulses=True), 4)
    rcn_f = np.interp(frame_t, t_s, rcn)
    fat_f = np.interp(frame_t, t_s, fatigue)
    resp_f = (phys.respiration_from_rcn(rcn_f) - 14.0) / 31.0
    squint_cap = np.where(fat_f < 0.55, 1.0, 0.25 + 0.75 * np.exp(-(fat_f - 0.55) * 6))
    breath = 0.5 + 0.5 * np.sin(2 * np.pi * frame_t * (0.25 + 0.5 * rcn_f))
    curves = {
        "mouth_stretch": 0.65 * eff + 0.3 * fat_f,
        "mouth_open": (0.05 + 0.95 * resp_f ** 1.2 * (0.35 + 0.65 * fat_f)) * (0.75 + 0.25 * breath),
        "eye_squint": np.maximum(0.75 * eff * squint_cap, 0.12 * (fat_f > 0.55)),
        "brows": 0.15 + 0.7 * eff - 0.45 * fat_f,
    }
    curves = {ch: np.clip(_smooth(v, 3), 0, 1) for ch, v in curves.items()}
    return Truth(t_s, inten, rcn, hr, fatigue, epoc, frame_t, eff, curves, hr_rest, hr_max,
                 vo2max)
