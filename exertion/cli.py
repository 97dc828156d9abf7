"""The ``exertion`` command line.

Errors print one clear line (no traceback): exit 2 for bad input the user
can fix, 1 for other failures.
"""

from __future__ import annotations

import json
from pathlib import Path
import sys

import numpy as np

import click

from exertion import __version__
from exertion.errors import ExertionError, InputError


def _fmt_s(s: float | None) -> str:
    if s is None:
        return "-"
    m, sec = divmod(float(s), 60)
    return f"{int(m)}:{sec:05.2f}"


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="exertion")
def cli():
    """Key, export and learn the facial expression of physical effort.

    A session is a folder with a session.toml (participant, media, heart-rate
    log, exercises, sync) and annotations/<annotator>.json files.
    """


@cli.command()
@click.argument("session", type=click.Path(file_okay=False))
def check(session):
    """Validate a session folder; name every problem (exit 2 if any)."""
    from exertion.errors import SessionError
    from exertion.io.inspect import check_session

    try:
        s, problems = check_session(session)
    except SessionError as e:
        s, problems = None, e.problems
    if problems:
        for p in problems:
            click.echo(p, err=True)
        sys.exit(2)
    n = len(s.annotators())
    click.echo(f"{session}: ok ({n} annotator{'s' if n != 1 else ''})")


