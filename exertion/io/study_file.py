"""``study.toml``: a study's sessions, annotators and who keys what.

    title = "Treadmill study"
    [[sessions]]
    folder = "P01-cardio"          # relative to the study folder
    [[annotators]]
    name = "alice"
    [[assignments]]
    session = "P01-cardio"
    annotator = "alice"
    kind = "keys"                  # keys: the whole session | poses: a pose set
    pose_set = "poses18"           # kind = "poses" only
    blind = true                   # poses: keyed without seeing other keys (default true)

Every problem is reported at once, each naming ``study.toml`` and the field.
"""

from __future__ import annotations

import difflib
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from exertion.errors import InputError
from exertion.io.poses import POSE_SET_NAME


def _bad_name(name: str) -> str | None:
    """Why ``name`` cannot be an annotator's (it names their files), or None."""
    from exertion.io.annotation_file import check_annotator_name

    try:
        check_annotator_name(name)
        return None
    except InputError as e:
        return str(e)

STUDY_FILE = "study.toml"


@dataclass
class Assignment:
    session: str
    annotator: str
    kind: str = "keys"
    pose_set: str | None = None
    blind: bool = True


@dataclass
class Study:
    folder: Path
    title: str = ""
    sessions: list[str] = field(default_factory=list)      # folder names, in order
    annotators: list[str] = field(default_factory=list)
    assignments: list[Assignment] = field(default_factory=list)

    def session_folder(self, name: str) -> Path:
        return self.folder / name


KEYS = ("title", "generated", "sessions", "annotators", "assignments")


def _unknown_fields(problems: list, prefix: str, table: dict, fields,
                    what: str = "not a field here") -> None:
    """A problem for each key of ``table`` not in ``fields``, with the field
    it was probably meant to be."""
    for k in table:
        if k not in fields:
            near = difflib.get_close_matches(k, fields, n=1)
            problems.append(f"{prefix}{k}: {what}"
                            + (f" (did you mean {near[0]}?)" if near else
                               f" (fields: {', '.join(fields)})"))


def load_study(folder) -> Study:
    folder = Path(folder)
    path = folder / STUDY_FILE
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{folder}: no {STUDY_FILE} (a study folder lists its sessions, "
                         "annotators and assignments there)") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: not valid TOML: {e}") from None
    problems = []
    _unknown_fields(problems, f"{STUDY_FILE}: ", data, KEYS, "not a table or field of a study")

    def table_list(key):
        v = data.get(key, [])
        if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
            problems.append(f"{STUDY_FILE}: {key}: expected [[{key}]] tables")
            return []
        return v

    title = data.get("title", "")
    if not isinstance(title, str):
        problems.append(f"{STUDY_FILE}: title: expected text, got {str(title)[:40]}")
        title = ""
    study = Study(folder, title)
    home = folder.resolve()
    seen: dict = {}
    for i, s in enumerate(table_list("sessions")):
        name = s.get("folder")
        where = f"{STUDY_FILE}: sessions[{i}].folder"
        _unknown_fields(problems, f"{STUDY_FILE}: sessions[{i}].", s, ("folder",))
        if not isinstance(name, str) or not name:
            problems.append(f"{where}: expected a folder name")
        elif Path(name).is_absolute() or ".." in Path(name).parts or \
                not (folder / name).resolve().is_relative_to(home):
            problems.append(f"{where}: {name}: outside the study folder (a study holds its "
                            "sessions: a folder name inside it)")
        elif not (folder / name / "session.toml").is_file():
            problems.append(f"{where}: {name}: no session there")
        elif (real := (folder / name).resolve()) in seen:
            problems.append(f"{where}: {name}: listed twice (also sessions[{seen[real]}])")
        else:
            seen[real] = i
            study.sessions.append(name)
    if not problems and not study.sessions:
        problems.append(f"{STUDY_FILE}: no [[sessions]]: a study lists at least one session "
                        "folder")
    for i, a in enumerate(table_list("annotators")):
        name = a.get("name")
        _unknown_fields(problems, f"{STUDY_FILE}: annotators[{i}].", a, ("name",))
        if not isinstance(name, str) or not name:
            problems.append(f"{STUDY_FILE}: annotators[{i}].name: expected a name")
        elif why := _bad_name(name):
            problems.append(f"{STUDY_FILE}: annotators[{i}].name: {why}")
        elif name in study.annotators:
            problems.append(f"{STUDY_FILE}: annotators[{i}].name: {name!r} listed twice")
        else:
            study.annotators.append(name)
    given = {}
    for i, a in enumerate(table_list("assignments")):
        where = f"{STUDY_FILE}: assignments[{i}]"
        _unknown_fields(problems, f"{where}.", a, ("session", "annotator", "kind",
                                                   "pose_set", "blind"))
        s, who, kind = a.get("session"), a.get("annotator"), a.get("kind", "keys")
        if s not in study.sessions:
            problems.append(f"{where}.session: {s!r} is not one of the study's sessions")
            continue
        if who not in study.annotators:
            problems.append(f"{where}.annotator: {who!r} is not one of the study's annotators")
            continue
        if kind not in ("keys", "poses"):
            problems.append(f"{where}.kind: {kind!r}: expected keys or poses")
            continue
        pose_set = a.get("pose_set")
        if kind == "poses" and not (isinstance(pose_set, str) and POSE_SET_NAME.match(pose_set)):
            problems.append(f"{where}.pose_set: {str(pose_set)[:40]!r}: not a pose set's name "
                            "(letters, digits, '_', '-' or '.'; no folders)")
            continue
        if kind == "poses" and not (isinstance(pose_set, str) and (
                folder / s / "poses" / f"{pose_set}.json").is_file()):
            problems.append(f"{where}.pose_set: {pose_set!r}: no such pose set in {s}")
            continue
        blind = a.get("blind", True)
        if not isinstance(blind, bool):
            problems.append(f"{where}.blind: expected true or false")
            continue
        item = Assignment(s, who, kind, pose_set if kind == "poses" else None, blind)
        same = (item.session, item.annotator, item.kind, item.pose_set)
        if same in given:
            problems.append(f"{where}: the same as assignments[{given[same]}]")
            continue
        given[same] = i
        study.assignments.append(item)
    if problems:
        raise InputError("; ".join(problems[:5]) + (f" (and {len(problems) - 5} more)"
                                                     if len(problems) > 5 else ""))
    return study
