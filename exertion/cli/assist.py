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
from exertion.io.video import VideoSource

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
@click.argument("session", type=SESSION)
@click.option("--channels", default=None, help="Comma-separated (default: all it can measure).")
@click.option("--layer", default="assist", show_default=True,
              help="The layer's name: annotations/NAME.json.")
@click.option("-o", "--output", type=OutputPath((".csv",)), default=None,
              help="Also write the per-frame proposals (time, frame, one column per channel).")
@click.option("--peak-percentile", default=99.0, show_default=True,
              type=Number(50, 100, "%"), help="The session's share that is full intensity.")
@click.option("--smooth", "smooth_s", default=0.2, show_default=True,
              type=Number(0, 2, "s"), help="Smoothing (Gaussian sigma, s).")
def assist(session, channels, layer, output, peak_percentile, smooth_s):
    """Propose keys from the participant's face (a face-landmark model inside
    the [assist] extra): mouth aperture and width, eye aperture (blinks
    rejected) and brow height, pose-corrected and normalised by the
    inter-ocular distance, scaled per participant, smoothed and thinned to
    keys. Stored as a proposal layer; accept it in the annotator (T)."""
    from exertion.assist.landmarks import (MODEL_NAME, MODEL_PACKAGE, load_model, model_version,
                                           track_video)
    from exertion.assist.measures import measure
    from exertion.assist.propose import Settings, propose, to_layer
    from exertion.io.annotation_file import check_annotator_name
    from exertion.io.proposal_file import check_layer_path, write_layer

    try:
        check_annotator_name(layer)
    except InputError as e:
        raise click.BadParameter(str(e).replace("annotator name", "layer name"),
                                 param_hint="--layer") from None
    s = load_session(session)
    if s.video is None:
        raise InputError(f"{session}: session.toml has no [media] video to measure the face in")
    chans = _channels(channels, s)
    path = s.annotation_path(layer)
    check_layer_path(path)          # before the long pass, not after it
    if output is not None:
        check_output(output, sessions=[s])
    settings = Settings(smooth_s=smooth_s, peak_percentile=peak_percentile)
    load_model()            # installed and loading, said before a long pass
    with VideoSource(s.video, prefetch=False, cache_mb=16) as video:
        with tqdm(total=video.frame_count, desc="assist", unit="frame", file=sys.stderr,
                  disable=None, smoothing=0.1) as bar:
            track = track_video(video, bar.update)
        fps, n = video.fps, video.frame_count
        video_name = video.path.name
    if not track.found.any():
        raise ExertionError(f"{s.video}: no face found in any of its {n} frames: nothing to "
                            "propose (the face should be frontal and at least ~100 px wide)")
    fm = measure(track, settings.max_turn_deg)
    props = propose(fm, chans, s.exercises, settings)
    prov = {"model": MODEL_NAME, "model_package": f"{MODEL_PACKAGE} {model_version()}",
            "video": video_name, "command": "exertion assist"}
    by_id = {c.id: c for c in s.channels}
    result = to_layer(props, layer, by_id, fps, settings, prov)
    s.annotations_dir.mkdir(exist_ok=True)
    write_layer(path, result)
    faces = int(props.found.sum())
    click.echo(f"{path}: proposal layer {layer!r}, {faces} of {n} frames with a face"
               + (f", {len(result.gaps)} gap{'s' if len(result.gaps) != 1 else ''} without one"
                  if result.gaps else "")
               + (f", {int(props.blinks.sum())} blink frames rejected" if props.blinks.any()
                  else ""))
    for cid, pc in result.channels.items():
        info = props.scaling[cid]
        line = f"  {cid}: {len(pc.times)} keys from {info['measure']}"
        if info.get("neutral") is not None:
            line += f" (neutral {info['neutral']:.3f} from {info['neutral_from']}, full at " \
                    f"{info['peak']:.3f})"
        click.echo(line)
        if info.get("note"):
            click.echo(f"  {cid}: {info['note']}", err=True)
    if output is not None:
        write_frames(output, props)
        click.echo(f"{output}: {n} frames")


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
