"""``motion``: mechanical work and power of a BVH motion, and how its
skeleton was understood."""

from __future__ import annotations

import click

from exertion.cli.params import HEIGHT, Number, OutputPath, height_cm, parse_loads, to_json
from exertion.io.bvh import read_bvh
from exertion.io.guard import check_output
from exertion.trainer.biomech import METHODS, motion_work, write_work_csv
from exertion.trainer.skeleton import map_skeleton


def _print_skeleton(sk, height_m: float | None) -> None:
    click.echo(f"up axis      {sk.up_name}" + (" (detected from the motion)" if sk.up_detected
                                                else ""))
    click.echo(f"height       {sk.height_units:.2f} file units standing ({sk.units}; "
               f"{sk.height_method})")
    if height_m:
        click.echo(f"scale        {height_m / sk.height_units:.5f} m per file unit "
                   f"(body height {height_m:.2f} m)")
    for note in sk.notes:
        click.echo(f"note         {note}")
    click.echo("point        joint (how)")
    for point, where in sk.describe().items():
        click.echo(f"  {point:11s}{where}")


@click.command()
@click.argument("motion_file", metavar="MOTION.bvh", type=click.Path(dir_okay=False))
@click.option("--height", type=HEIGHT, help="Body height, m (or cm).")
@click.option("--weight", type=Number(15, 300, "kg"), help="Body mass, kg.")
@click.option("--sex", type=click.Choice(["m", "f", "male", "female"]))
@click.option("--load", "loads", multiple=True, metavar="WHERE=KG",
              help="A carried load: left=5, right=5 or back=10 (repeat).")
@click.option("--method", default="segments", show_default=True, type=click.Choice(METHODS))
@click.option("--step", default=1.0, show_default=True, type=Number(0.01, 600, "s"),
              help="Work step in s.")
@click.option("--mapping", type=click.Path(dir_okay=False), help="Joint mapping (TOML).")
@click.option("--skeleton", is_flag=True, help="Print which joint became which body point, "
              "the up axis and the units found (no work without --height etc.).")
@click.option("--json", "as_json", is_flag=True)
@click.option("-o", "--output", type=OutputPath((".csv",)), help="Per-second CSV.")
def motion(motion_file, height, weight, sex, loads, method, step, mapping, skeleton, as_json,
           output):
    """Mechanical work and power of a BVH motion (per second and per frame)."""
    h_m = height_cm(height) / 100 if height is not None else None
    if output:
        check_output(output, inputs=[motion_file, mapping], suffixes=(".csv",))
    m = read_bvh(motion_file)
    if skeleton:
        sk = map_skeleton(m, mapping)
        if as_json and None in (height, weight, sex):
            click.echo(to_json(sk.to_dict()))
            return
        if not as_json:
            _print_skeleton(sk, h_m)
        if None in (height, weight, sex):
            return
    missing = [n for n, v in (("--height", height), ("--weight", weight), ("--sex", sex))
               if v is None]
    if missing:
        raise click.UsageError(f"missing {', '.join(missing)} (the body the motion is "
                               "scaled to), or give --skeleton alone")
    r = motion_work(m, h_m, weight, "male" if sex in ("m", "male") else "female",
                    parse_loads(loads), mapping, step, method)
    if output:
        write_work_csv(r, output)
    if as_json:
        click.echo(to_json(r.summary(with_steps=True)))
        return
    s = r.summary()
    click.echo(f"{motion_file}: {s['frames']} frames at {s['rate_hz']:g} Hz, "
               f"{s['duration_s']:.1f} s")
    for note in s["notes"]:
        click.echo(f"  {note}")
    click.echo(f"work ({method}, {step:g} s steps): {s['work_j']:.0f} J, mean power "
               f"{s['mean_power_w']:.0f} W, peak {s['peak_frame_power_w']:.0f} W per frame")
    if s["work_j_per_kg_per_m"] is not None:
        click.echo(f"travelled {s['distance_m']:.2f} m: {s['work_j_per_kg_per_m']:.2f} J/kg/m")
    if output:
        click.echo(f"per-second work and power: {output}")


COMMANDS = [motion]
