"""A Session: one recording of one participant, as a folder describes it.

Plain data: what ``session.toml`` says, with paths resolved against the
session folder. Reading, validating and writing it is ``exertion.io``'s job.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from exertion.channels import DEFAULT_CHANNELS, Channel
from exertion.proposal import is_proposal_file

SEXES = ("female", "male")
EXERCISE_KINDS = ("cardio", "strength")
LOAD_PLACES = ("left_hand", "right_hand", "both_hands", "back", "machine")
SYNC_METHODS = ("none", "auto", "manual")


@dataclass
class Participant:
    id: str
    sex: str
    age: float
    height_cm: float
    weight_kg: float
    training_level: float
    resting_metabolism_kcal: float | None = None

    @property
    def bmi(self) -> float:
        return self.weight_kg / (self.height_cm / 100.0) ** 2


@dataclass
class Exercise:
    start_s: float
    end_s: float
    name: str
    kind: str
    load_kg: float = 0.0
    where: str | None = None
    reps: int | None = None

    def contains(self, t: float) -> bool:
        return self.start_s <= t < self.end_s


@dataclass
class Camera:
    """Another camera of the session: its file and where its clock puts the
    main video's moments (its frame for video time t is at t + offset_s)."""
    name: str
    file: Path
    offset_s: float | None = None       # None: not aligned yet (exertion sync --cameras)
    confidence: float | None = None


@dataclass
class Sync:
    """Offset from the video clock to the heart-rate log clock:
    ``log_time = video_time - hr_offset_s`` (the beep's video time)."""

    hr_offset_s: float | None = None
    method: str = "none"
    confidence: float | None = None

    def video_to_log(self, t):
        return t - self.hr_offset_s

    def log_to_video(self, t):
        return t + self.hr_offset_s


@dataclass
class Session:
    """A keyed session: one participant's recording, as a folder.

    Parameters
    ----------
    folder : Path
        The session folder (``session.toml`` and ``annotations/`` live in it).
    participant : Participant
        Who was recorded (age, sex, height, weight, training level).
    video, hr_log : Path or None
        The participant video and the heart-rate log.
    hr_format : str
        The log's format, or ``"auto"`` to detect it from the content.
    exercises : list of Exercise
        What was done when (video clock), with loads.
    sync : Sync
        The log's offset to the video (the beep's video time).
    channels : tuple of Channel
        What annotators key (default: the thesis's four).
    motion, motion_work : Path or None
        A full-body BVH and/or a per-second work log; ``motion_offset_s``
        places the motion's clock on the video's.
    generated : bool
        Made by a program (the samples), not recorded from a person.

    See Also
    --------
    exertion.io.session_file.load_session : read one, every problem named.
    """

    folder: Path
    participant: Participant
    video: Path | None = None
    hr_log: Path | None = None
    hr_format: str = "auto"
    exercises: list[Exercise] = field(default_factory=list)
    sync: Sync = field(default_factory=Sync)
    channels: tuple[Channel, ...] = DEFAULT_CHANNELS
    motion: Path | None = None         # full-body BVH
    motion_work: Path | None = None    # per-second work CSV (exertion motion -o, an ergometer)
    motion_offset_s: float = 0.0       # the motion clock's 0 on the video clock
    cameras: list[Camera] = field(default_factory=list)   # [[media.cameras]]
    avatar_head: Path | None = None    # the head the annotator shows (glTF/GLB/VRM)
    avatar_mapping: Path | None = None  # its channel mapping file (TOML), if not the built-in
    format_version: int = 1
    title: str = ""
    generated: bool = False            # made by a program (samples), not recorded from a person

    @property
    def annotations_dir(self) -> Path:
        return self.folder / "annotations"

    def annotation_path(self, annotator: str) -> Path:
        return self.annotations_dir / f"{annotator}.json"

    def annotators(self) -> list[str]:
        """Whose keys the session holds (proposal layers are nobody's)."""
        if not self.annotations_dir.is_dir():
            return []
        return sorted(p.stem for p in self.annotations_dir.glob("*.json")
                      if not is_proposal_file(p))

    def proposal_layers(self) -> list[str]:
        """The layers ``exertion assist`` wrote (annotations/<layer>.json)."""
        if not self.annotations_dir.is_dir():
            return []
        return sorted(p.stem for p in self.annotations_dir.glob("*.json") if is_proposal_file(p))

    def exercise_at(self, t: float) -> Exercise | None:
        for e in self.exercises:
            if e.contains(t):
                return e
        return None
