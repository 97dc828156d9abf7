"""Exporting keyed sessions as training tables: whose keys, and the rows.

Training data come from full keyings: without a named annotator, an
annotator who keyed only a pose set (an agreement check) is left out, and
the caller is told so.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from exertion.errors import InputError
from exertion.io.hr import read_hr_log
from exertion.io.inspect import video_info
from exertion.io.poses import pose_only, pose_sets, raters
from exertion.io.session_file import load_session
from exertion.io.store import current_keys
from exertion.trainer.tables import Table, build_table, concat


@dataclass
class ExportPlan:
    """The (session, annotator) pairs to export, and what the user should hear."""

    jobs: list = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    videos: dict = field(default_factory=dict)    # session folder -> VideoInfo, read once

    def video(self, session):
        """The session video's facts, indexed once for planning and export."""
        if session.folder not in self.videos:
            self.videos[session.folder] = video_info(session)
        return self.videos[session.folder]


def plan_export(folders, annotator: str | None = None, all_annotators: bool = False) \
        -> ExportPlan:
    plan = ExportPlan()
    for folder in folders:
        s = load_session(folder)
        names = s.annotators()
        if annotator:
            if annotator not in names:
                rated = [p for p in pose_sets(s) if annotator in raters(s, p)]
                if rated:
                    raise InputError(f"{folder}: {annotator!r} has only blind ratings of pose "
                                     f"set {rated[0]!r}: they are for agreement (exertion "
                                     "agree); a training table takes a full keying")
                raise InputError(f"{folder}: no annotations by {annotator!r} "
                                 f"(annotators: {', '.join(names) or 'none'})")
            names = [annotator]
        elif not all_annotators and len(names) > 1:
            fps = plan.video(s).fps if s.video else None
            full = [n for n in names if not pose_only(s, current_keys(s, n, fps).annotation)]
            if not full:
                raise InputError(f"{folder}: every annotator ({', '.join(names)}) keyed only "
                                 "poses: choose with --annotator, or --all-annotators")
            if len(full) < len(names):
                plan.notes.append(f"{folder}: exporting {', '.join(full)} (pose-set keyings "
                                  f"{', '.join(n for n in names if n not in full)} left out)")
            names = full
        if not names:
            raise InputError(f"{folder}: no annotations to export")
        if s.hr_log is None or s.video is None:
            raise InputError(f"{folder}: a training table needs a video and a heart-rate log")
        plan.jobs += [(s, n) for n in names]
    return plan


def export_tables(plan: ExportPlan, rate="hr", progress=None) -> tuple[Table, list[Table]]:
    """The rows of every planned (session, annotator), one table each and all
    together. Unsaved journal edits are included (and named in the notes)."""
    tables, logs = [], {}
    for s, name in plan.jobs:
        if s.folder not in logs:
            logs[s.folder] = read_hr_log(s.hr_log, s.hr_format)
        log, v = logs[s.folder], plan.video(s)
        keys = current_keys(s, name, v.fps)
        if keys.journal_edits:
            plan.notes.append(f"{s.folder}: {name}: {keys.journal_edits} edit"
                              f"{'s' if keys.journal_edits != 1 else ''} in the journal not "
                              "yet saved: included")
        tables.append(build_table(s, keys.annotation, log, v.fps, v.frame_count, rate))
        if progress:
            progress()
    return concat(tables), tables
