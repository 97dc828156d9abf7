"""``hr``: what a heart-rate log holds."""

from __future__ import annotations


import click

from exertion.cli.params import fmt_s, to_json
from exertion.io.hr import read_hr_log
from exertion.io.session_file import HR_FORMATS


@click.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--format", "fmt", default="auto", show_default=True,
              type=click.Choice(HR_FORMATS))
@click.option("--json", "as_json", is_flag=True, help="Strict JSON (no NaN or Infinity).")
def hr(file, fmt, as_json):
    """Read a heart-rate log: format, start, duration, samples, HR, fields, warnings."""
    log = read_hr_log(file, fmt)
    s = log.summary()
    if as_json:
        click.echo(to_json(s))
        return
    click.echo(f"{file}: {s['format']} log, start {s['start'] or 'unknown'}, "
               f"{fmt_s(s['duration_s'])} ({s['samples']} samples)")
    click.echo(f"heart rate   min {s['hr_min']:.0f}  mean {s['hr_mean']:.1f}  "
               f"max {s['hr_max']:.0f} bpm")
    click.echo(f"fields       {', '.join(s['fields'])}")
    for w in s["warnings"]:
        click.echo(f"warning      {w}")


COMMANDS = [hr]
