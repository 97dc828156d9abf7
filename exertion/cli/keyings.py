"""``export``, ``poses`` and ``agree``: what annotators keyed, as training
tables, pose sets and agreement."""

from __future__ import annotations

import sys
from pathlib import Path

import click
from tqdm import tqdm

from exertion.analysis.agreement import session_agreement
from exertion.analysis.poses import pick_poses, session_effort
from exertion.analysis.report import write_report
from exertion.cli.params import OutputPath, fmt_s, to_json
from exertion.errors import InputError
from exertion.io.guard import check_output
from exertion.io.hr import read_hr_log
from exertion.io.inspect import video_info
from exertion.io.poses import check_pose_set_name, save_pose_set
from exertion.io.session_file import load_session
from exertion.io.tables import FORMATS, format_for, write_table
from exertion.trainer.export import export_tables, plan_export

SESSION = click.Path(file_okay=False)


def _rate(text: str) -> str:
    """``hr``, ``video`` or a rate in Hz (finite, 0.01-1000)."""
    if text in ("hr", "video"):
        return text
    try:
        hz = float(text)
    except ValueError:
        hz = float("nan")
    if not (0.01 <= hz <= 1000):
        raise click.BadParameter(f"{text}: expected hr, video or a rate in Hz (0.01 to 1000)",
                                 param_hint="--rate")
    return text


@click.command()
@click.argument("sessions", nargs=-1, required=False, type=SESSION)
@click.option("--study", "study_dir", type=click.Path(file_okay=False),
              help="Every session of a study folder (study.toml) instead of SESSIONS.")
@click.option("-o", "--output", required=True, type=OutputPath())
@click.option("--format", "fmt", type=click.Choice(FORMATS), help="Default: from the file ending.")
@click.option("--rate", default="hr", show_default=True,
              help="Time steps: hr (the log's samples), video (every frame) or a rate in Hz.")
@click.option("--annotator", help="Whose keys (default: the session's only annotator).")
@click.option("--all-annotators", is_flag=True, help="One set of rows per annotator.")
def export(sessions, study_dir, output, fmt, rate, annotator, all_annotators):
    """Write training tables: one row per time step per session, inside the
    span the heart-rate log and the video share (unsaved journal edits
    included)."""
    sessions = _study_sessions(sessions, study_dir)
    rate = _rate(rate)
    folders = [load_session(f, check_files=False) for f in sessions]
    check_output(output, sessions=folders)
    fmt = format_for(Path(output), fmt)
    if fmt == "csv":
        check_output(output + ".json", sessions=folders, what="-o's sidecar")
    plan = plan_export(sessions, annotator, all_annotators)
    with tqdm(total=len(plan.jobs), desc="export", unit="annotation", file=sys.stderr,
              disable=len(plan.jobs) < 3) as bar:
        table, parts = export_tables(plan, rate, bar.update)
    for note in plan.notes:
        click.echo(note, err=True)
    written = write_table(table, output, fmt)
    click.echo(f"{output}: {table.rows} rows from {len(parts)} annotation"
               f"{'s' if len(parts) != 1 else ''}"
               + (f" (+ {written[1].name})" if len(written) > 1 else ""))


@click.command()
@click.argument("session", type=SESSION)
@click.option("--count", default=18, show_default=True, type=click.IntRange(1, 1000))
@click.option("--name", default="poses", show_default=True, help="The pose set's name.")
def poses(session, count, name):
    """Pick representative poses (spread over time, exercises and effort)
    and store them in the session for blind keying (annotate --poses NAME)."""
    try:
        check_pose_set_name(name)
    except InputError as e:
        raise click.BadParameter(str(e), param_hint="--name") from None
    s = load_session(session)
    if s.video is None:
        raise InputError(f"{session}: session.toml has no [media] video to pick poses in")
    v = video_info(s)
    effort = None
    if s.hr_log is not None and s.sync.hr_offset_s is not None:
        effort = session_effort(s, read_hr_log(s.hr_log, s.hr_format), v.duration_s)
    chosen = pick_poses(s, v.fps, v.duration_s, count, effort)
    path = save_pose_set(s, name, chosen, "strata by exercise, farthest points in "
                         "(time, effort)" if effort else "strata by exercise, spread in time")
    click.echo(f"{path}: {len(chosen)} poses")
    for t, stratum, e in chosen:
        click.echo(f"  {fmt_s(t)}  {stratum}" + (f"  effort {e:.2f}" if effort else ""))


