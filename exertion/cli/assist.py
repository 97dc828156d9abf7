"""``assist``: blend-shape proposals from the participant's face, stored as a
proposal layer that annotators accept and correct in the annotator."""

from __future__ import annotations

import csv
import io
import sys

import click
import numpy as np
from tqdm import tqdm

from exertion.cli.params import Number, OutputPath
from exertion.errors import ExertionError, InputError
from exertion.io.atomic import atomic_write_text
from exertion.io.guard import check_output
from exertion.io.session_file import load_session

SESSION = click.Path(file_okay=False)


def _channels(text: str | None, session) -> list[str]:
    from exertion.assist.propose import CHANNEL_MEASURES

    known = [c.id for c in session.channels if c.id in CHANNEL_MEASURES]
    if not text:
        return known
    wanted = [c.strip() for c in text.split(",") if c.strip()]
    bad = [c for c in wanted if c not in known]
    if bad:
        raise click.BadParameter(f"{', '.join(bad)}: assist proposes {', '.join(known)}",
                                 param_hint="--channels")
    return wanted


@click.command()
@click.argument("session", type=SESSION, required=False)
@click.option("--study", "study_dir", type=click.Path(file_okay=False), default=None,
              help="Propose for every session of the study that has no layer yet (resumable).")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
              help="Track the videos' chunks on a Dask cluster (workers see the same paths).")
@click.option("--calibrate", "annotator", default=None, metavar="ANNOTATOR",
              help="Fit the proposals to this annotator's keys (every face measure; refit by "
                   "running it again, or Ctrl+R in the annotator).")
@click.option("--calibrate-span", "span", type=(Number(0, None, "s"), Number(0, None, "s")),
              default=None, metavar="START END",
              help="Calibrate on the keys in this span only (seconds; default: all of them).")
@click.option("--channels", default=None, help="Comma-separated (default: all it can measure).")
@click.option("--layer", default=None,
              help="The layer's name: annotations/NAME.json (default assist, or "
                   "assist-ANNOTATOR when calibrated).")
@click.option("-o", "--output", type=OutputPath((".csv",)), default=None,
              help="Also write the per-frame proposals (time, frame, one column per channel).")
@click.option("--peak-percentile", default=99.0, show_default=True,
              type=Number(50, 100, "%"), help="The session's share that is full intensity.")
@click.option("--smooth", "smooth_s", default=0.2, show_default=True,
              type=Number(0, 2, "s"), help="Smoothing (Gaussian sigma, s).")
def assist(session, study_dir, scheduler, annotator, span, channels, layer, output,
           peak_percentile, smooth_s):
    """Propose keys from the participant's face (a face-landmark model inside
    the [assist] extra): mouth aperture and width, eye aperture (blinks
    rejected) and brow height, pose-corrected and normalised by the
    inter-ocular distance, scaled per participant, smoothed and thinned to
    keys; or, with --calibrate, every measure fitted to an annotator's own
    keys. The landmarks are kept (assist/landmarks.npz): a refit takes
    seconds. Stored as a proposal layer; accept it in the annotator (T)."""
    from exertion.assist.landmarks import load_model
    from exertion.assist.propose import Settings

    if (session is None) == (study_dir is None):
        raise click.UsageError("give a SESSION folder or --study DIR (one of them)")
    if study_dir is not None and (annotator or output or span):
        raise click.UsageError("--study proposes for whole sessions: --calibrate, "
                               "--calibrate-span and -o take one SESSION")
    if span is not None and annotator is None:
        raise click.BadParameter("needs --calibrate ANNOTATOR", param_hint="--calibrate-span")
    if span is not None and span[1] <= span[0]:
        raise click.BadParameter(f"{span[0]:g} {span[1]:g}: the end must come after the start",
                                 param_hint="--calibrate-span")
    layer = layer or (f"assist-{annotator}" if annotator else "assist")
    _check_layer_name(layer)
    settings = Settings(smooth_s=smooth_s, peak_percentile=peak_percentile)
    if scheduler:
        from exertion.io.cluster import check_scheduler

        check_scheduler(scheduler)     # before the long pass: a bad address is one line
    if study_dir is not None:
        _study(study_dir, channels, layer, settings, scheduler)
        return
    s = load_session(session)
    if s.video is None:
        raise InputError(f"{session}: session.toml has no [media] video to measure the face in")
    chans = _channels(channels, s)
    ann = _annotation(s, annotator) if annotator else None
    path = s.annotation_path(layer)
    _check_layer_file(path)          # before the long pass, not after it
    if output is not None:
        check_output(output, sessions=[s])
    load_model()            # installed and loading, said before a long pass
    made, job = _propose_session(s, chans, layer, settings, scheduler, ann, span)
    _report(path, made, job.frames)
    if output is not None:
        write_frames(output, made.proposals)
        click.echo(f"{output}: {job.frames} frames")


def _check_layer_name(layer):
    from exertion.io.annotation_file import check_annotator_name

    try:
        check_annotator_name(layer)
    except InputError as e:
        raise click.BadParameter(str(e).replace("annotator name", "layer name"),
                                 param_hint="--layer") from None


