"""``check``, ``info`` and ``sync``: a session folder's state."""

from __future__ import annotations

import sys

import click

from exertion.cli.params import Number, OutputPath, fmt_s, to_json
from exertion.errors import InputError, SessionError
from exertion.io.audio import read_audio
from exertion.io.inspect import check_session, session_info
from exertion.io.poses import rating_files
from exertion.io.session_file import load_session
from exertion.io.sync import sync_session
from exertion.io.sync_plot import plot_beep

SESSION = click.Path(file_okay=False)


@click.command()
@click.argument("session", type=SESSION)
def check(session):
    """Validate a session folder; name every problem (exit 2 if any)."""
    try:
        s, problems, notes = check_session(session)
    except SessionError as e:
        s, problems, notes = None, e.problems, []
    for p in problems:
        click.echo(p, err=True)
    for n in notes:
        click.echo(f"warning: {n}", err=True)
    if problems:
        sys.exit(2)
    n = len(s.annotators())
    r = len({name for _, name in rating_files(s)})
    rated = f", {r} with blind pose ratings" if r else ""
    click.echo(f"{session}: ok ({n} annotator{'s' if n != 1 else ''}{rated})")


@click.command()
@click.argument("session", type=SESSION)
@click.option("--json", "as_json", is_flag=True, help="Print the facts as JSON.")
def info(session, as_json):
    """Participant, media, heart-rate log, sync and annotators of a session."""
    i = session_info(session)
    if as_json:
        click.echo(to_json(i))
        return
    p = i["participant"]
    click.echo(f"session      {i['session']}" + (f"  ({i['title']})" if i["title"] else ""))
    click.echo(f"participant  {p['id']}: {p['sex']}, {p['age']:g} y, {p['height_cm']:g} cm, "
               f"{p['weight_kg']:g} kg, training level {p['training_level']:g}")
    m = i["media"]
    if m:
        click.echo(f"video        {m['video']}: {fmt_s(m['duration_s'])} at {m['fps']:g} fps, "
                   f"{m['frames']} frames, {m['size'][0]}x{m['size'][1]}, "
                   f"{'with' if m['audio'] else 'no'} audio")
    else:
        click.echo("video        none")
    h = i["heart_rate"]
    if h:
        t0, t1 = h["span_log_s"]
        line = (f"heart rate   {h['log']} ({h['format']}): {h['samples']} samples, "
                f"log {fmt_s(t0)}-{fmt_s(t1)}")
        if "span_video_s" in h:
            v0, v1 = h["span_video_s"]
            line += f", video {fmt_s(v0)}-{fmt_s(v1)}"
        click.echo(line)
    else:
        click.echo("heart rate   none")
    s = i["sync"]
    if s["hr_offset_s"] is None:
        click.echo("sync         not synced")
    else:
        conf = f", confidence {s['confidence']:.2f}" if s["confidence"] is not None else ""
        click.echo(f"sync         beep at {s['hr_offset_s']:.4f} s ({s['method']}{conf})")
    for e in i["exercises"]:
        load = f", {e['load_kg']:g} kg {e['where'] or ''}".rstrip() if e["load_kg"] else ""
        click.echo(f"exercise     {fmt_s(e['start_s'])}-{fmt_s(e['end_s'])} {e['name']} "
                   f"({e['kind']}{load})")
    click.echo(f"channels     {', '.join(i['channels'])}")
    if not i["annotators"]:
        click.echo("annotators   none yet")
    for name, a in i["annotators"].items():
        per = ", ".join(f"{k} {v}" for k, v in a["by_channel"].items())
        pending = a.get("journal_edits", 0)
        unsaved = f"; {pending} edit{'s' if pending != 1 else ''} in the journal not yet " \
                  "saved (included)" if pending else ""
        click.echo(f"annotator    {name}: {a['keys']} keys ({per}){unsaved}")
    for pose_set, by in i.get("pose_ratings", {}).items():
        who = ", ".join(f"{n} ({r['keys']} keys)" for n, r in by.items())
        click.echo(f"ratings      {pose_set} (blind): {who}")
    for name, p in i.get("proposal_layers", {}).items():
        per = ", ".join(f"{k} {v}" for k, v in p["keys"].items())
        click.echo(f"proposals    {name}: {sum(p['keys'].values())} keys ({per}), "
                   f"{p['model'] or 'unknown model'}; nobody's keys until accepted")
    for w in i.get("warnings", []):
        click.echo(f"warning      {w}")


