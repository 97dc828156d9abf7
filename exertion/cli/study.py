"""``study``: a study folder's progress, per session and annotator."""

from __future__ import annotations

import click


@click.command()
@click.argument("study_dir", metavar="DIR", type=click.Path(file_okay=False, exists=True))
@click.option("--json", "as_json", is_flag=True)
def study(study_dir, as_json):
    """Per session and annotator: the share of the span keyed per channel (or
    of the pose set's poses), keys, last edit, done; and agreement over the
    pose sets keyed so far."""
    from exertion.analysis.study import progress, study_agreement
    from exertion.errors import InputError
    from exertion.io.study_file import load_study

    s = load_study(study_dir)
    rows = progress(s)
    try:
        ag = study_agreement(s)
    except InputError as e:
        ag, why = None, str(e)
    if as_json:
        from exertion.cli.params import to_json

        click.echo(to_json({"study": str(s.folder), "title": s.title, "assignments": [
            {"session": p.session, "annotator": p.annotator, "kind": p.kind,
             "pose_set": p.pose_set, "share": {k: round(v, 3) for k, v in p.share.items()},
             "keys": p.keys, "modified": p.modified, "done": p.done} for p in rows],
            "agreement": None if ag is None else {
                k: {m: round(v, 4) for m, v in r.items()} for k, r in ag.rows.items()}}))
        return
    done = sum(p.done for p in rows)
    click.echo(f"{s.title or s.folder}: {len(s.sessions)} sessions, {len(s.annotators)} "
               f"annotators, {done} of {len(rows)} assignments done")
    channels = list(rows[0].share) if rows else []
    head = "".join(f"{c[:12]:>13s}" for c in channels)
    click.echo(f"  {'session':16s}{'annotator':10s}{'what':14s}{head}{'keys':>7s}  last edit")
    for p in rows:
        what = "keys" if p.kind == "keys" else f"poses {p.pose_set}"
        shares = "".join(f"{100 * v:12.0f}%" for v in p.share.values())
        click.echo(f"  {p.session[:15]:16s}{p.annotator[:9]:10s}{what[:13]:14s}{shares}"
                   f"{p.keys:7d}  {p.modified[:16] or '-'}{'  done' if p.done else ''}")
    if ag is not None:
        o = ag.rows["overall"]
        click.echo(f"agreement over the pose sets ({len(ag.poses)} poses): ICC(2,1) "
                   f"{o['icc2_1']:.2f}, mean |difference| {o['mad_pct']:.1f} % of the range")
    else:
        click.echo(f"agreement: {why}")


COMMANDS = [study]
