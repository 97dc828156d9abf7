"""``annotate`` and ``demo``: the keying window (Qt is imported only when
one of them runs)."""

from __future__ import annotations

import sys

import click

from exertion.cli.params import Number, OutputPath


def _app():
    from exertion.annotator import app  # Qt: only for the commands that open a window

    return app


@click.command()
@click.argument("session", type=click.Path(file_okay=False), required=False)
@click.option("--annotator", help="Your name (remembered for next time).")
@click.option("--study", "study_dir", type=click.Path(file_okay=False),
              help="With --next: a study folder (study.toml) instead of a SESSION.")
@click.option("--next", "next_", is_flag=True,
              help="Open this annotator's next unfinished assignment of --study.")
@click.option("--poses", "poses_name", help="Blind mode on a pose set (exertion poses).")
@click.option("--screenshot", type=OutputPath((".png",)),
              help="Save a screenshot of the window (with --quit-after).")
@click.option("--quit-after", type=Number(0, 86400, "s"), help="Close after this many seconds.")
@click.option("--model", metavar="DIR|default",
              help="Show this model's prediction as dashed ghost curves (G toggles them).")
@click.option("--proposals", metavar="LAYER|none",
              help="The proposal layer to show (exertion assist; default: the newest).")
@click.option("--head", "head_path", type=click.Path(dir_okay=False),
              help="The avatar: a glTF/GLB/VRM head with morph targets, or 'default' for "
                   "the built-in head; remembered for the session (default: the session's "
                   "[avatar], else the built-in head).")
def annotate(session, annotator, study_dir, next_, poses_name, screenshot, quit_after, model,
             proposals, head_path):
    """Key a session: the participant video beside the avatar.

    Every change of a channel at the current time becomes a key; work is
    journaled edit by edit and autosaved. Keys: F1 in the window. Key
    bindings file: the keys.toml in exertion's config folder
    (e.g. ~/.config/exertion/keys.toml): [keys] undo = "Ctrl+Z".
    """
    if study_dir or next_:
        if not (study_dir and next_) or session:
            raise click.UsageError("--study DIR --next opens the next assignment (no SESSION)")
        session, poses_name = _next(study_dir, annotator)
        if poses_name and proposals is None:
            proposals = "none"
    elif session is None:
        raise click.UsageError("give a SESSION (or --study DIR --next)")
    sys.exit(_app().run(session, annotator, poses_name, screenshot, quit_after, model,
                        proposals, head_path))


def _next(study_dir, annotator):
    """(session folder, pose set or None) of the annotator's next unfinished
    assignment; the name is needed to know whose it is."""
    from exertion.analysis.study import next_assignment
    from exertion.errors import InputError
    from exertion.io.study_file import load_study

    if not annotator:
        from exertion.annotator.settings import remembered_annotator

        annotator = remembered_annotator()
    if not annotator:
        raise click.UsageError("--study --next needs --annotator NAME (whose assignments)")
    study = load_study(study_dir)
    if annotator not in study.annotators:
        raise InputError(f"{study_dir}: {annotator!r} is not one of the study's annotators "
                         f"({', '.join(study.annotators)})")
    a = next_assignment(study, annotator)
    if a is None:
        raise InputError(f"{study_dir}: {annotator} has finished every assignment")
    click.echo(f"next for {annotator}: {a.session}"
               + (f", pose set {a.pose_set}{' (blind)' if a.blind else ''}" if a.pose_set
                  else ", a full keying"), err=True)
    return str(study.session_folder(a.session)), (a.pose_set if a.kind == "poses" else None)


@click.command()
@click.option("--annotator", help="Your name (remembered for next time).")
@click.option("--sample", default="cardio", type=click.Choice(["cardio", "strength"]),
              show_default=True)
@click.option("--screenshot", type=OutputPath((".png",)))
@click.option("--quit-after", type=Number(0, 86400, "s"))
def demo(annotator, sample, screenshot, quit_after):
    """Open a bundled sample session (copied to your data folder) to key."""
    app = _app()
    folder = app.prepare_demo(sample)
    click.echo(f"demo session: {folder}")
    sys.exit(app.run(folder, annotator, None, screenshot, quit_after))


COMMANDS = [annotate, demo]