@cli.command()
@click.argument("session", type=click.Path(file_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the facts as JSON.")
def info(session, as_json):
    """Participant, media, heart-rate log, sync and annotators of a session."""
    from exertion.io.inspect import session_info

    i = session_info(session)
    if as_json:
        click.echo(json.dumps(i, indent=2))
        return
    p = i["participant"]
    click.echo(f"session      {i['session']}" + (f"  ({i['title']})" if i["title"] else ""))
    click.echo(f"participant  {p['id']}: {p['sex']}, {p['age']:g} y, {p['height_cm']:g} cm, "
               f"{p['weight_kg']:g} kg, training level {p['training_level']:g}")
    m = i["media"]
    if m:
        click.echo(f"video        {m['video']}: {_fmt_s(m['duration_s'])} at {m['fps']:g} fps, "
                   f"{m['frames']} frames, {m['size'][0]}x{m['size'][1]}, "
                   f"{'with' if m['audio'] else 'no'} audio")
    else:
        click.echo("video        none")
    h = i["heart_rate"]
    if h:
        t0, t1 = h["span_log_s"]
        line = (f"heart rate   {h['log']} ({h['format']}): {h['samples']} samples, "
                f"log {_fmt_s(t0)}-{_fmt_s(t1)}")
        if "span_video_s" in h:
            v0, v1 = h["span_video_s"]
            line += f", video {_fmt_s(v0)}-{_fmt_s(v1)}"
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
        click.echo(f"exercise     {_fmt_s(e['start_s'])}-{_fmt_s(e['end_s'])} {e['name']} "
                   f"({e['kind']}{load})")
    click.echo(f"channels     {', '.join(i['channels'])}")
    if not i["annotators"]:
        click.echo("annotators   none yet")
    for name, a in i["annotators"].items():
        per = ", ".join(f"{k} {v}" for k, v in a["by_channel"].items())
        click.echo(f"annotator    {name}: {a['keys']} keys ({per})")


@cli.command()
@click.argument("file", required=False, type=click.Path(dir_okay=False))
@click.option("--set", "settings", multiple=True, metavar="CHANNEL=VALUE",
              help="A channel value from 0 to 1 (repeat for several).")
@click.option("--mapping", type=click.Path(dir_okay=False),
              help="Channel mapping file (TOML) instead of the ARKit default.")
@click.option("-o", "--output", default="preview.png", show_default=True,
              type=click.Path(dir_okay=False), help="PNG file to write.")
@click.option("--size", default=512, show_default=True, type=click.IntRange(64, 4096))
@click.option("--turn", default=0.0, help="Turn the view around the head, degrees.")
def head(file, settings, mapping, output, size, turn):
    """Render a head (the default, or a glTF/GLB FILE) with channel values.

    Artists use it to check a head's mapping, e.g.
    exertion head face.glb --set mouth_open=0.8 --set brows=1 -o preview.png
    """
    from PIL import Image

    from exertion.viewer.load import open_head, parse_settings
    from exertion.viewer.render import HeadRenderer

    values = parse_settings(settings)
    h = open_head(file, mapping)
    unknown = sorted(set(values) - set(h.mapping))
    if unknown:
        raise click.BadParameter(f"unknown channel {unknown[0]!r} (channels: "
                                 f"{', '.join(h.mapping)})", param_hint="--set")
    with HeadRenderer(h, size, size, samples=4, turn_deg=turn) as r:
        image = r.render(values)
    Image.fromarray(image).save(output)
    targets = h.target_weights(values)
    shown = ", ".join(f"{k}={v:g}" for k, v in sorted(targets.items()) if v) or "rest pose"
    click.echo(f"{output}: {h.name} ({h.vertex_count} vertices, {len(h.target_names)} morph "
               f"targets), {shown}")


@cli.command()
@click.argument("session", type=click.Path(file_okay=False))
@click.option("--annotator", help="Your name (remembered for next time).")
@click.option("--poses", "poses_name", help="Blind mode on a pose set (exertion poses).")
@click.option("--screenshot", type=click.Path(dir_okay=False),
              help="Save a screenshot of the window (with --quit-after).")
@click.option("--quit-after", type=float, help="Close after this many seconds.")
@click.option("--model", metavar="DIR|default",
              help="Show this model's prediction as dashed ghost curves (G toggles them).")
def annotate(session, annotator, poses_name, screenshot, quit_after, model):
    """Key a session: the participant video beside the avatar.

    Every change of a channel at the current time becomes a key; work is
    journaled edit by edit and autosaved. Keys: F1 in the window. Key
    bindings file: the keys.toml in exertion's config folder
    (e.g. ~/.config/exertion/keys.toml): [keys] undo = "Ctrl+Z".
    """
    from exertion.annotator.app import run

    sys.exit(run(session, annotator, poses_name, screenshot, quit_after, model))


@cli.command()
@click.option("--annotator", help="Your name (remembered for next time).")
@click.option("--sample", default="cardio", type=click.Choice(["cardio", "strength"]),
              show_default=True)
@click.option("--screenshot", type=click.Path(dir_okay=False))
@click.option("--quit-after", type=float)
def demo(annotator, sample, screenshot, quit_after):
    """Open a bundled sample session (copied to your data folder) to key."""
    from exertion.annotator.app import prepare_demo, run

    folder = prepare_demo(sample)
    click.echo(f"demo session: {folder}")
    sys.exit(run(folder, annotator, None, screenshot, quit_after))


@cli.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--format", "fmt", default="auto", show_default=True,
              type=click.Choice(["auto", "sdf", "table", "fit", "tcx", "hrm", "sml",
                                 "movescount"]))
@click.option("--json", "as_json", is_flag=True)
def hr(file, fmt, as_json):
    """Read a heart-rate log: format, start, duration, samples, HR, fields, warnings."""
    from exertion.io.hr import read_hr_log

    log = read_hr_log(file, fmt)
    s = log.summary()
    if as_json:
        click.echo(json.dumps(s, indent=2))
        return
    click.echo(f"{file}: {s['format']} log, start {s['start'] or 'unknown'}, "
               f"{_fmt_s(s['duration_s'])} ({s['samples']} samples)")
    click.echo(f"heart rate   min {s['hr_min']:.0f}  mean {s['hr_mean']:.1f}  "
               f"max {s['hr_max']:.0f} bpm")
    click.echo(f"fields       {', '.join(s['fields'])}")
    for w in s["warnings"]:
        click.echo(f"warning      {w}")


@cli.command()
@click.argument("session", type=click.Path(file_okay=False))
@click.option("--beep-hz", type=float, help="The beep's frequency, if known.")
@click.option("--window", nargs=2, type=float, metavar="START END",
              help="Search only this span of the video (s).")
@click.option("--pick", type=int, help="Use the Nth beep found (1 = the first).")
@click.option("--json", "as_json", is_flag=True)
@click.option("--plot", type=click.Path(dir_okay=False), help="PNG of the sound around the beep.")
def sync(session, beep_hz, window, pick, as_json, plot):
    """Find the heart-rate monitor's beep in the video's sound and store the
    offset (sync.hr_offset_s, method auto, confidence) in session.toml."""
    from exertion.io.audio import read_audio
    from exertion.io.session_file import load_session, update_session_file
    from exertion.io.sync import detect_beep

    s = load_session(session)
    if s.video is None:
        raise click.UsageError(f"{session}: session.toml has no [media] video")
    audio = read_audio(s.video, tuple(window) if window else None)
    r = detect_beep(audio, beep_hz, tuple(window) if window else None,
                    None if pick is None else pick - 1)
    update_session_file(s.folder, "sync", {"hr_offset_s": round(r.onset_s, 6),
                                           "method": "auto",
                                           "confidence": round(r.confidence, 3)})
    if plot:
        from exertion.io.sync_plot import plot_beep

        plot_beep(audio, r, plot)
    ru = r.runner_up
    out = {"hr_offset_s": r.onset_s, "frequency_hz": r.frequency_hz, "score_db": r.score_db,
           "confidence": r.confidence, "beeps_found": len(r.candidates),
           "runner_up": None if ru is None else {"time_s": ru.onset_s, "score_db": ru.score_db}}
    if as_json:
        click.echo(json.dumps(out, indent=2))
        return
    click.echo(f"beep at {r.onset_s:.4f} s ({r.frequency_hz:.0f} Hz, {r.score_db:.1f} dB over "
               f"the noise, confidence {r.confidence:.2f}); written to session.toml")
    if ru is not None:
        click.echo(f"runner-up    {ru.onset_s:.3f} s, {ru.score_db:.1f} dB "
                   f"({len(r.candidates)} candidates; --pick N chooses another)")
    if r.confidence < 0.5:
        click.echo("low confidence: check it (--plot) or set the offset by hand")


def _pose_only(session, annotator: str) -> bool:
    """True when every key of the annotator sits on the poses of one pose set."""
    from exertion.io.annotation_file import read_annotation
    from exertion.io.poses import load_pose_set

    folder = session.folder / "poses"
    if not folder.is_dir():
        return False
    a, _, _ = read_annotation(session.annotation_path(annotator), session.channels)
    times = np.concatenate([tr.times for tr in a.tracks.values()]) if a.key_count else \
        np.zeros(0)
    for f in folder.glob("*.json"):
        poses = np.asarray(load_pose_set(session, f.stem))
        if len(times) and np.all(np.min(np.abs(times[:, None] - poses[None, :]), axis=1)
                                 < 1e-3):
            return True
    return False


@cli.command()
@click.argument("sessions", nargs=-1, required=True, type=click.Path(file_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False))
@click.option("--format", "fmt", type=click.Choice(["csv", "parquet", "arff"]),
              help="Default: from the file ending.")
@click.option("--rate", default="hr", show_default=True,
              help="Time steps: hr (the log's samples), video (every frame) or a rate in Hz.")
@click.option("--annotator", help="Whose keys (default: the session's only annotator).")
@click.option("--all-annotators", is_flag=True, help="One set of rows per annotator.")
def export(sessions, output, fmt, rate, annotator, all_annotators):
    """Write training tables: one row per time step per session, inside the
    span the heart-rate log and the video share."""
    from pathlib import Path

    from tqdm import tqdm

    from exertion.io.annotation_file import read_annotation
    from exertion.io.hr import read_hr_log
    from exertion.io.inspect import video_info
    from exertion.io.session_file import load_session
    from exertion.io.tables import format_for, write_table
    from exertion.trainer.tables import build_table, concat

    format_for(Path(output), fmt)
    jobs = []
    for folder in sessions:
        s = load_session(folder)
        names = s.annotators()
        if annotator:
            if annotator not in names:
                raise click.UsageError(f"{folder}: no annotations by {annotator!r} "
                                       f"(annotators: {', '.join(names) or 'none'})")
            names = [annotator]
        elif not all_annotators and len(names) > 1:
            # training data comes from full keyings: leave out annotators who
            # keyed only a pose set (agreement checks)
            full = [n for n in names if not _pose_only(s, n)]
            if not full:
                raise click.UsageError(
                    f"{folder}: every annotator ({', '.join(names)}) keyed only poses: "
                    "choose with --annotator, or --all-annotators")
            if len(full) < len(names):
                click.echo(f"{folder}: exporting {', '.join(full)} (pose-set keyings "
                           f"{', '.join(n for n in names if n not in full)} left out)",
                           err=True)
            names = full
        if not names:
            raise click.UsageError(f"{folder}: no annotations to export")
        if s.hr_log is None or s.video is None:
            raise click.UsageError(f"{folder}: a training table needs a video and a "
                                   "heart-rate log")
        jobs += [(s, n) for n in names]
    tables = []
    cache = {}
    for s, name in tqdm(jobs, desc="export", unit="annotation", disable=len(jobs) < 3,
                        file=sys.stderr):
        if s.folder not in cache:
            cache[s.folder] = (read_hr_log(s.hr_log, s.hr_format), video_info(s))
        log, v = cache[s.folder]
        a, _, _ = read_annotation(s.annotation_path(name), s.channels, v.fps)
        tables.append(build_table(s, a, log, v.fps, v.frame_count, rate))
    written = write_table(concat(tables), output, fmt)
    rows = sum(t.rows for t in tables)
    click.echo(f"{output}: {rows} rows from {len(tables)} annotation"
               f"{'s' if len(tables) != 1 else ''}"
               + (f" (+ {written[1].name})" if len(written) > 1 else ""))


@cli.command()
@click.argument("session", type=click.Path(file_okay=False))
@click.option("--count", default=18, show_default=True, type=click.IntRange(1, 1000))
@click.option("--name", default="poses", show_default=True, help="The pose set's name.")
def poses(session, count, name):
    """Pick representative poses (spread over time, exercises and effort)
    and store them in the session for blind keying (annotate --poses NAME)."""
    from exertion.analysis.poses import pick_poses, save_pose_set, session_effort
    from exertion.io.hr import read_hr_log
    from exertion.io.inspect import video_info
    from exertion.io.session_file import load_session

    s = load_session(session)
    v = video_info(s)
    effort = None
    if s.hr_log is not None and s.sync.hr_offset_s is not None:
        effort = session_effort(s, read_hr_log(s.hr_log, s.hr_format), v.duration_s)
    chosen = pick_poses(s, v.fps, v.duration_s, count, effort)
    path = save_pose_set(s, name, chosen, "strata by exercise, farthest points in "
                         "(time, effort)" if effort else "strata by exercise, spread in time")
    click.echo(f"{path}: {len(chosen)} poses")
    for t, stratum, e in chosen:
        click.echo(f"  {_fmt_s(t)}  {stratum}" + (f"  effort {e:.2f}" if effort else ""))


@cli.command()
@click.argument("session", type=click.Path(file_okay=False))
@click.option("--poses", "pose_name", default=None, help="Pose set (default: the only one).")
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False))
@click.option("--json", "as_json", is_flag=True)
def agree(session, pose_name, output, as_json):
    """Inter-annotator agreement on a pose set: mean |difference| (% of range),
    ICC(2,1), ICC(3,k), Krippendorff's alpha, Bland-Altman plots, an HTML report."""
    from pathlib import Path

    from exertion.analysis.agreement import compute, curve_agreement
    from exertion.analysis.report import write_report
    from exertion.io.annotation_file import read_annotation
    from exertion.io.inspect import video_info
    from exertion.io.poses import load_pose_set
    from exertion.io.session_file import load_session

    s = load_session(session)
    sets = sorted(p.stem for p in (s.folder / "poses").glob("*.json")) \
        if (s.folder / "poses").is_dir() else []
    if pose_name is None:
        if len(sets) != 1:
            raise click.UsageError(f"{session}: {len(sets)} pose sets "
                                   f"({', '.join(sets) or 'none; make one with exertion poses'}"
                                   "): choose one with --poses")
        pose_name = sets[0]
    times = load_pose_set(s, pose_name)
    fps = video_info(s).fps if s.video else None
    anns = {n: read_annotation(s.annotation_path(n), s.channels, fps)[0] for n in s.annotators()}
    channels = [c.id for c in s.channels]
    # the annotators who keyed the pose set (at least half of its poses)
    keyed = {n: a for n, a in anns.items()
             if max(int(np.sum(a.tracks[c].find(times) >= 0)) for c in channels)
             >= len(times) / 2}
    ag = compute(keyed, times, channels)
    ag.curves = curve_agreement({n: a for n, a in anns.items()
                                 if sum(len(t) for t in a.tracks.values()) > 4 * len(times)},
                                channels, fps or 30.0)
    summary = write_report(ag, s, pose_name, Path(output))
    if as_json:
        click.echo(json.dumps(summary, indent=2, default=float))
        return
    o = ag.rows["overall"]
    click.echo(f"{len(ag.annotators)} annotators, {len(times)} poses: mean |difference| "
               f"{o['mad_pct']:.1f} % of the range, ICC(2,1) {o['icc2_1']:.2f}, "
               f"alpha {o['alpha_interval']:.2f}")
    for ch, r in ag.rows.items():
        if ch != "overall":
            click.echo(f"  {ch:15s} {r['mad_pct']:5.1f} %   ICC(2,1) {r['icc2_1']:.2f}   "
                       f"ICC(3,k) {r['icc3_k']:.2f}   alpha {r['alpha_interval']:.2f}")
    click.echo(f"report: {Path(output) / 'report.html'}")


