"""``elan``: a session's keys, exercises and pose sets to ELAN, and ELAN tiers
back as exercises."""

from __future__ import annotations

from pathlib import Path

import click

from exertion.cli.params import OutputPath
from exertion.cli.sources import session_tracks
from exertion.errors import InputError
from exertion.io.guard import check_output


@click.group()
def elan():
    """ELAN (.eaf) files: export keys as tiers, import exercises."""


@elan.command("export")
@click.argument("session_dir", metavar="SESSION", type=click.Path(file_okay=False, exists=True))
@click.option("-o", "--output", required=True, type=OutputPath((".eaf",)),
              help="The .eaf file to write.")
@click.option("--annotator", help="Whose keys, when several annotators keyed the session.")
def export(session_dir, output, annotator):
    """Tiers: exercises, each pose set, and one per channel (ANNOTATOR:channel, a
    span from each key to the next holding its value); the video as the
    linked media."""
    from exertion.io.elan import write_eaf
    from exertion.io.poses import load_pose_set, pose_sets
    from exertion.io.session_file import load_session

    session = load_session(session_dir)
    check_output(output, sessions=[session], suffixes=(".eaf",))
    tracks, fps, name, notes, who = session_tracks(Path(session_dir), annotator)
    keyed = {c: tr for c, tr in tracks.items() if len(tr.times)}
    sets = {n: load_pose_set(session, n) for n in pose_sets(session)}
    write_eaf(output, session, keyed, who, fps, sets)
    click.echo(f"{output}: {len(session.exercises)} exercises, {len(sets)} pose sets, "
               f"{sum(len(t.times) for t in keyed.values())} keys on {len(keyed)} channel "
               f"tiers ({name})")
    for n in notes:
        click.echo(f"  {n}")


@elan.command("import")
@click.argument("session_dir", metavar="SESSION", type=click.Path(file_okay=False, exists=True))
@click.argument("eaf", metavar="FILE.eaf", type=click.Path(dir_okay=False))
@click.option("--tier", help="The tier holding the exercises (default: 'exercises', or the "
                             "file's only tier).")
@click.option("--kind", type=click.Choice(["cardio", "strength"]), default="cardio",
              show_default=True, help="What kind of exercise the spans are.")
@click.option("--replace", is_flag=True,
              help="Replace the session's exercises (else they are added, and may not "
                   "overlap the ones there).")
def import_(session_dir, eaf, tier, kind, replace):
    """A tier's spans become [[exercises]] in session.toml (named by their
    values); the rest of the file stays as it was."""
    from exertion.io.elan import read_tier_as_exercises
    from exertion.io.session_file import load_session, replace_exercises

    session = load_session(session_dir)
    notes: list[str] = []
    new = read_tier_as_exercises(eaf, tier, kind, notes)
    duration = _video_duration(session)
    if duration is not None:
        late = [e for e in new if e.end_s > duration + LATE_S]
        if late:
            e = late[0]
            raise InputError(f"{eaf}: {e.name!r} ({e.start_s:g}-{e.end_s:g} s) runs past the "
                             f"end of the session's video ({duration:.3f} s)")
    keep = [] if replace else list(session.exercises)
    for e in new:
        for k in keep:
            if e.start_s < k.end_s and k.start_s < e.end_s:
                raise InputError(f"{eaf}: {e.name!r} ({e.start_s:g}-{e.end_s:g} s) overlaps "
                                 f"the session's {k.name!r} ({k.start_s:g}-{k.end_s:g} s); "
                                 "use --replace to replace them")
    replace_exercises(session_dir, sorted(keep + new, key=lambda e: e.start_s))
    click.echo(f"{Path(session_dir) / 'session.toml'}: {len(new)} exercises from {eaf}"
               + (" (the old ones replaced)" if replace else ""))
    for n in notes:
        click.echo(f"warning: {n}", err=True)


LATE_S = 1.0        # an exercise may end this far past the video's last frame


def _video_duration(session) -> float | None:
    if session.video is None:
        return None
    from exertion.io.inspect import video_info

    return video_info(session).duration_s


COMMANDS = [elan]
