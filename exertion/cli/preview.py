"""``preview``: a motion's skeleton beside the face the model gives it."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import click

from exertion.cli.model import BUNDLED, person_options, predict_person
from exertion.cli.params import Number, OutputPath
from exertion.io.guard import check_output


@click.command()
@click.argument("motion_file", metavar="MOTION.bvh", type=click.Path(dir_okay=False))
@person_options
@click.option("--head", "head_path", type=click.Path(dir_okay=False),
              help="The avatar (glTF/GLB/VRM; default: the built-in head).")
@click.option("--variation", default=0.0, show_default=True, type=Number(0, 1),
              help="Natural variation (noise, blinks, breath events).")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0, 2**32 - 1))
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
    from exertion.annotator.app import headless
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
    offscreen = headless() or render_path is not None
    if offscreen:
        os.environ["QT_QPA_PLATFORM"] = "offscreen"
    else:
        from exertion.annotator.platform import check_display

        check_display()
    from PySide6.QtWidgets import QApplication

    from exertion.annotator.preview import Figure, PreviewWindow, render_video
    from exertion.annotator.theme import apply_theme

    app = QApplication.instance() or QApplication(sys.argv[:1])
    apply_theme(app)
    window = PreviewWindow(res, Figure(motion, skeleton), head, Path(motion_file).name,
                           threaded=render_path is None)
    window.resize(w, h)
    window.show()
    if render_path:
        app.processEvents()
        n = render_video(window, render_path, fps, app)
        got = window.size()
        window.close()
        click.echo(f"{render_path}: {n} frames at {fps:g} fps, {got.width()}x{got.height()}"
                   + ("" if (got.width(), got.height()) == (w, h) else
                      f" (the window's smallest; {w}x{h} was asked)"))
        return
    if offscreen:
        shot = Path(motion_file).with_suffix(".preview.png").name
        for _ in range(50):
            app.processEvents()
        import time

        time.sleep(1.5)
        app.processEvents()
        window.grab().save(shot)
        window.close()
        click.echo(f"no screen: saved a screenshot of the preview to {shot}")
        return
    window.toggle()
    app.exec()


COMMANDS = [preview]
