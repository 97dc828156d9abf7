"""``head``: render a head with channel values (to check its mapping)."""

from __future__ import annotations

import click

from exertion.cli.params import Number, OutputPath
from exertion.io.figures import save_image
from exertion.io.guard import check_output
from exertion.viewer.load import open_head, parse_settings


@click.command()
@click.argument("file", required=False, type=click.Path(dir_okay=False))
@click.option("--set", "settings", multiple=True, metavar="CHANNEL=VALUE",
              help="A channel value from 0 to 1 (repeat for several).")
@click.option("--mapping", type=click.Path(dir_okay=False),
              help="Channel mapping file (TOML) instead of the ARKit default.")
@click.option("-o", "--output", default="preview.png", show_default=True,
              type=OutputPath((".png",)), help="PNG file to write.")
@click.option("--size", default=512, show_default=True, type=click.IntRange(64, 4096))
@click.option("--turn", default=0.0, type=Number(-360, 360, "degrees"),
              help="Turn the view around the head, degrees.")
@click.option("--mapping-report", is_flag=True,
              help="Print which morph targets each channel drives (and which channels "
                   "found nothing), and render nothing.")
def head(file, settings, mapping, output, size, turn, mapping_report):
    """Render a head (the default, or a glTF/GLB/VRM FILE) with channel values.

    Artists use it to check a head's mapping, e.g.
    exertion head face.glb --set mouth_open=0.8 --set brows=1 -o preview.png
    exertion head avatar.vrm --mapping-report
    """
    from exertion.viewer.render import HeadRenderer  # OpenGL: only when rendering

    values = parse_settings(settings)
    if mapping_report:
        click.echo(open_head(file, mapping).mapping_report())
        return
    check_output(output, inputs=[file, mapping], suffixes=(".png",))
    h = open_head(file, mapping)
    unknown = sorted(set(values) - set(h.mapping))
    if unknown:
        raise click.BadParameter(f"unknown channel {unknown[0]!r} (channels: "
                                 f"{', '.join(h.mapping)})", param_hint="--set")
    with HeadRenderer(h, size, size, samples=4, turn_deg=turn) as r:
        save_image(r.render(values), output)
    targets = h.target_weights(values)
    shown = ", ".join(f"{k}={v:g}" for k, v in sorted(targets.items()) if v) or "rest pose"
    click.echo(f"{output}: {h.name} ({h.vertex_count} vertices, {len(h.target_names)} morph "
               f"targets), {shown}")


COMMANDS = [head]