@click.command()
@click.argument("session", type=SESSION)
@click.option("--beep-hz", type=Number(100, 20000, "Hz"), help="The beep's frequency, if known.")
@click.option("--window", nargs=2, type=Number(0, 86400, "s"), metavar="START END",
              help="Search only this span of the video (s).")
@click.option("--pick", type=click.IntRange(1, 1000), help="Use the Nth beep found (1 = the "
              "first).")
@click.option("--json", "as_json", is_flag=True)
@click.option("--plot", type=OutputPath((".png",)), help="PNG of the sound around the beep.")
@click.option("--cameras", is_flag=True,
              help="Instead: align each [[media.cameras]] to the main video by their sound "
                   "(GCC-PHAT over --window, default the first 60 s) and store its offset_s.")
def sync(session, beep_hz, window, pick, as_json, plot, cameras):
    """Find the heart-rate monitor's beep in the video's sound and store the
    offset (sync.hr_offset_s, method auto, confidence) in session.toml."""
    s = load_session(session)
    if window and window[1] <= window[0]:
        raise click.BadParameter(f"{window[0]:g} {window[1]:g}: END must come after START",
                                 param_hint="--window")
    if cameras:
        return _sync_cameras(s, window, as_json)
    audio = read_audio(s.video, tuple(window) if window else None) if s.video else None
    r = sync_session(s, beep_hz, window, None if pick is None else pick - 1, audio)
    if plot:
        plot_beep(audio, r, plot)
    ru = r.runner_up
    out = {"hr_offset_s": r.onset_s, "frequency_hz": r.frequency_hz, "score_db": r.score_db,
           "confidence": r.confidence, "beeps_found": len(r.candidates),
           "runner_up": None if ru is None else {"time_s": ru.onset_s, "score_db": ru.score_db}}
    if as_json:
        click.echo(to_json(out))
        return
    click.echo(f"beep at {r.onset_s:.4f} s ({r.frequency_hz:.0f} Hz, {r.score_db:.1f} dB over "
               f"the noise, confidence {r.confidence:.2f}); written to session.toml")
    if ru is not None:
        click.echo(f"runner-up    {ru.onset_s:.3f} s, {ru.score_db:.1f} dB "
                   f"({len(r.candidates)} candidates; --pick N chooses another)")
    if r.confidence < 0.5:
        click.echo("low confidence: check it (--plot) or set the offset by hand")


def _sync_cameras(s, window, as_json):
    from exertion.io.camsync import camera_offset
    from exertion.io.session_file import save_camera_offset

    if s.video is None or not s.cameras:
        what = "no [media] video" if s.video is None else "no [[media.cameras]]"
        raise InputError(f"{s.folder}: {what} to align")
    found = {}
    for cam in s.cameras:
        offset, conf = camera_offset(s.video, cam.file, tuple(window) if window else None)
        save_camera_offset(s.folder, cam.name, offset, conf)
        found[cam.name] = {"offset_s": offset, "confidence": conf}
    if as_json:
        click.echo(to_json(found))
        return
    for name, r in found.items():
        click.echo(f"camera {name}: offset {r['offset_s']:+.4f} s (its frame for video time t "
                   f"is at t {'+' if r['offset_s'] >= 0 else '-'} {abs(r['offset_s']):.4f} s), "
                   f"confidence {r['confidence']:.2f}; written to session.toml")
        if r["confidence"] < 0.3:
            click.echo(f"  low confidence for {name}: check it in the annotator (V shows the "
                       "camera) and nudge it there")


COMMANDS = [check, info, sync]
