"""Mechanical energy, work and power of a moving body (system.md).

Segments after de Leva 1996 (Table 4, by sex): mass as % of body mass, CM
as % of the segment's length from its first endpoint, radii of gyration.
Inertia: I = m (r L)^2; the two radii across the segment are averaged for
the rotation about axes across it. Carried loads are point masses (hands:
at the hand's CM; back: at the trunk's CM).

Velocities: Savitzky-Golay differentiation (cubic, 0.1 s window) of
positions and of the segment orientation matrices (angular velocity from
R' R^T), which smooths the jitter of marker data without lag.

Work in a step (1 s by default): the thesis's best definition, all segments
with potential, translational and rotational energy, no transfer between
segments or energy forms: W = sum of the positive increments of each
segment's PE, KE_t and KE_r. Power = W / step (and per frame). Research
options: "within" (transfer inside a segment), "between" (transfer between
segments: the increments of the body's total), "com" (whole-body centre of
mass), "hip" (the root only).

Glitch filter: a frame where any segment's centre of mass moves faster than
15 m/s (no human segment does; sprinters' feet peak near 20 m/s only
briefly, hands in throws ~ 25: we use 15 for the trunk and head, 30 for the
limbs) is a tracking error: its energy increments are dropped and counted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exertion.io.atomic import atomic_write_text
from exertion.io.bvh import Motion, MotionError
from exertion.trainer.kinematics import forward_kinematics
from exertion.trainer.skeleton import Skeleton, map_skeleton, point_tracks

G = 9.81

# segment: (first endpoint, second endpoint, mass % m|f, CM % m|f, r_sag, r_trans, r_long m|f)
DE_LEVA = {
    "head": ("head_top", "neck", (6.94, 6.68), (59.76, 58.94), ((36.2, 37.6, 31.2),
                                                                (33.0, 35.9, 31.8))),
    "trunk": ("neck", "hips", (43.46, 42.57), (51.38, 49.64), ((32.8, 30.6, 16.9),
                                                               (30.7, 29.2, 14.7))),
    "upper_arm": ("shoulder", "elbow", (2.71, 2.55), (57.72, 57.54), ((28.5, 26.9, 15.8),
                                                                      (27.8, 26.0, 14.8))),
    "forearm": ("elbow", "wrist", (1.62, 1.38), (45.74, 45.59), ((27.6, 26.5, 12.1),
                                                                (26.1, 25.7, 9.4))),
    "hand": ("wrist", "hand_end", (0.61, 0.56), (79.00, 74.74), ((62.8, 51.3, 40.1),
                                                                 (53.1, 45.4, 33.5))),
    "thigh": ("hip", "knee", (14.16, 14.78), (40.95, 36.12), ((32.9, 32.9, 14.9),
                                                             (36.9, 36.4, 16.2))),
    "shank": ("knee", "ankle", (4.33, 4.81), (44.59, 44.16), ((25.5, 24.9, 10.3),
                                                             (27.1, 26.7, 9.3))),
    "foot": ("ankle", "toe_end", (1.37, 1.29), (44.15, 40.14), ((25.7, 24.5, 12.4),
                                                               (29.9, 27.9, 13.9))),
}
SPEED_LIMIT = {"head": 15.0, "trunk": 15.0}
LIMB_LIMIT = 30.0
METHODS = ("segments", "within", "between", "com", "hip")


@dataclass
class Energies:
    time: np.ndarray                      # s
    pe: dict[str, np.ndarray]             # segment -> (n,)
    ke_t: dict[str, np.ndarray]
    ke_r: dict[str, np.ndarray]
    com: np.ndarray                       # whole-body centre of mass (n, 3)
    hips: np.ndarray                      # the root (hips) point (n, 3)
    mass: float
    scale: float
    glitch: np.ndarray                    # (n,) bool
    notes: list[str] = field(default_factory=list)
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    skeleton: Skeleton | None = None

    def height(self, p: np.ndarray) -> np.ndarray:
        """Height of points (n, 3) along the up axis."""
        return p @ self.up

    def travel(self, every_s: float = 0.5) -> float:
        """The horizontal path of the centre of mass (m), sampled every
        ``every_s`` (a walk there and back counts both ways; sway does not)."""
        h = self.com - np.outer(self.com @ self.up, self.up)
        dt = self.time[1] - self.time[0] if len(self.time) > 1 else 1.0
        step = max(1, int(round(every_s / dt)))
        pts = np.vstack([h[::step], h[-1:]])
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def _savgol(x, dt, window_s=0.1):
    from scipy.signal import savgol_filter

    n = len(x)
    w = max(5, int(round(window_s / dt)) | 1)
    if n <= w:
        w = n - 1 if (n - 1) % 2 == 1 else n - 2
    if w < 5:
        return np.gradient(x, dt, axis=0)
    return savgol_filter(x, w, 3, deriv=1, delta=dt, axis=0)


def segments_of(points: dict) -> list[tuple[str, str, str, str]]:
    """(name, side, a, b) for every segment of the body."""
    out = []
    for seg, (a, b, *_rest) in DE_LEVA.items():
        if seg in ("head", "trunk"):
            out.append((seg, "", a, b))
            continue
        for side in ("l", "r"):
            out.append((seg, side, f"{side}_{a}", f"{side}_{b}"))
    return out


def energies(motion: Motion, height_m: float, weight_kg: float, sex: str,
             loads: dict[str, float] | None = None, mapping_file=None,
             skeleton: Skeleton | None = None) -> Energies:
    if len(motion.frames) < 2:
        raise MotionError(f"{motion.source}: {len(motion.frames)} frame: a motion needs at "
                          "least two frames to move")
    sk = skeleton or map_skeleton(motion, mapping_file)
    points = sk.points
    h_units = sk.height_units
    scale = height_m / h_units if h_units > 0 else 1.0
    needed = {i for kind, i in points.values()} | set(sk.orient.values())
    pos, rot, ends = forward_kinematics(motion, scale=scale, needed=needed)
    tr = point_tracks(points, pos, ends)
    dt = motion.frame_time
    n = len(pos)
    t = np.arange(n) * dt
    up = sk.up_vector
    k = 0 if sex == "male" else 1
    pe, ke_t, ke_r = {}, {}, {}
    glitch = np.zeros(n, bool)
    com = np.zeros((n, 3))
    joint_of = dict(sk.orient)
    segs = []
    for seg, side, a, b in segments_of(points):
        # orientation: the global rotation of the joint at the segment's upper end
        j = joint_of.get(a) if seg not in ("head",) else joint_of.get(b)
        if j is None:
            j = joint_of.get(b, 0)
        c = tr[a] + (DE_LEVA[seg][3][k] / 100.0) * (tr[b] - tr[a])
        segs.append((seg, side, a, b, c, rot[j]))
    # one filter over every segment's centre and rotation: the values of
    # filtering each on its own (the edge frames' polynomial fits agree to
    # rounding), at a 28th of the calls; the live mode runs this every pose
    d = _savgol(np.concatenate([np.concatenate([c, R.reshape(9, n).T], axis=1)
                                for *_, c, R in segs], axis=1), dt) if segs else None
    for i, (seg, side, a, b, c, R) in enumerate(segs):
        _, _, mass_pct, _cm, radii = DE_LEVA[seg]
        m = weight_kg * mass_pct[k] / 100.0
        pa, pb = tr[a], tr[b]
        L = np.linalg.norm(pb - pa, axis=1)
        v = d[:, 12 * i:12 * i + 3]
        speed = np.linalg.norm(v, axis=1)
        limit = SPEED_LIMIT.get(seg, LIMB_LIMIT)
        glitch |= speed > limit
        dR = d[:, 12 * i + 3:12 * i + 12].T.reshape(3, 3, n)

        def Wc(i, k):  # (dR R^T)[i, k]
            return dR[i, 0] * R[k, 0] + dR[i, 1] * R[k, 1] + dR[i, 2] * R[k, 2]
        w = np.stack([Wc(2, 1) - Wc(1, 2), Wc(0, 2) - Wc(2, 0), Wc(1, 0) - Wc(0, 1)],
                     axis=1) / 2
        axis = (pb - pa) / np.maximum(L[:, None], 1e-9)
        w_long = np.sum(w * axis, axis=1)
        w_perp2 = np.maximum(np.sum(w * w, axis=1) - w_long ** 2, 0)
        r_sag, r_trans, r_long = (r / 100.0 for r in radii[k])
        Lm = np.median(L)
        I_perp = m * Lm ** 2 * (r_sag ** 2 + r_trans ** 2) / 2
        I_long = m * (r_long * Lm) ** 2
        name = f"{side}_{seg}" if side else seg
        pe[name] = m * G * (c @ up)
        ke_t[name] = 0.5 * m * speed ** 2
        ke_r[name] = 0.5 * (I_perp * w_perp2 + I_long * w_long ** 2)
        com += m * c
    total = weight_kg
    for where, kg in (loads or {}).items():
        if not kg:
            continue
        if where in ("left", "left_hand"):
            p = tr["l_wrist"] + 0.5 * (tr["l_hand_end"] - tr["l_wrist"])
        elif where in ("right", "right_hand"):
            p = tr["r_wrist"] + 0.5 * (tr["r_hand_end"] - tr["r_wrist"])
        elif where in ("back",):
            p = tr["neck"] + 0.5 * (tr["hips"] - tr["neck"])
        else:
            raise ValueError(f"load place {where!r}: use left, right or back")
        v = _savgol(p, dt)
        pe[f"load_{where}"] = kg * G * (p @ up)
        ke_t[f"load_{where}"] = 0.5 * kg * np.sum(v * v, axis=1)
        ke_r[f"load_{where}"] = np.zeros(n)
        com += kg * p
        total += kg
    com /= sum(weight_kg * DE_LEVA[s][2][k] / 100.0 * (1 if s in ("head", "trunk") else 2)
               for s in DE_LEVA) + sum((loads or {}).values())
    notes = [f"skeleton scaled by {scale:.5f} m per file unit (standing height "
             f"{h_units:.2f} units, {sk.units}, {sk.height_method} -> {height_m:.2f} m; up "
             f"{sk.up_name})"] + list(motion.notes) + list(sk.notes)
    if glitch.any():
        notes.append(f"{int(glitch.sum())} frames with impossible segment speeds (tracking "
                     "glitches): their energy changes are left out")
    return Energies(t, pe, ke_t, ke_r, com, tr["hips"], total, scale, glitch, notes, up, sk)


def work(e: Energies, step_s: float = 1.0, method: str = "segments"):
    """(step start times, work J per step, power W per step, power W per frame)."""
    if method not in METHODS:
        raise ValueError(f"method {method!r}: use one of {', '.join(METHODS)}")
    dt = e.time[1] - e.time[0] if len(e.time) > 1 else 1.0
    names = list(e.pe)
    if method == "segments":
        inc = sum(np.maximum(np.diff(x[n]), 0) for n in names for x in (e.pe, e.ke_t, e.ke_r))
    elif method == "within":
        inc = sum(np.maximum(np.diff(e.pe[n] + e.ke_t[n] + e.ke_r[n]), 0) for n in names)
    elif method == "between":
        total = sum(e.pe[n] + e.ke_t[n] + e.ke_r[n] for n in names)
        inc = np.maximum(np.diff(total), 0)
    else:  # the whole mass at the centre of mass, or at the hips
        c = e.com if method == "com" else e.hips
        v = _savgol(c, dt)
        total = e.mass * G * e.height(c) + 0.5 * e.mass * np.sum(v * v, axis=1)
        inc = np.maximum(np.diff(total), 0)
    inc = np.where(e.glitch[1:] | e.glitch[:-1], 0.0, inc)
    per_frame = np.concatenate([[0.0], inc]) / dt
    steps = max(1, int(np.floor(e.time[-1] / step_s + 1e-9)))
    idx = np.minimum((e.time[1:] / step_s).astype(int), steps - 1)
    w = np.bincount(idx, inc, minlength=steps)[:steps]
    return np.arange(steps) * step_s, w, w / step_s, per_frame


@dataclass
class WorkResult:
    """A motion's work and power with what ``exertion motion`` reports."""

    source: str
    rate_hz: float
    energies: Energies
    method: str
    step_s: float
    time_s: np.ndarray        # step starts
    work_j: np.ndarray        # per step
    power_w: np.ndarray       # per step
    frame_power_w: np.ndarray
    weight_kg: float

    def summary(self, with_steps: bool = False) -> dict:
        e = self.energies
        dist = e.travel()
        out = {"file": self.source, "frames": len(e.time), "rate_hz": round(self.rate_hz, 3),
               "duration_s": round(float(e.time[-1]), 3), "method": self.method,
               "step_s": self.step_s, "scale_m_per_unit": e.scale,
               "up_axis": e.skeleton.up_name if e.skeleton else "+Y",
               "work_j": round(float(self.work_j.sum()), 2),
               "mean_power_w": round(float(self.power_w.mean()), 2),
               "peak_frame_power_w": round(float(self.frame_power_w.max()), 1),
               "distance_m": round(dist, 3),
               "work_j_per_kg_per_m": round(float(self.work_j.sum() / self.weight_kg / dist), 3)
               if dist > 0.5 else None,
               "glitch_frames": int(e.glitch.sum()), "notes": e.notes}
        if with_steps:
            out["per_step"] = {"time_s": self.time_s.tolist(),
                               "work_j": np.round(self.work_j, 3).tolist(),
                               "power_w": np.round(self.power_w, 3).tolist()}
        return out


def motion_work(motion: Motion, height_m: float, weight_kg: float, sex: str, loads=None,
                mapping_file=None, step_s: float = 1.0, method: str = "segments") -> WorkResult:
    e = energies(motion, height_m, weight_kg, sex, loads or None, mapping_file)
    t, w, p, per_frame = work(e, step_s, method)
    return WorkResult(motion.source, motion.rate, e, method, step_s, t, w, p, per_frame,
                      weight_kg)


def write_work_csv(r: WorkResult, path) -> None:
    """The per-step work log (time_s, work_j, power_w) a session's [motion] reads."""
    lines = ["time_s,work_j,power_w"] + [f"{t:.6g},{w:.6g},{p:.6g}" for t, w, p in
                                         zip(r.time_s, r.work_j, r.power_w)]
    atomic_write_text(path, "\n".join(lines) + "\n")
