"""Where a session's mechanical work comes from: its work log, else its
full-body capture (between-segment work in 1 s steps, the metabolic
default, with the loads its exercises carry), else nothing."""

from __future__ import annotations


from exertion.io.bvh import read_bvh
from exertion.io.worklog import WorkLog, read_work_log
from exertion.session import Session
from exertion.trainer.biomech import energies, work
from exertion.trainer.metabolic import WORK_METHOD

STEP_S = 1.0
# exercise load places -> the biomechanics' point masses (kg share)
_PLACES = {"left_hand": {"left": 1.0}, "right_hand": {"right": 1.0},
           "both_hands": {"left": 0.5, "right": 0.5}, "back": {"back": 1.0}}


def motion_work_log(session: Session, mapping_file=None) -> tuple[WorkLog | None, str]:
    """(work log on the motion clock, how it was obtained) or (None, reason)."""
    if session.motion_work is not None:
        return read_work_log(session.motion_work), f"work log {session.motion_work.name}"
    if session.motion is None:
        return None, "no motion"
    return bvh_work_log(session, mapping_file), \
        f"motion capture {session.motion.name} (between-segment work, {STEP_S:g} s steps)"


def bvh_work_log(session: Session, mapping_file=None) -> WorkLog:
    p = session.participant
    m = read_bvh(session.motion)
    configs: dict[tuple, list] = {(): []}
    for e in session.exercises:
        share = _PLACES.get(e.where or "", {})
        if e.load_kg and share:
            key = tuple(sorted((k, e.load_kg * v) for k, v in share.items()))
            configs.setdefault(key, []).append(e)
    times = power = None
    for key, exercises in configs.items():
        en = energies(m, p.height_cm / 100, p.weight_kg, p.sex, dict(key) or None, mapping_file)
        t, _, pw, _ = work(en, STEP_S, WORK_METHOD)
        if times is None:
            times, power = t, pw.copy()
            continue
        tv = t + session.motion_offset_s
        for e in exercises:
            sel = (tv >= e.start_s) & (tv < e.end_s)
            power[sel] = pw[sel]
    return WorkLog(times, power * STEP_S, power, str(session.motion))
