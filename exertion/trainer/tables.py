"""Training tables: one row per time step of a keyed session, inside the
span the heart-rate log and the video share.

Per row: session and participant fields, the exercise, video time, frame,
log time; heart rate and the metabolic values (from the log where it has
them, otherwise derived by the defaults of physiology.md; the metadata says
which); mechanical work and power where they can be estimated; each
channel raw and normalised by the participant's expressivity.

Work and power: from the session's work log or full-body capture where it
has one (trainer.worksource); else, for strength exercises with loads, the
concentric work of lifting the load 0.35 m per rep (W = m g 0.35 per rep,
spread over the set); elsewhere not estimated (NaN), never invented.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exertion.annotation import Annotation
from exertion.errors import InputError
from exertion.session import Session
from exertion.trainer import physiology as phys
from exertion.trainer.worksource import motion_work_log

G = 9.81
LIFT_M = 0.35

UNITS = {
    "video_time_s": "s", "frame": "", "log_time_s": "s", "age": "years", "height_cm": "cm",
    "weight_kg": "kg", "training_level": "0-10", "load_kg": "kg", "hr": "bpm",
    "rcn": "fraction of the heart-rate reserve", "vo2": "ml/kg/min", "epoc": "ml/kg",
    "respiration": "breaths/min", "ventilation": "l/min", "energy": "kcal/min",
    "work_j": "J per step", "power_w": "W",
}

DEFINITIONS = {
    "rcn": "(HR - HR_rest) / (HR_max - HR_rest); HR_max Tanaka 2001 (208 - 0.7 age); "
           "HR_rest from the training level by Jackson 1990 VO2max and Uth 2004",
    "vo2": "log, else Swain & Leutholtz 1997: 3.5 + rcn (VO2max - 3.5), VO2max Jackson 1990",
    "epoc": "log, else a first-order accumulation: dE/dt = 0.9 max(rcn - 0.35, 0)^2 - E/600 s",
    "respiration": "log, else 14 + rcn (45 - 14) breaths/min (thesis; Nicolo 2017 bounds)",
    "ventilation": "log only",
    "energy": "log, else Keytel 2005 (without VO2max)",
    "work_j": "power_w x the row's step where the session has a work log or motion capture "
              "(between-segment work, 1 s steps); else strength exercises with loads: load x "
              "g x 0.35 m per rep over the set; else NaN",
    "power_w": "the motion's power at this time, continuous (each 1 s step's mean is its "
               "power, as synthesis computes it); else work_j / step length",
    "<channel>": "the annotator's curve at this time (0-1)",
    "<channel>_norm": "the channel divided by the annotator's maximum keyed value in the "
                      "session (expressivity, system.md)",
}


@dataclass
class Table:
    columns: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)

    @property
    def rows(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0


def synced_span(session: Session, log, video_duration: float) -> tuple[float, float]:
    if session.sync.hr_offset_s is None:
        raise InputError(f"{session.folder}: not synced (run exertion sync first): the "
                         "heart-rate log cannot be placed on the video")
    t0, t1 = log.span
    a = max(0.0, session.sync.log_to_video(t0))
    b = min(video_duration, session.sync.log_to_video(t1))
    if b <= a:
        raise InputError(f"{session.folder}: the heart-rate log and the video do not overlap "
                         f"(offset {session.sync.hr_offset_s:g} s)")
    return a, b


def build_table(session: Session, annotation: Annotation, log, fps: float, frames: int,
                rate="hr") -> Table:
    video_duration = frames / fps
    a, b = synced_span(session, log, video_duration)
    if rate == "hr":
        t_log = log.hr.times
        t = session.sync.log_to_video(t_log)
        keep = (t >= a) & (t <= b)
        t = t[keep]
    elif rate == "video":
        t = np.arange(int(np.ceil(a * fps)), int(np.floor(b * fps)) + 1) / fps
    else:
        hz = float(rate)
        if hz <= 0:
            raise InputError(f"--rate {rate}: expected hr, video or a positive rate in Hz")
        t = np.arange(np.ceil(a * hz), np.floor(b * hz) + 1) / hz
    if len(t) == 0:
        raise InputError(f"{session.folder}: no time steps in the synced span")
    t_log = session.sync.video_to_log(t)
    p = session.participant
    male = p.sex == "male"
    n = len(t)
    cols: dict[str, np.ndarray] = {
        "session": np.full(n, session.folder.name, dtype=object),
        "participant": np.full(n, p.id, dtype=object),
        "annotator": np.full(n, annotation.annotator, dtype=object),
        "sex": np.full(n, p.sex, dtype=object),
        "age": np.full(n, p.age), "height_cm": np.full(n, p.height_cm),
        "weight_kg": np.full(n, p.weight_kg), "training_level": np.full(n, p.training_level),
    }
    ex_name = np.full(n, "", dtype=object)
    ex_kind = np.full(n, "rest", dtype=object)
    load = np.zeros(n)
    where = np.full(n, "", dtype=object)
    work = np.full(n, np.nan)
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0] if n > 1 else 1.0))
    for e in session.exercises:
        m = (t >= e.start_s) & (t < e.end_s)
        ex_name[m], ex_kind[m], load[m], where[m] = e.name, e.kind, e.load_kg, e.where or ""
        if e.kind == "strength" and e.load_kg and e.reps:
            per_s = e.load_kg * G * LIFT_M * e.reps / (e.end_s - e.start_s)
            work[m] = per_s * dt[m]
    cols.update({"exercise": ex_name, "exercise_kind": ex_kind, "load_kg": load,
                 "load_where": where, "video_time_s": t,
                 "frame": np.round(t * fps).astype(np.int64), "log_time_s": t_log})
    hr = np.interp(t_log, log.hr.times, log.hr.values)
    hr_max = phys.hr_max_tanaka(p.age)
    vo2max = phys.vo2max_jackson(p.age, p.bmi, male, p.training_level)
    hr_rest = phys.hr_rest_uth(hr_max, vo2max)
    rcn = np.clip(phys.rcn_from_hr(hr, hr_rest, hr_max), 0, 1)
    sources = {}

    def from_log(name, derive):
        s = log.extra.get(name)
        if s is not None and len(s.times) and np.isfinite(s.values).any():
            sources[name] = "log"
            return np.interp(t_log, s.times, s.values)
        sources[name] = "derived" if derive is not None else "absent"
        return derive() if derive is not None else np.full(n, np.nan)

    cols["hr"] = hr
    sources["hr"] = "log"
    cols["rcn"] = rcn
    sources["rcn"] = "derived"
    cols["vo2"] = from_log("vo2", lambda: phys.vo2_from_rcn(rcn, vo2max))
    cols["epoc"] = from_log("epoc", lambda: phys.epoc_series(rcn, dt))
    cols["respiration"] = from_log("respiration", lambda: phys.respiration_from_rcn(rcn))
    cols["ventilation"] = from_log("ventilation", None)
    cols["energy"] = from_log("energy", lambda: phys.energy_keytel(hr, p.weight_kg, p.age, male))
    power = work / np.where(dt > 0, dt, np.nan)
    sources["work_j"] = "loads" if np.isfinite(work).any() else "absent"
    wl, how = motion_work_log(session)
    if wl is not None:
        pw = wl.smooth_power_at(t - session.motion_offset_s)   # as synthesis computes it
        have = np.isfinite(pw)
        power[have], work[have] = pw[have], pw[have] * dt[have]
        sources["work_j"] = how + ("" if have.all() else
                                   f"; {100 * (~have).mean():.0f} % of rows outside it")
    sources["power_w"] = sources["work_j"]
    cols["work_j"] = work
    cols["power_w"] = power
    expressivity = {}
    for ch in annotation.channels:
        tr = annotation.tracks[ch.id]
        v = tr.sample(t)
        top = float(tr.values.max()) if len(tr) else float("nan")
        expressivity[ch.id] = top
        cols[ch.id] = v
        cols[f"{ch.id}_norm"] = v / top if top and np.isfinite(top) and top > 0 else \
            np.full(n, np.nan)
    meta = {
        "session": session.folder.name, "annotator": annotation.annotator,
        "generated": session.generated,
        "rate": rate, "span_video_s": [a, b], "sync": {"hr_offset_s": session.sync.hr_offset_s,
                                                       "method": session.sync.method},
        "hr_rest_bpm": round(hr_rest, 2), "hr_max_bpm": round(hr_max, 2),
        "vo2max_ml_kg_min": round(vo2max, 2), "expressivity": expressivity,
        "sources": sources, "heart_rate_log": log.format,
    }
    return Table(cols, meta)


def concat(tables: list[Table]) -> Table:
    keys = list(tables[0].columns)
    for tb in tables[1:]:
        if list(tb.columns) != keys:
            raise InputError("the sessions declare different channels: export them apart")
    cols = {k: np.concatenate([tb.columns[k] for tb in tables]) for k in keys}
    return Table(cols, {"parts": [tb.meta for tb in tables], "units": UNITS,
                        "definitions": DEFINITIONS})
