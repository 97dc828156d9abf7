"""Real-time synthesis for many characters at once (a game's per-frame
call): each frame brings every character's mechanical power (W, e.g. the
per-frame power of trainer.biomech from a live skeleton) and the frame's
length; out come the channel weights, with heart rate, rcn, EPOC and
respiration to read.

The state advances frame by frame with ``predict_motion``'s equations: the
metabolic part takes dt / step of the formula's change every frame on the
power over the trailing formula step (60 s published, or the model's
refit), EPOC accumulates, the expression models give the drive, and the
face follows it by the model's rise and fall constants (``dynamics.py``).
The drive's power is the trailing second's (``window_s``): causal, about
half a second behind ``predict_motion``'s centred one; ``window_s=0`` takes
each frame's power as given (a power already smoothed, e.g. predict's),
and then the crowd's curves are predict's. Everything is a numpy
operation over characters.
"""

from __future__ import annotations

import numpy as np

from exertion.trainer import physiology as phys
from exertion.trainer.metabolic import d_rcn
from exertion.trainer.predict import expression_inputs, formula_step, model_constants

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

    window_s : float
        The drive's power: the mean over the trailing ``window_s`` seconds
        (1 s, as offline); 0 uses each frame's power as given.

    Notes
    -----
    ``step(power_w, dt)`` takes each character's mechanical power this frame
    and returns their channel weights (n, channels) in [0, 1]. It is causal,
    and for the same power, frame by frame, it computes what
    ``predict_motion`` computes (with ``window_s=0``).

    Examples
    --------
    >>> crowd = Crowd(load_default_model(), [3, 8], 30, True, 178, 75)  # doctest: +SKIP
    >>> weights = crowd.step(np.array([120.0, 300.0]), 1 / 60)           # doctest: +SKIP
    """

    def __init__(self, model, training_level, age, male, height_cm, weight_kg,
                 expressivity=None, rcn0: float = 0.05, window_s: float = 1.0):
        expression_inputs(model, dict.fromkeys(INPUTS))   # refuses a model it cannot feed
        self.model = model
        tl = np.atleast_1d(np.asarray(training_level, dtype=float))
        n = len(tl)
        self.n = n

        def per(v):
            return np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
        age, male, h, w = per(age), per(male).astype(bool), per(height_cm), per(weight_kg)
        ks = [model_constants(model, x) for x in tl]
        self.s = np.array([k.s for k in ks])
        self.c_up = np.array([k.c_up for k in ks])
        self.c_down = np.array([k.c_down for k in ks])
        self.formula_step = formula_step(model)
        self.hr_max = phys.hr_max_tanaka(age)
        self.vo2max = phys.vo2max_jackson(age, w / (h / 100.0) ** 2, male, tl)
        self.hr_rest = phys.hr_rest_uth(self.hr_max, self.vo2max)
        self.gain = np.ones((n, len(model.channels)))
        if expressivity is not None:
            self.gain[:] = np.asarray(expressivity, dtype=float)
        self.row_step = float(model.manifest.get("provenance", {}).get("row_step_s", 1.0))
        self.dynamics = model.dynamics
        self.window_s = float(window_s)
        self.rcn = np.full(n, float(rcn0))
        self.epoc = np.zeros(n)
        self.face = None                      # the faces shown (n, channels), once started
        self.clock = 0.0                      # seconds since the start
        self.energy = _Trail(n, max(self.formula_step, self.window_s))   # J, with its past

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

    # -- the per-frame call ----------------------------------------------------------
    def step(self, power_w, dt: float) -> np.ndarray:
        """Advance every character by ``dt`` seconds at ``power_w`` (W, one
        per character); returns the channel weights [characters, channels]."""
        p = np.broadcast_to(np.asarray(power_w, dtype=float), (self.n,))
        self.clock += dt
        self.energy.add(self.clock, p * dt)
        power = p if self.window_s <= 0 else self.energy.mean(self.clock, self.window_s)
        # this frame's state (rcn after the frames before it), as predict_motion
        self.epoc = phys.epoc_step(self.epoc, self.rcn, dt)
        drive = self.drive(power)
        self.face = drive if self.face is None else \
            self.dynamics.step(self.face, drive, dt, self.model.channels)
        w = self.energy.mean(self.clock, self.formula_step)
        d = d_rcn(w, self.rcn, self.s, self.c_up, self.c_down)
        self.rcn = np.clip(self.rcn + dt / self.formula_step * d, 0.0, 1.0)
        return self.face

    def drive(self, power) -> np.ndarray:
        """The expression models' weights for this state at ``power``."""
        cols = {"work_j": power * self.row_step, "power_w": power, "rcn": self.rcn,
                "epoc": self.epoc, "hr": self.hr, "vo2": self.vo2,
                "respiration": self.respiration}
        out = self.model.predict(expression_inputs(self.model, cols))
        W = np.column_stack([out[ch] for ch in self.model.channels])
        return np.clip(W * self.gain, 0.0, 1.0)


class _Trail:
    """Every character's energy so far and enough of its past to give the
    mean power over a trailing span: the running total at each frame's end,
    kept while it is inside the longest span asked for (a ring that grows
    when frames are shorter than before)."""

    def __init__(self, n: int, keep_s: float):
        self.keep = keep_s
        self.times = np.zeros(64)
        self.totals = np.zeros((64, n))
        self.head = 1                  # entries used; entry 0: time 0, nothing done
        self.start = 0                 # the oldest entry still needed

    def add(self, now: float, energy: np.ndarray) -> None:
        if self.head == len(self.times):
            keep = self.head - self.start
            if keep * 2 > len(self.times):          # grow, else slide the live part down
                self.times = np.concatenate([self.times, np.zeros(len(self.times))])
                self.totals = np.concatenate([self.totals, np.zeros_like(self.totals)])
            self.times[:keep] = self.times[self.start:self.head]
            self.totals[:keep] = self.totals[self.start:self.head]
            self.head, self.start = keep, 0
        self.times[self.head] = now
        self.totals[self.head] = self.totals[self.head - 1] + energy
        self.head += 1
        while self.start + 1 < self.head and self.times[self.start + 1] <= now - self.keep:
            self.start += 1

    def mean(self, now: float, span: float) -> np.ndarray:
        """Mean power over the last ``span`` s (over all of it before then)."""
        t = self.times[self.start:self.head]
        back = max(now - span, 0.0)
        i = int(np.searchsorted(t, back, side="right")) - 1
        i = min(max(i, 0), len(t) - 1)
        if i + 1 < len(t) and t[i + 1] > t[i]:            # between two frame ends
            f = (back - t[i]) / (t[i + 1] - t[i])
            then = self.totals[self.start + i] * (1 - f) + self.totals[self.start + i + 1] * f
        else:
            then = self.totals[self.start + i]
        return (self.totals[self.head - 1] - then) / max(now - back, 1e-12)
