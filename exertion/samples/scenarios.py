"""The sample sessions: who, what exercises, how hard, when the beep sounds."""

from __future__ import annotations

from dataclasses import dataclass, field

from exertion.session import Exercise, Participant


@dataclass(frozen=True)
class Phase:
    """A span of constant intent: intensity 0 (rest) .. 1 (maximal)."""

    start_s: float
    end_s: float
    intensity: float
    rep_period_s: float | None = None  # strength: one rep every this many s


@dataclass(frozen=True)
class Scenario:
    name: str
    title: str
    participant: Participant
    duration_s: float
    exercises: tuple[Exercise, ...]
    phases: tuple[Phase, ...]
    beep_s: float
    beep_hz: float
    seed: int
    start: str  # wall-clock start of the HR log, dd.mm.yyyy hh:mm.ss
    identity: dict = field(default_factory=dict)  # the participant head's looks


CARDIO = Scenario(
    name="cardio",
    title="Treadmill ramp and recovery (generated sample)",
    participant=Participant("S01", "female", 27, 167, 60.5, 6, 1380),
    duration_s=180.0,
    exercises=(
        Exercise(5, 45, "treadmill walk 5 km/h", "cardio"),
        Exercise(45, 125, "treadmill run 10 km/h", "cardio"),
        Exercise(125, 180, "recovery (standing)", "cardio"),
    ),
    phases=(Phase(0, 5, 0.0), Phase(5, 45, 0.3), Phase(45, 85, 0.7), Phase(85, 125, 0.9),
            Phase(125, 180, 0.0)),
    beep_s=3.217,
    beep_hz=4000.0,
    seed=101,
    start="14.03.2012 10:02.11",
    identity={"skin": (0.80, 0.62, 0.52), "jaw_width": 0.94, "face_length": 1.06,
              "brow_height": 1.03, "eye_size": 1.05, "hair": (0.55, 0.42, 0.25),
              "iris": (0.30, 0.45, 0.30), "shirt": (0.10, 0.50, 0.50), "hair_line": 0.72},
)

STRENGTH = Scenario(
    name="strength",
    title="Dumbbell curls: three sets with rests (generated sample)",
    participant=Participant("S02", "male", 34, 181, 82.0, 4, 1790),
    duration_s=120.0,
    exercises=(
        Exercise(8, 30, "biceps curls, set 1", "strength", 8.0, "both_hands", 10),
        Exercise(50, 72, "biceps curls, set 2", "strength", 10.0, "both_hands", 10),
        Exercise(92, 114, "biceps curls, set 3", "strength", 12.0, "both_hands", 8),
    ),
    phases=(Phase(0, 8, 0.0), Phase(8, 30, 0.75, 2.2), Phase(30, 50, 0.0),
            Phase(50, 72, 0.85, 2.2), Phase(72, 92, 0.0), Phase(92, 114, 1.0, 2.75),
            Phase(114, 120, 0.0)),
    beep_s=2.604,
    beep_hz=3150.0,
    seed=202,
    start="21.03.2012 16:40.05",
    identity={"skin": (0.55, 0.40, 0.30), "jaw_width": 1.08, "face_length": 0.97,
              "brow_height": 0.97, "eye_size": 0.95, "hair": (0.08, 0.07, 0.06),
              "iris": (0.28, 0.18, 0.10), "shirt": (0.62, 0.18, 0.18), "hair_line": 0.85,
              "lips": (0.55, 0.30, 0.30)},
)

SCENARIOS = {s.name: s for s in (CARDIO, STRENGTH)}