@cli.command()
@click.option("--monitor", is_flag=True, help="Print decoded events live (Ctrl+C stops).")
@click.option("--port", help="Use the MIDI port whose name contains this.")
def devices(monitor, port):
    """MIDI systems, ports and HID devices found, the matched profile and status."""
    import os
    import time

    from exertion.devices.manager import Devices
    from exertion.devices.midi import _quiet_alsa

    d = Devices(port=port, poll_s=0.5)
    backend = os.environ.get("MIDO_BACKEND", "mido.backends.rtmidi (default)")
    click.echo(f"MIDI backend   {backend}")
    system = d.midi.system()
    if system is not None:
        try:
            ins = _quiet_alsa(system.input_names)
            outs = _quiet_alsa(system.output_names)
            click.echo(f"MIDI inputs    {', '.join(ins) or 'none'}")
            click.echo(f"MIDI outputs   {', '.join(outs) or 'none'}")
        except (SystemError, OSError, RuntimeError) as e:
            click.echo(f"MIDI           no MIDI system ({str(e).splitlines()[0]})")
    d.midi.poll()
    click.echo(f"MIDI surface   {d.midi.status.text}")
    hid = d.mouse._module()
    if hid is not None:
        found = d.mouse.find()
        listed = len(hid.enumerate())
        click.echo(f"HID devices    {listed} found"
                   + (f"; 3D mouse: {found[1]['name']} ({found[1]['layout']} reports)"
                      if found else "; no 3D mouse among them"))
    if not monitor:
        return
    click.echo("monitoring (Ctrl+C stops)…")
    d.start()
    try:
        while True:
            for e in d.drain():
                click.echo(f"{time.strftime('%H:%M:%S')}  {e}")
            time.sleep(0.02)
    except KeyboardInterrupt:
        pass
    finally:
        d.stop()