def _check_layer_file(path):
    from exertion.io.proposal_file import check_layer_path

    check_layer_path(path)


def _annotation(s, annotator):
    from exertion.io.annotation_file import read_annotation

    path = s.annotation_path(annotator)
    if annotator not in s.annotators():
        known = ", ".join(s.annotators()) or "none yet"
        raise InputError(f"{s.folder}: no keys of annotator {annotator!r} to calibrate on "
                         f"(annotators: {known})")
    return read_annotation(path, s.channels)[0]


def _track(jobs, scheduler, desc="assist"):
    from exertion.assist.pipeline import pending_frames, track_jobs

    total = pending_frames(jobs)
    if total:
        with tqdm(total=total, desc=desc, unit="frame", file=sys.stderr, disable=None,
                  smoothing=0.1) as bar:
            track_jobs(jobs, bar.update, scheduler)


def _propose_session(s, chans, layer, settings, scheduler, ann=None, span=None):
    from exertion.assist.pipeline import cached_track, job_for, make_layer
    from exertion.io.proposal_file import write_layer

    job = job_for(s)
    _track([job], scheduler)
    track = cached_track(job)
    if track is None:
        raise ExertionError(f"{s.folder}: the face track was not completed (run again: it "
                            "resumes where it stopped)")
    made = make_layer(s, track, chans, layer, settings, ann, span, job.video.name)
    s.annotations_dir.mkdir(exist_ok=True)
    write_layer(s.annotation_path(layer), made.layer)
    return made, job


def _study(study_dir, channels, layer, settings, scheduler):
    from exertion.assist.landmarks import load_model
    from exertion.assist.pipeline import job_for
    from exertion.io.study_file import load_study

    study = load_study(study_dir)
    todo, skipped = [], []
    for name in study.sessions:
        s = load_session(study.session_folder(name))
        if s.video is None:
            skipped.append(f"{name} (no video)")
        elif layer in s.proposal_layers():
            skipped.append(f"{name} (done)")
        else:
            _check_layer_file(s.annotation_path(layer))
            todo.append(s)
    if not todo:
        click.echo(f"{study_dir}: every session has its layer {layer!r} already"
                   + (f" ({len(skipped)} skipped)" if skipped else ""))
        return
    load_model()
    jobs = [job_for(s) for s in todo]
    _track(jobs, scheduler, desc="assist study")         # one bar over every session
    for s in todo:
        made, job = _propose_session(s, _channels(channels, s), layer, settings, None)
        _report(s.annotation_path(layer), made, job.frames)
    if skipped:
        click.echo(f"skipped {len(skipped)}: {', '.join(skipped)}")


def _report(path, made, n):
    result, props = made.layer, made.proposals
    faces = int(props.found.sum())
    click.echo(f"{path}: proposal layer {result.name!r}, {faces} of {n} frames with a face"
               + (f", {len(result.gaps)} gap{'s' if len(result.gaps) != 1 else ''} without one"
                  if result.gaps else "")
               + (f", {int(props.blinks.sum())} blink frames rejected" if props.blinks.any()
                  else ""))
    cal = made.calibration
    if cal is not None:
        click.echo(f"  calibrated on {cal.annotator}'s keys: "
                   + ", ".join(f"{c} {n}" for c, n in cal.keys.items())
                   + f" in {len(cal.spans)} span{'s' if len(cal.spans) != 1 else ''}")
    for cid, pc in result.channels.items():
        info = props.scaling[cid]
        unsure = sum(b - a for a, b in pc.unsure)
        line = f"  {cid}: {len(pc.times)} keys from {info['measure']}"
        if info.get("neutral") is not None:
            line += f" (neutral {info['neutral']:.3f} from {info['neutral_from']}, full at " \
                    f"{info['peak']:.3f})"
        if cal is not None and cid in cal.fits:
            f = cal.fits[cid]
            line += f" (fitted on {f.frames} keyed frames" + (
                f", held-out RMSE {f.rmse_cv:.3f})" if f.rmse_cv is not None else ")")
        if unsure:
            line += f"; unsure over {unsure:.1f} s"
        click.echo(line)
        if info.get("note"):
            click.echo(f"  {cid}: {info['note']}", err=True)
    if cal is not None:
        for note in cal.notes:
            click.echo(f"  note: {note}", err=True)
        missing = [c for c in cal.keys if c not in cal.fits]
        if missing:
            click.echo(f"  not calibrated (too few keyed frames with a face): "
                       f"{', '.join(missing)}", err=True)


def write_frames(path, props) -> None:
    """Per frame: time, frame, one column per channel (empty: no face there),
    then face and blink flags."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    chans = list(props.values)
    w.writerow(["time_s", "frame", *chans, "face", "blink"])
    cols = [props.values[c] for c in chans]
    for i, t in enumerate(props.times):
        w.writerow([f"{t:.6f}", i, *("" if not np.isfinite(c[i]) else f"{c[i]:.4f}"
                                     for c in cols),
                    int(props.found[i]), int(props.blinks[i])])
    atomic_write_text(path, buf.getvalue())


COMMANDS = [assist]
