"""Real-time synthesis for many characters at once (a game's per-frame
call): each frame brings every character's mechanical power (W, e.g. the
per-frame power of trainer.biomech from a live skeleton) and the frame's
length; out come the channel weights, with heart rate, rcn, EPOC and
respiration to read.

The state advances as ``predict_motion`` computes offline: power is
gathered into 1 s bins, and at each completed second the metabolic part
takes one step (published formula: the trailing 60 s mean power; or the
model's refit) and EPOC accumulates. The expression inputs use the power
over the trailing second (the current bin plus the part of the last one
still inside the window), so the face follows the body within about half a
second and never looks ahead (offline, each frame sees its own whole second).
Everything is a numpy operation over characters.
"""

from __future__ import annotations

import numpy as np

from exertion.trainer import physiology as phys
from exertion.trainer.metabolic import d_rcn
from exertion.trainer.predict import expression_inputs, model_constants

# what a crowd can feed the expression models
INPUTS = ("work_j", "power_w", "rcn", "epoc", "hr", "vo2", "respiration")


class Crowd:
    """Many characters' faces, frame by frame, as a game calls it.

    Parameters
    ----------
    model : Model
        The expression model (and its metabolic part).
    training_level, age, male, height_cm, weight_kg : float or array_like
        Per character (arrays of one length, or scalars for all).
    expressivity : array_like, optional
        Per-channel gains, for all or per character (shape (n, channels)).
    rcn0 : float
        The starting normalised heart rate (0 = resting).

    Notes
    -----
    ``step(power_w, dt)`` takes each character's mechanical power this frame
    and returns their channel weights (n, channels) in [0, 1]. It is causal:
    the expression uses the trailing second's power, and the metabolic state
    advances once per completed second exactly as ``predict_motion``
    computes it.

    Examples
    --------
    >>> crowd = Crowd(load_default_model(), [3, 8], 30, True, 178, 75)  # doctest: +SKIP
    >>> weights = crowd.step(np.array([120.0, 300.0]), 1 / 60)           # doctest: +SKIP
    """

    def __init__(self, model, training_level, age, male, height_cm, weight_kg,
                 expressivity=None, rcn0: float = 0.05):
        expression_inputs(model, dict.fromkeys(INPUTS))   # refuses a model it cannot feed
        self.model = model
        tl = np.atleast_1d(np.asarray(training_level, dtype=float))
        n = len(tl)
        self.n = n

        def per(v):
            return np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
        age, male, h, w = per(age), per(male).astype(bool), per(height_cm), per(weight_kg)
        meta = model.manifest.get("metabolic") or {}
        ks = [model_constants(model, x) for x in tl]
        self.s = np.array([k.s for k in ks])
        self.c_up = np.array([k.c_up for k in ks])
        self.c_down = np.array([k.c_down for k in ks])
        self.fitted = meta.get("model") == "fitted"
        self.window = max(1, int(round(float(meta.get("step_s", 60.0)))))
        self.hr_max = phys.hr_max_tanaka(age)
        self.vo2max = phys.vo2max_jackson(age, w / (h / 100.0) ** 2, male, tl)
        self.hr_rest = phys.hr_rest_uth(self.hr_max, self.vo2max)
        self.gain = np.ones((n, len(model.channels)))
        if expressivity is not None:
            self.gain[:] = np.asarray(expressivity, dtype=float)
        self.row_step = float(model.manifest.get("provenance", {}).get("row_step_s", 1.0))
        self.rcn = np.full(n, float(rcn0))
        self.epoc = np.zeros(n)
        self.clock = 0.0                      # seconds since the start
        self.bin = np.zeros(n)                # energy gathered in the current second (J)
        self.last_power = np.zeros(n)         # power of the last completed second (W)
        self.ring = np.zeros((n, self.window))  # the trailing seconds' power
        self.seconds = 0

    # -- state -----------------------------------------------------------------
    @property
    def hr(self):
        return self.hr_rest + self.rcn * (self.hr_max - self.hr_rest)

    @property
    def respiration(self):
        return phys.respiration_from_rcn(self.rcn)

    @property
    def vo2(self):
        return phys.vo2_from_rcn(self.rcn, self.vo2max)

    def _second(self, power):
        """One completed second of ``power`` for every character."""
        self.last_power = power
        if self.fitted and self.window == 1:
            w = power
            frac = 1.0
        else:
            self.ring[:, self.seconds % self.window] = power
            have = min(self.seconds + 1, self.window)
            w = self.ring.sum(axis=1) / have
            frac = 1.0 / self.window
        d = d_rcn(w, self.rcn, self.s, self.c_up, self.c_down)
        self.rcn = np.clip(self.rcn + frac * d, 0.0, 1.0)
        self.epoc = phys.epoc_step(self.epoc, self.rcn, 1.0)
        self.seconds += 1

    # -- the per-frame call ----------------------------------------------------------
    def step(self, power_w, dt: float) -> np.ndarray:
        """Advance every character by ``dt`` seconds at ``power_w`` (W, one
        per character); returns the channel weights [characters, channels]."""
        p = np.broadcast_to(np.asarray(power_w, dtype=float), (self.n,))
        t = self.clock
        end = t + dt
        while np.floor(t) < np.floor(end - 1e-12):   # a second boundary inside this frame
            edge = np.floor(t) + 1.0
            self.bin += p * (edge - t)
            self._second(self.bin)
            self.bin = np.zeros(self.n)
            t = edge
        self.bin += p * (end - t)
        self.clock = end
        return self.weights()

    def trailing_power(self) -> np.ndarray:
        """Mean power over the last second."""
        into = self.clock - np.floor(self.clock)
        return self.bin + self.last_power * (1.0 - into)

    def weights(self) -> np.ndarray:
        p = self.trailing_power()
        cols = {"work_j": p * self.row_step, "power_w": p, "rcn": self.rcn, "epoc": self.epoc,
                "hr": self.hr, "vo2": self.vo2, "respiration": self.respiration}
        out = self.model.predict(expression_inputs(self.model, cols))
        W = np.column_stack([out[ch] for ch in self.model.channels])
        return np.clip(W * self.gain, 0.0, 1.0)
