"""Mechanical power frame by frame from a live skeleton.

The offline biomechanics (``biomech.energies``: de Leva segments, their
potential, translational and rotational energy) run on a trailing window
of the poses received. Power is read half a derivative filter (0.05 s)
before the window's end, where the filter sees as many frames on each side
as offline: only past frames are used (causal), and the values are the
offline ones, 50 ms late. At the very end, where the filter would have to
extrapolate, the rectified energy changes doubled the power.
The power is what ``predict`` feeds the metabolic model (the "between"
method: the whole body's energy rises, not each segment's), so a live
performer drives the face as a recorded one would.
"""

from __future__ import annotations

import numpy as np

from exertion.io.vmc_in import poses_to_motion
from exertion.trainer.biomech import energies
from exertion.trainer.skeleton import map_skeleton

WINDOW_S = 0.25         # long enough for the 0.1 s derivative filters, short to compute
LAG_S = 0.05            # half of those filters: where they are centred (see above)


class LivePower:
    def __init__(self, height_m: float, weight_kg: float, sex: str, loads=None,
                 window_s: float = WINDOW_S):
        self.height_m, self.weight_kg, self.sex = height_m, weight_kg, sex
        self.loads = loads or None
        self.window_s = window_s
        self.poses: list = []
        self.skeleton = None
        self.bones: set[str] = set()     # the skeleton's bones, fixed by the first poses
        self.notes: list[str] = []
        # the derivative filters' module takes half a second to import: here,
        # before the performer starts, not on the first pose (which it would delay)
        import scipy.signal  # noqa: F401

    def push(self, pose) -> tuple[float, float]:
        """(power W at this pose, seconds since the previous pose)."""
        if self.skeleton is not None:
            # the skeleton is fixed by the first poses: a bone that first
            # appears later is left out (it would change the joints mid-stream)
            pose.bones = {b: v for b, v in pose.bones.items() if b in self.bones}
            if not all(b in pose.bones for b in self.bones):
                return 0.0, 0.0              # a pose missing a bone of the skeleton: skipped
        self.poses.append(pose)
        t = np.array([p.time for p in self.poses])
        while len(self.poses) > 8 and t[-1] - t[1] >= self.window_s:
            self.poses.pop(0)
            t = t[1:]
        dt = float(t[-1] - t[-2]) if len(t) > 1 else 0.0
        if len(self.poses) < 6 or dt <= 0:
            return 0.0, max(dt, 0.0)
        step = float(np.median(np.diff(t)))
        motion = poses_to_motion(self.poses, step, "vmc performer")
        if self.skeleton is None:
            self.skeleton = map_skeleton(motion)
            self.notes = list(self.skeleton.notes)
            self.bones = {j.name for j in motion.joints}
            for p in self.poses:             # the window's poses hold the same bones
                p.bones = {b: v for b, v in p.bones.items() if b in self.bones}
        e = energies(motion, self.height_m, self.weight_kg, self.sex, self.loads,
                     skeleton=self.skeleton)
        total = sum(e.pe[n] + e.ke_t[n] + e.ke_r[n] for n in e.pe)
        lag = min(max(5, int(round(0.1 / step)) | 1) // 2, len(total) - 2)
        a, b = len(total) - 2 - lag, len(total) - 1 - lag
        if e.glitch[a] or e.glitch[b]:
            return 0.0, dt
        return max(float(total[b] - total[a]), 0.0) / step, dt
