"""The ``exertion`` command line: a thin layer over the library.

Each command group lives in its own module and only parses, calls the
library and prints. Errors print one line without a traceback: exit 2 for
bad input the user can fix, 1 for other failures; anything unforeseen is
``internal error: ...`` with a crash report (``--debug`` shows the
traceback instead).
"""

from __future__ import annotations

import os
import sys

import click

from exertion._version import __version__
from exertion.cli import (anim, annotate, assist, devices, elan, hr, keyings, live, model,
                          motion, preview, session, study, viewer)
from exertion.errors import ExertionError
from exertion.io.crash import one_line, write_crash_report


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="exertion")
@click.option("--debug", is_flag=True, help="Show tracebacks of internal errors.")
def cli(debug):
    """Key, export and learn the facial expression of physical effort.

    A session is a folder with a session.toml (participant, media, heart-rate
    log, exercises, sync) and annotations/<annotator>.json files.
    """


for _module in (session, hr, annotate, assist, keyings, motion, model, live, preview, viewer,
                anim, elan, study, devices):
    for _command in _module.COMMANDS:
        cli.add_command(_command)


def _debug(argv: list[str]) -> bool:
    """``--debug`` before the command's name (or EXERTION_DEBUG=1)."""
    for a in argv:
        if a == "--debug":
            return True
        if not a.startswith("-"):
            break
    return os.environ.get("EXERTION_DEBUG", "") not in ("", "0")


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        cli.main(args=argv, prog_name="exertion", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(1)
    except click.UsageError as e:
        where = f" (see '{e.ctx.command_path} --help')" if e.ctx is not None else ""
        click.echo(f"error: {' '.join(e.format_message().split())}{where}", err=True)
        sys.exit(e.exit_code)
    except click.ClickException as e:
        click.echo(f"error: {' '.join(e.format_message().split())}", err=True)
        sys.exit(e.exit_code)
    except ExertionError as e:
        for line in str(e).splitlines() or [type(e).__name__]:
            click.echo(f"error: {line}", err=True)
        sys.exit(e.exit_code)
    except KeyboardInterrupt:
        sys.exit(130)
    except (SystemExit, click.exceptions.Exit):
        raise
    except Exception as e:
        if _debug(argv):
            raise
        try:
            report = f"details in {write_crash_report(e, argv)}"
        except OSError as w:
            report = f"no crash report: {w.strerror or w}"
        click.echo(f"internal error: {one_line(e)} ({report})", err=True)
        sys.exit(1)