def _parse_loads(loads) -> dict[str, float]:
    load_kg = {}
    for item in loads:
        where, sep, kg = item.partition("=")
        try:
            load_kg[where.strip()] = float(kg)
        except ValueError:
            raise click.BadParameter(f"{item}: expected WHERE=KG", param_hint="--load")
        if where.strip() not in ("left", "right", "back") or not sep:
            raise click.BadParameter(f"{item}: WHERE is left, right or back",
                                     param_hint="--load")
        if not 0 <= load_kg[where.strip()] <= 200:
            raise click.BadParameter(f"{item}: a load from 0 to 200 kg", param_hint="--load")
    return load_kg


@cli.command()
@click.argument("motion_file", metavar="MOTION.bvh", type=click.Path(dir_okay=False))
@click.option("--height", type=float, required=True, help="Body height in m.")
@click.option("--weight", type=float, required=True, help="Body mass in kg.")
@click.option("--sex", type=click.Choice(["m", "f", "male", "female"]), required=True)
@click.option("--load", "loads", multiple=True, metavar="WHERE=KG",
              help="A carried load: left=5, right=5 or back=10 (repeat).")
@click.option("--method", default="segments", show_default=True,
              type=click.Choice(["segments", "within", "between", "com", "hip"]))
@click.option("--step", default=1.0, show_default=True, help="Work step in s.")
@click.option("--mapping", type=click.Path(dir_okay=False), help="Joint mapping (TOML).")
@click.option("--json", "as_json", is_flag=True)
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Per-second CSV.")
def motion(motion_file, height, weight, sex, loads, method, step, mapping, as_json, output):
    """Mechanical work and power of a BVH motion (per second and per frame)."""
    from exertion.io.bvh import read_bvh
    from exertion.trainer.biomech import energies, work

    load_kg = _parse_loads(loads)
    m = read_bvh(motion_file)
    e = energies(m, height, weight, "male" if sex in ("m", "male") else "female", load_kg,
                 mapping)
    t, w, p, per_frame = work(e, step, method)
    dist = float(np.linalg.norm(e.com[-1, [0, 2]] - e.com[0, [0, 2]]))
    summary = {"file": motion_file, "frames": len(e.time), "rate_hz": round(m.rate, 3),
               "duration_s": round(float(e.time[-1]), 3), "method": method, "step_s": step,
               "scale_m_per_unit": e.scale, "work_j": round(float(w.sum()), 2),
               "mean_power_w": round(float(p.mean()), 2),
               "peak_frame_power_w": round(float(per_frame.max()), 1),
               "distance_m": round(dist, 3),
               "work_j_per_kg_per_m": round(float(w.sum() / weight / dist), 3) if dist > 0.5
               else None, "glitch_frames": int(e.glitch.sum()), "notes": e.notes}
    if output:
        import pandas as pd

        from exertion.io.atomic import atomic_write_text

        atomic_write_text(output, pd.DataFrame({"time_s": t, "work_j": w, "power_w": p})
                          .to_csv(index=False, float_format="%.6g"))
    if as_json:
        summary["per_step"] = {"time_s": t.tolist(), "work_j": np.round(w, 3).tolist(),
                               "power_w": np.round(p, 3).tolist()}
        click.echo(json.dumps(summary, indent=2))
        return
    click.echo(f"{motion_file}: {summary['frames']} frames at {summary['rate_hz']:g} Hz, "
               f"{summary['duration_s']:.1f} s")
    for note in e.notes:
        click.echo(f"  {note}")
    click.echo(f"work ({method}, {step:g} s steps): {summary['work_j']:.0f} J, mean power "
               f"{summary['mean_power_w']:.0f} W, peak {summary['peak_frame_power_w']:.0f} W "
               "per frame")
    if summary["work_j_per_kg_per_m"] is not None:
        click.echo(f"travelled {dist:.2f} m: {summary['work_j_per_kg_per_m']:.2f} J/kg/m")
    if output:
        click.echo(f"per-second work and power: {output}")


