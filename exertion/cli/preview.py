"""``preview``: a motion's skeleton beside the face the model gives it."""

from __future__ import annotations

from pathlib import Path

import click

from exertion.cli.model import BUNDLED, person_options, predict_person, variation_options
from exertion.cli.params import Number, OutputPath
from exertion.io.guard import check_output


@click.command()
@click.argument("motion_file", metavar="MOTION.bvh", type=click.Path(dir_okay=False))
@person_options
@click.option("--head", "head_path", type=click.Path(dir_okay=False),
              help="The avatar (glTF/GLB/VRM; default: the built-in head).")
@variation_options(0.0)
@click.option("--render", "render_path", type=OutputPath((".mp4",)), default=None,
              help="Write the view frame by frame to this H.264 video instead of showing it.")
@click.option("--fps", default=30.0, show_default=True, type=Number(1, 120, "fps"),
              help="Frame rate of --render.")
@click.option("--size", default="1024x700", show_default=True, metavar="WxH",
              help="Window (and video) size.")
def preview(motion_file, model_dir, age, sex, height, weight, training_level, expressivity,
            loads, rcn0, mapping, head_path, variation, seed, render_path, fps, size):
    """Play a motion's skeleton (drag to orbit) beside its predicted face, with the
    channel curves, a playhead and readouts of heart rate, rcn, VO2, respiration
    and energy; or --render it to an MP4 for papers and reviews."""
    from exertion.annotator.preview import run_preview
    from exertion.io.bvh import read_bvh
    from exertion.trainer.skeleton import map_skeleton
    from exertion.viewer.load import open_head

    try:
        w, h = (int(x) for x in size.lower().split("x"))
        if not (320 <= w <= 4096 and 240 <= h <= 4096):
            raise ValueError
    except ValueError:
        raise click.BadParameter(f"{size}: expected WxH, 320x240 to 4096x4096",
                                 param_hint="--size") from None
    if render_path:
        check_output(render_path, inputs=[motion_file, head_path, mapping], suffixes=(".mp4",))
    res, _, _ = predict_person(motion_file, model_dir, age, sex, height, weight,
                               training_level, expressivity, loads, rcn0, mapping,
                               variation=variation, seed=seed)
    motion = read_bvh(motion_file)
    skeleton = map_skeleton(motion, mapping)
    head = open_head(head_path)
    if model_dir is None:
        click.echo(BUNDLED)
    click.echo(run_preview(res, motion, skeleton, head, Path(motion_file).name, (w, h),
                           render_path, fps))


COMMANDS = [preview]
