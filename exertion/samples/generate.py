"""Write a sample session folder from a Scenario."""

from __future__ import annotations

import json
import shutil
from datetime import datetime
from pathlib import Path

import numpy as np

from exertion.io.atomic import atomic_write_text
from exertion.io.hr.sdf import write_sdf
from exertion.io.session_file import write_session
from exertion.samples.effort import FPS, Truth, simulate
from exertion.samples.scenarios import SCENARIOS, Scenario
from exertion.session import Session, Sync
from exertion.trainer import physiology as phys


def _rr_intervals(t_log: np.ndarray, hr: np.ndarray, rng) -> np.ndarray:
    """Beat-to-beat intervals (ms) for a heart-rate curve, with normal
    variability."""
    beats, t = [], 0.0
    end = t_log[-1]
    while t < end:
        bpm = float(np.interp(t, t_log, hr))
        rr = 60.0 / bpm * (1 + rng.normal(0, 0.015))
        beats.append(rr * 1000.0)
        t += rr
    return np.round(np.asarray(beats))


def write_hr_log(sc: Scenario, truth: Truth, path: Path) -> None:
    """The monitor's log: it starts at the beep, points every 2 s."""
    rng = np.random.default_rng(sc.seed + 1)
    p = sc.participant
    male = p.sex == "male"
    t_log = np.arange(0, sc.duration_s - sc.beep_s, 2.0)
    t_video = t_log + sc.beep_s
    hr = np.interp(t_video, truth.t_s, truth.hr_s)
    rcn = np.interp(t_video, truth.t_s, truth.rcn_s)
    resp = phys.respiration_from_rcn(rcn) + rng.normal(0, 0.8, len(t_log))
    vo2 = phys.vo2_from_rcn(rcn, truth.vo2max)
    extra = {
        "epoc": np.interp(t_video, truth.t_s, truth.epoc_s),
        "respiration": np.round(resp),
        "ventilation": np.round(8 + rcn * 80),
        "vo2": np.round(vo2, 1),
        "energy": phys.energy_keytel(hr, p.weight_kg, p.age, male),
    }
    start = datetime.strptime(sc.start, "%d.%m.%Y %H:%M.%S")
    rr = _rr_intervals(t_log, hr, rng)
    header = {"PERSONAL_GENDER": "1" if male else "0",
              "PERSONAL_LENGTH": f"{p.height_cm:.0f}", "PERSONAL_WEIGHT": f"{p.weight_kg:.0f}",
              "PERSONAL_ACTIVITYCLASS": f"{p.training_level:g}",
              "PERSONAL_MAXHR": f"{truth.hr_max:.0f}",
              "PERSONAL_YEAROFBIRTH": f"{start.year - int(p.age)}",
              "GENERATED_BY": "exertion.samples"}
    write_sdf(path, start, t_log, np.round(hr), extra, rr, header, interval=2)


def write_truth(sc: Scenario, truth: Truth, path: Path) -> None:
    data = {
        "generated": True,
        "note": "Ground truth of a generated sample session: tests and benchmarks compare "
                "against it; the annotator never reads it.",
        "beep": {"video_time_s": sc.beep_s, "frequency_hz": sc.beep_hz},
        "hr_offset_s": sc.beep_s,
        "frame_rate": FPS,
        "hr_rest": round(truth.hr_rest, 2), "hr_max": round(truth.hr_max, 2),
        "vo2max": round(truth.vo2max, 2),
        "per_second": {"t": truth.t_s.tolist(),
                       "intensity": np.round(truth.intensity_s, 4).tolist(),
                       "rcn": np.round(truth.rcn_s, 5).tolist(),
                       "hr": np.round(truth.hr_s, 2).tolist(),
                       "fatigue": np.round(truth.fatigue_s, 5).tolist()},
        "curves": {ch: np.round(v, 4).tolist() for ch, v in truth.curves.items()},
    }
    atomic_write_text(path, json.dumps(data, separators=(",", ":")) + "\n")


def write_work_log(sc: Scenario, path: Path) -> None:
    """The session's motion work as `exertion motion -o` writes it (1 s steps):
    the between-segment power a motion capture of the scenario would give."""
    from exertion.samples.motionwork import scenario_power

    power = scenario_power(sc)
    lines = ["# generated: between-segment power of a procedural motion of this scenario",
             "time_s,work_j,power_w"]
    lines += [f"{t},{w:.3f},{w:.3f}" for t, w in enumerate(power)]
    atomic_write_text(path, "\n".join(lines) + "\n")


def generate(sc: Scenario, out: Path, video: bool = True) -> Path:
    folder = Path(out) / sc.name
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    truth = simulate(sc)
    write_hr_log(sc, truth, folder / "hr.sdf")
    write_truth(sc, truth, folder / "truth.json")
    write_work_log(sc, folder / "work.csv")
    video_path = None
    if video:
        from exertion.samples.video import write_participant_video

        video_path = folder / "video.mp4"
        write_participant_video(sc, truth, video_path)
    session = Session(folder=folder, participant=sc.participant, video=video_path,
                      hr_log=folder / "hr.sdf", hr_format="auto", exercises=list(sc.exercises),
                      sync=Sync(), title=sc.title, generated=True, motion_work=folder / "work.csv")
    write_session(session)
    from exertion.samples.annotators import add_annotations

    add_annotations(folder, sc, truth)
    return folder


def generate_all(out: Path, video: bool = True) -> list[Path]:
    return [generate(sc, out, video) for sc in SCENARIOS.values()]