def _read_tables(tables):
    import pandas as pd

    frames = []
    for t in tables:
        try:
            if t.endswith(".parquet"):
                frames.append(pd.read_parquet(t))
            elif t.endswith(".csv"):
                frames.append(pd.read_csv(t))
            else:
                raise click.BadParameter(f"{t}: use a .parquet or .csv training table")
        except (OSError, ValueError) as e:
            if isinstance(e, click.BadParameter):
                raise
            raise InputError(f"{t}: not a readable training table ({e})") from None
    return pd.concat(frames, ignore_index=True)


@cli.command()
@click.argument("tables", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Model folder to write (manifest.json, arrays.npz, report.html).")
@click.option("--channels", help="Comma-separated channels (default: all in the tables).")
@click.option("--inputs", default="work_j,power_w,rcn,epoc", show_default=True,
              help="Input columns; those missing in over 10 % of rows are left out.")
@click.option("--jobs", default=1, show_default=True, type=click.IntRange(1, 64),
              help="Parallel workers for the search.")
@click.option("--max-rows", default=2000, show_default=True, type=click.IntRange(100, 10**6),
              help="Rows used (thinned evenly in time beyond this).")
@click.option("--metabolic", type=click.Choice(["published", "fitted"]), default="published",
              show_default=True, help="The model's heart-rate part: the thesis's published "
              "formula (physiology-checked default) or the formula refitted to these tables.")
def train(tables, output, channels, inputs, jobs, max_rows, metabolic):
    """Learn one expression model per channel from training tables; write the
    model and its report (CV tables, curves, heart rate)."""
    from tqdm import tqdm

    from exertion.trainer.modelfile import save_model
    from exertion.trainer.report import THESIS_RMSE, write_report
    from exertion.trainer.training import SHORT_LABELS, check_tables, metabolic_section
    from exertion.trainer.training import train as run_training

    df = _read_tables(tables)
    wanted = [c.strip() for c in inputs.split(",") if c.strip()]
    chans = [c.strip() for c in channels.split(",")] if channels else None
    n = len(check_tables(df, wanted, chans)[2])
    with tqdm(total=n + 1, desc="train", unit="model", file=sys.stderr) as bar:
        def tick(what):
            bar.set_postfix_str(what)
            bar.update()
        res = run_training(df, wanted, chans, jobs, tick, max_rows)
    for note in res.notes:
        click.echo(note, err=True)
    sessions = sorted(df["session"].astype(str).unique())
    prov = {"tables": [str(t) for t in tables], "rows": int(len(df)),
            "rows_used": int(len(res.rows["key"])),
            "participants": sorted(df["participant"].astype(str).unique()),
            "sessions": sessions,
            "generated_data": bool(set(sessions) <= {"cardio", "strength"}),
            "row_step_s": res.row_step_s, "trained_with": f"exertion {__version__}"}
    evaluation = {"selection": res.selection,
                  "cv_rmse_0_100": {ch: {m: {s: round(v, 2) for s, v in by.items()}
                                         for m, by in res.cv[ch].items()}
                                    for ch in res.channels},
                  "heart_rate": [{k: h[k] for k in ("session", "default_r", "default_rmse_bpm",
                                                    "refit_r", "refit_rmse_bpm")}
                                 for h in res.heart_rate]}
    save_model(output, res.fits, res.inputs, prov, metabolic_section(res, metabolic),
               ranges=res.ranges, evaluation=evaluation)
    report = write_report(res, Path(output), prov)
    click.echo(f"{output}: {len(res.fits)} channel models on {', '.join(res.inputs)} "
               f"({len(res.rows['key'])} rows, {res.seconds:.0f} s)")
    header = "  ".join(f"{SHORT_LABELS[m]:>14s}" for m in res.cv[res.channels[0]])
    for scheme in res.schemes:
        click.echo(f"CV RMSE (0-100), {scheme}:")
        click.echo(f"  {'':15s}{header}  thesis")
        for ch in res.channels:
            vals = "  ".join(f"{v[scheme]:14.1f}" for v in res.cv[ch].values())
            click.echo(f"  {ch:15s}{vals}  {THESIS_RMSE.get(ch, float('nan')):6.2f}")
    click.echo(f"report: {report}")


@cli.command()
@click.argument("motion_file", metavar="MOTION.bvh", type=click.Path(dir_okay=False))
@click.option("--model", "model_dir", type=click.Path(file_okay=False),
              help="Model folder (default: the model bundled with exertion).")
@click.option("--age", type=click.FloatRange(5, 110), required=True, help="Years.")
@click.option("--sex", type=click.Choice(["m", "f", "male", "female"]), required=True)
@click.option("--height", type=float, required=True, help="Body height, m (or cm).")
@click.option("--weight", type=click.FloatRange(15, 300), required=True, help="Body mass, kg.")
@click.option("--training-level", type=click.FloatRange(0, 10), required=True,
              help="0-10, the heart-rate monitor's activity class.")
@click.option("--expressivity", default=None, metavar="V,V,..|CH=V,..",
              help="Per-channel gain (1 = the training participants' average); values in "
                   "the model's channel order or channel=value pairs.")
@click.option("--load", "loads", multiple=True, metavar="WHERE=KG",
              help="A carried load: left=5, right=5 or back=10 (repeat).")
@click.option("--rcn0", type=click.FloatRange(0, 1), default=0.05, show_default=True,
              help="Starting normalised heart rate (0 = resting).")
@click.option("--repeat", default=1, show_default=True, type=click.IntRange(1, 1000),
              help="Play the motion this many times back to back (a looped clip).")
@click.option("--mapping", type=click.Path(dir_okay=False), help="Joint mapping (TOML).")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="curves.csv or curves.json (per frame).")
def predict(motion_file, model_dir, age, sex, height, weight, training_level, expressivity,
            loads, rcn0, repeat, mapping, output):
    """Blend-shape curves, heart rate and metabolism per frame of a motion."""
    from exertion.io.atomic import atomic_write_text
    from exertion.io.bvh import read_bvh
    from exertion.io.bvh import repeat as repeat_motion
    from exertion.session import Participant
    from exertion.trainer.modelfile import load_model
    from exertion.trainer.predict import load_default_model, predict_motion

    if not (output.endswith(".csv") or output.endswith(".json")):
        raise click.BadParameter(f"{output}: write .csv or .json", param_hint="-o")
    if 0.5 <= height <= 2.6:
        height_cm = height * 100
    elif 50 <= height <= 260:
        height_cm = height
    else:
        raise click.BadParameter(f"{height}: a height in m (0.5-2.6) or cm (50-260)",
                                 param_hint="--height")
    model = load_model(model_dir) if model_dir else load_default_model()
    gains = _parse_expressivity(expressivity, model.channels)
    p = Participant("character", "male" if sex in ("m", "male") else "female", age, height_cm,
                    weight, training_level)
    res = predict_motion(model, repeat_motion(read_bvh(motion_file), repeat), p,
                         _parse_loads(loads), gains, rcn0, mapping)
    prov = model.provenance
    cols = {"time_s": res.time_s, "frame": np.arange(len(res.time_s))}
    cols.update(res.curves)
    for k in ("hr", "rcn", "vo2", "epoc", "respiration", "energy", "power_w"):
        cols[k] = res.state[k]
    if output.endswith(".csv"):
        import pandas as pd

        atomic_write_text(output, pd.DataFrame(cols).to_csv(index=False, float_format="%.5g"))
    else:
        doc = {"motion": motion_file, "model": str(model.folder), "provenance": prov,
               "character": {"age": age, "sex": p.sex, "height_cm": height_cm,
                             "weight_kg": weight, "training_level": training_level,
                             "expressivity": gains, "loads_kg": _parse_loads(loads)},
               "units": {"hr": "bpm", "rcn": "fraction of the heart-rate reserve",
                         "vo2": "ml/kg/min", "epoc": "ml/kg", "respiration": "breaths/min",
                         "energy": "kcal/min", "power_w": "W", "channels": "0-1"},
               "frames": {k: np.round(np.asarray(v, float), 5).tolist()
                          for k, v in cols.items()}}
        atomic_write_text(output, json.dumps(doc) + "\n")
    if model_dir is None:
        click.echo("model: the bundled default, trained by exertion on its generated sample "
                   "sessions (not real participants); pass --model for your own")
    for note in res.notes:
        click.echo(f"  {note}")
    n = len(res.time_s)
    q = max(1, n // 4)
    click.echo(f"{motion_file}: {n} frames, {res.time_s[-1]:.1f} s; heart rate "
               f"{res.state['hr'][0]:.0f} -> {res.state['hr'][-1]:.0f} bpm (peak "
               f"{res.state['hr'].max():.0f}), rcn {res.state['rcn'][0]:.2f} -> "
               f"{res.state['rcn'][-1]:.2f}")
    click.echo("channel           first quarter  last quarter   peak   (0-100)")
    for ch, v in res.curves.items():
        click.echo(f"  {ch:15s} {100 * v[:q].mean():12.1f} {100 * v[-q:].mean():13.1f} "
                   f"{100 * v.max():6.1f}")
    click.echo(f"curves: {output}")


@cli.command("onnx")
@click.argument("model_dir", required=False, type=click.Path(file_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="The .onnx file to write.")
def onnx_cmd(model_dir, output):
    """Export a model (default: the bundled one) as ONNX for game engines."""
    from exertion.trainer.modelfile import load_model
    from exertion.trainer.onnx_export import export_onnx
    from exertion.trainer.predict import load_default_model

    model = load_model(model_dir) if model_dir else load_default_model()
    path = export_onnx(model, output)
    click.echo(f"{path}: ONNX (opset 17), {path.stat().st_size // 1024} KB")
    click.echo(f"  in:  inputs [N, {len(model.inputs)}] float32 = {', '.join(model.inputs)}; "
               f"expressivity [{len(model.channels)}] float32")
    click.echo(f"  out: channels [N, {len(model.channels)}] float32 in [0, 1] = "
               f"{', '.join(model.channels)}")
    if model.provenance.get("generated_data"):
        click.echo("  (this model was trained on generated sample sessions, not real participants)")


def _parse_expressivity(text, channels) -> dict[str, float] | None:
    if not text:
        return None
    out = {}
    items = [x.strip() for x in text.split(",") if x.strip()]
    try:
        if all("=" in x for x in items):
            for x in items:
                ch, _, v = x.partition("=")
                if ch.strip() not in channels:
                    raise click.BadParameter(f"{ch.strip()}: not a channel of the model "
                                             f"({', '.join(channels)})",
                                             param_hint="--expressivity")
                out[ch.strip()] = float(v)
        else:
            if len(items) != len(channels):
                raise click.BadParameter(f"{len(items)} values for {len(channels)} channels "
                                         f"({', '.join(channels)})", param_hint="--expressivity")
            out = dict(zip(channels, map(float, items)))
    except ValueError:
        raise click.BadParameter(f"{text}: numbers expected", param_hint="--expressivity")
    for ch, v in out.items():
        if not 0 <= v <= 5:
            raise click.BadParameter(f"{ch}={v:g}: an expressivity from 0 to 5",
                                     param_hint="--expressivity")
    return out


def main(argv=None):
    try:
        cli.main(args=argv, prog_name="exertion", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(1)
    except click.ClickException as e:
        e.show()
        sys.exit(e.exit_code)
    except ExertionError as e:
        for line in str(e).splitlines() or [type(e).__name__]:
            click.echo(f"error: {line}", err=True)
        sys.exit(e.exit_code)
    except KeyboardInterrupt:
        sys.exit(130)
    except SystemExit:
        raise


if __name__ == "__main__":
    main()