def _study_sessions(sessions, study_dir):
    if study_dir:
        if sessions:
            raise click.UsageError("give SESSIONS or --study, not both")
        from exertion.io.study_file import load_study

        study = load_study(study_dir)
        return tuple(str(study.session_folder(n)) for n in study.sessions)
    if not sessions:
        raise click.UsageError("give one or more SESSIONS (or --study DIR)")
    return sessions


def _channel_rows(ag) -> None:
    for ch, r in ag.rows.items():
        if ch != "overall":
            click.echo(f"  {ch:15s} {r['mad_pct']:5.1f} %   ICC(2,1) {r['icc2_1']:.2f}   "
                       f"ICC(3,k) {r['icc3_k']:.2f}   alpha {r['alpha_interval']:.2f}")


def _agree_study(study_dir, output, as_json):
    from exertion.analysis.study import study_agreement
    from exertion.io.atomic import atomic_write_text
    from exertion.io.study_file import load_study

    study = load_study(study_dir)
    out = check_output(output, folder=True, marker="agreement.json")
    out.mkdir(parents=True, exist_ok=True)
    ag = study_agreement(study)
    summary = {"study": str(study.folder), "annotators": ag.annotators,
               "poses": len(ag.poses), "rows": ag.rows}
    atomic_write_text(out / "agreement.json", to_json(summary))
    if as_json:
        click.echo(to_json(summary))
        return
    o = ag.rows["overall"]
    click.echo(f"{study.folder}: {len(ag.annotators)} annotators, {len(ag.poses)} poses over "
               f"{len(study.sessions)} sessions: mean |difference| {o['mad_pct']:.1f} %, "
               f"ICC(2,1) {o['icc2_1']:.2f}, alpha {o['alpha_interval']:.2f}")
    _channel_rows(ag)
    click.echo(f"written: {out / 'agreement.json'}")


@click.command()
@click.argument("session", type=SESSION, required=False)
@click.option("--study", "study_dir", type=click.Path(file_okay=False),
              help="A study folder: ICC per channel over all its pose sets.")
@click.option("--poses", "pose_name", default=None, help="Pose set (default: the only one).")
@click.option("-o", "--output", required=True,
              type=OutputPath(folder=True, marker="agreement.json"))
@click.option("--json", "as_json", is_flag=True)
def agree(session, study_dir, pose_name, output, as_json):
    """Inter-annotator agreement on a pose set: mean |difference| (% of range),
    ICC(2,1), ICC(3,k), Krippendorff's alpha, Bland-Altman plots, an HTML report."""
    if study_dir:
        if session:
            raise click.UsageError("give a SESSION or --study, not both")
        return _agree_study(study_dir, output, as_json)
    if not session:
        raise click.UsageError("give a SESSION (or --study DIR)")
    s = load_session(session)
    out = check_output(output, sessions=[s], folder=True)
    ag, pose_name = session_agreement(s, pose_name)
    summary = write_report(ag, s, pose_name, out)
    if as_json:
        click.echo(to_json(summary))
        return
    o = ag.rows["overall"]
    click.echo(f"{len(ag.annotators)} annotators, {len(ag.poses)} poses: mean |difference| "
               f"{o['mad_pct']:.1f} % of the range, ICC(2,1) {o['icc2_1']:.2f}, "
               f"alpha {o['alpha_interval']:.2f}")
    _channel_rows(ag)
    click.echo(f"report: {out / 'report.html'}")


COMMANDS = [export, poses, agree]
