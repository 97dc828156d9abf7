"""How a face follows its drive: per channel, a first-order lag that may
rise and relax at different speeds.

The expression models map the body's state to the face it drives, which
can change as fast as the state does; a face rises and relaxes over time
constants. Per channel::

    dy/dt = (u - y) / tau,   tau = rise_s while u > y, else fall_s

solved exactly for a drive held over each step (``y += (u - y)(1 -
exp(-dt / tau))``), so a frame of any length gives the same curve at its
end; a constant of 0 follows the drive at once. The constants are fitted
to keyed sessions (``fit_dynamics``: the lagged drive closest to the keys,
on a grid, per channel) and stored in the model file; a model without them
follows its drive at once. The same step serves offline curves
(``run``), the crowd (``step``, one call per frame for every character)
and the ONNX graph (its ``face`` state).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GRID_S = (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0, 3.0)


def gains(dt, tau) -> np.ndarray:
    """How far a step of ``dt`` moves toward the drive (1 for tau 0)."""
    tau = np.asarray(tau, dtype=float)
    with np.errstate(divide="ignore", over="ignore"):
        return np.where(tau > 0, -np.expm1(-np.asarray(dt, float) / np.where(tau > 0, tau, 1)),
                        1.0)


@dataclass(frozen=True)
class FaceDynamics:
    """Per-channel rise and fall time constants (s); ``fit`` says what they
    were fitted on (empty: not fitted)."""

    rise_s: dict[str, float]
    fall_s: dict[str, float]
    fit: dict = field(default_factory=dict)

    @classmethod
    def instant(cls, channels) -> "FaceDynamics":
        return cls({c: 0.0 for c in channels}, {c: 0.0 for c in channels})

    @classmethod
    def from_manifest(cls, manifest: dict) -> "FaceDynamics":
        """A model file's dynamics (a model written before them: instant)."""
        dyn = manifest.get("dynamics") or {}
        chans = list(manifest.get("channels") or [])
        per = dyn.get("channels") or {}
        rise = {c: float((per.get(c) or {}).get("rise_s", 0.0)) for c in chans}
        fall = {c: float((per.get(c) or {}).get("fall_s", 0.0)) for c in chans}
        return cls(rise, fall, {k: v for k, v in dyn.items() if k != "channels"})

    def to_manifest(self) -> dict:
        return {"channels": {c: {"rise_s": self.rise_s[c], "fall_s": self.fall_s[c]}
                             for c in self.rise_s}, **self.fit}

    def step(self, y: np.ndarray, u: np.ndarray, dt, channels) -> np.ndarray:
        """Faces ``y`` (characters, channels) after ``dt`` s of drive ``u``."""
        rise = np.array([self.rise_s.get(c, 0.0) for c in channels])
        fall = np.array([self.fall_s.get(c, 0.0) for c in channels])
        g = np.where(u > y, gains(dt, rise), gains(dt, fall))
        return y + (u - y) * g

    def run(self, drive: dict[str, np.ndarray], dt: float,
            start: dict[str, float] | None = None) -> dict[str, np.ndarray]:
        """Whole curves from the drive per frame (frames ``dt`` apart), each
        starting at its drive's first value (or ``start``)."""
        out = {}
        for c, u in drive.items():
            out[c] = lag(np.asarray(u, float), dt, self.rise_s.get(c, 0.0),
                         self.fall_s.get(c, 0.0),
                         None if start is None else start.get(c))
        return out


def lag(u: np.ndarray, dt, rise_s: float, fall_s: float, y0=None) -> np.ndarray:
    """One channel's face along its drive ``u`` (dt a number or per step)."""
    if rise_s <= 0 and fall_s <= 0:
        return u.copy()
    dt = np.broadcast_to(np.asarray(dt, float), u.shape)
    g_up, g_down = gains(dt, rise_s).tolist(), gains(dt, fall_s).tolist()
    out = np.empty_like(u)
    y = float(u[0] if y0 is None else y0)
    for i, ui in enumerate(u.tolist()):
        if i or y0 is not None:
            y += (ui - y) * (g_up[i] if ui > y else g_down[i])
        out[i] = y
    return out


def _lag_grid(u: np.ndarray, dt: np.ndarray, up: np.ndarray, down: np.ndarray) -> np.ndarray:
    """The lag of one drive for many (rise, fall) pairs at once: (n, pairs);
    a new run (a session) starts where ``dt`` is NaN."""
    g_up, g_down = gains(dt[:, None], up[None, :]), gains(dt[:, None], down[None, :])
    out = np.empty((len(u), len(up)))
    y = np.full(len(up), u[0])
    for i in range(len(u)):
        if np.isnan(dt[i]):
            y = np.full(len(up), u[i])
        else:
            y = y + (u[i] - y) * np.where(u[i] > y, g_up[i], g_down[i])
        out[i] = y
    return out


def fit_dynamics(drive: dict[str, np.ndarray], target: dict[str, np.ndarray],
                 times: np.ndarray, runs: np.ndarray) -> FaceDynamics:
    """Per channel, the (rise, fall) pair on GRID_S whose lag of the drive
    is closest (least squares) to the keyed target, over rows in time order
    within each run (session and annotator)."""
    times = np.asarray(times, float)
    runs = np.asarray(runs)
    dt = np.diff(times, prepend=np.nan)
    dt[np.r_[True, runs[1:] != runs[:-1]]] = np.nan
    grid = np.array(GRID_S)
    up, down = (a.ravel() for a in np.meshgrid(grid, grid, indexing="ij"))
    rise, fall, err = {}, {}, {}
    for c, u in drive.items():
        y = np.asarray(target[c], float)
        ok = np.isfinite(u) & np.isfinite(y)
        sims = _lag_grid(np.where(ok, u, 0.0), dt, up, down)
        sse = ((sims[ok] - y[ok, None]) ** 2).mean(axis=0)
        best = int(np.argmin(sse))
        rise[c], fall[c] = float(up[best]), float(down[best])
        err[c] = {"rmse_0_100": round(100 * float(np.sqrt(sse[best])), 3),
                  "instant_rmse_0_100": round(100 * float(np.sqrt(sse[0])), 3)}
    step = round(float(np.nanmedian(dt)), 6) if np.isfinite(dt).any() else float("nan")
    return FaceDynamics(rise, fall, {"fitted_on": "the training rows' keyed values against "
                                                  "the fitted model's drive",
                                     "row_step_s": step, "grid_s": list(GRID_S),
                                     "error": err})
