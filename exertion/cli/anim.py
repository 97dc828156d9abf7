"""``anim``: keyed or predicted curves as animation files animators open."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from exertion.cli.params import Number, OutputPath
from exertion.cli.sources import session_tracks
from exertion.errors import InputError
from exertion.io.guard import check_output

SUFFIXES = (".glb", ".gltf", ".csv", ".anim", ".fbx")


def _prediction_tracks(path: Path):
    from exertion.io.anim import read_curve_file
    from exertion.trainer.predict import STATE
    from exertion.track import Track

    notes: list[str] = []
    t, channels = read_curve_file(path, not_channels=STATE, notes=notes)
    fps = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 30.0
    return ({c: Track(t, v, "linear") for c, v in channels.items()}, round(fps, 6),
            path.stem, notes)


def target_weights(head) -> dict[str, list[tuple[str, float]]]:
    """morph target -> [(channel, weight)]: the head's mapping inverted."""
    out: dict[str, list] = {}
    for channel, entries in head.mapping.items():
        for target, w in entries:
            out.setdefault(target, []).append((channel, w))
    return out


@click.command()
@click.argument("source", type=click.Path(exists=True))
@click.option("-o", "--output", required=True, type=OutputPath(SUFFIXES),
              help="What to write, by its ending: .glb/.gltf (the head with its morph-target "
                   "animation), .csv (Live Link Face), .anim (Maya), .fbx (through Blender).")
@click.option("--head", "head_path", type=click.Path(dir_okay=False),
              help="The head for .glb/.gltf/.fbx and the target names of .anim: a .glb, "
                   ".gltf or .vrm (written whole, the animation added on its own meshes) or, "
                   "through Blender, an .fbx (default: the built-in head; .anim without it "
                   "uses ARKit's names).")
@click.option("--mapping", type=click.Path(dir_okay=False),
              help="Channel mapping file (TOML) for --head.")
@click.option("--annotator", help="Whose keys, when SOURCE is a session keyed by several.")
@click.option("--fps", type=Number(1, 240, "frames per second"), default=None,
              help="Frame rate of .csv rows, .anim frames and --every-frame keys (default: "
                   "the source's).")
@click.option("--every-frame", is_flag=True,
              help=".glb/.gltf: a linear key on every frame instead of the keys themselves "
                   "(for clients that ignore cubic tangents, such as Blender's importer).")
def anim(source, output, head_path, mapping, annotator, fps, every_frame):
    """Curves as an animation file: SOURCE is a session folder (an annotator's
    keyed curves) or exertion predict's curves.csv / curves.json.

    \b
    exertion anim my-session -o face.glb --annotator alice
    exertion anim curves.csv -o take.csv     (Live Link Face, for Unreal)
    """
    from exertion.interpolation import sample
    from exertion.keyframes import combine, frame_times
    from exertion.keyframes import every_frame as frames_keys

    src = Path(source)
    out = Path(output)
    check_output(out, inputs=[source, head_path, mapping], suffixes=SUFFIXES)
    if src.is_dir():
        tracks, src_fps, name, notes, _ = session_tracks(src, annotator)
    else:
        if annotator:
            raise click.BadParameter("only for a session SOURCE", param_hint="--annotator")
        tracks, src_fps, name, notes = _prediction_tracks(src)
    fps = float(fps or src_fps)
    keyed = {c: tr for c, tr in tracks.items() if len(tr.times)}
    if not keyed:
        raise InputError(f"{source}: no keys to animate")
    suffix = out.suffix.lower()
    if suffix == ".csv":
        from exertion.io.anim import write_livelink_csv

        lo = min(tr.times[0] for tr in keyed.values())
        hi = max(tr.times[-1] for tr in keyed.values())
        times = frame_times(lo, hi, fps, end=False)
        curves = {c: sample(tr.times, tr.values, times, tr.interpolation)
                  for c, tr in keyed.items()}
        write_livelink_csv(times, curves, out)
        click.echo(f"{out}: {len(times)} frames at {fps:g} fps, Live Link Face CSV ({name})")
    else:
        from exertion.viewer.load import open_head

        head = open_head(head_path, mapping) if (head_path or suffix != ".anim") else None
        if head is not None:
            weights = target_weights(head)
        else:
            from exertion.arkit import CHANNELS

            weights = {}
            for c, entries in CHANNELS.items():
                for shape, w in entries:
                    weights.setdefault(shape[0].lower() + shape[1:], []).append((c, w))
        weights = {t: e for t, e in weights.items() if any(c in keyed for c, _ in e)}
        if not weights:
            raise InputError(f"{source}: none of its channels ({', '.join(keyed)}) drives a "
                             "target of the head")
        if suffix == ".anim":
            from exertion.io.anim import write_maya_anim

            sets = {t: combine(tracks, {t: e}, fps) for t, e in weights.items()}
            write_maya_anim(sets, out, fps)
            click.echo(f"{out}: {len(sets)} blendShape weights, "
                       f"{sum(len(s.times) for s in sets.values())} keys ({name})")
        else:
            keys = combine(tracks, weights, fps)
            if suffix == ".fbx" or every_frame:    # FBX is baked per frame by Blender
                keys = frames_keys(keys, fps)
            if suffix == ".fbx":
                from exertion.viewer.fbx import write_fbx

                write_fbx(head, keys, out, name, fps)
            else:
                from exertion.viewer.gltf_write import write_animation

                write_animation(head, keys, out, name)
            click.echo(f"{out}: {head.name} with {len(keys.values)} animated morph targets, "
                       f"{len(keys.times)} keys ({keys.interpolation.lower()}) from {name}"
                       + (f"; {keys.note}" if keys.note else ""))
            if keys.interpolation == "CUBICSPLINE":
                click.echo("  cubic keys: exact in glTF players; Blender's importer gives them "
                           "its own handles between keys (--every-frame for Blender)")
    for n in notes:
        click.echo(f"  {n}")


COMMANDS = [anim]
