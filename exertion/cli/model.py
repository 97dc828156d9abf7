"""``train``, ``predict`` and ``onnx``: expression models."""

from __future__ import annotations

import sys

import click
from tqdm import tqdm

from exertion.cli.params import (HEIGHT, Number, OutputPath, height_cm, parse_expressivity,
                                 parse_loads)
from exertion.io.bvh import read_bvh
from exertion.io.guard import check_output
from exertion.session import Participant
from exertion.trainer.build import build_model
from exertion.trainer.modelfile import load_model
from exertion.trainer.onnx_export import export_onnx
from exertion.trainer.predict import load_default_model, predict_motion, write_prediction
from exertion.trainer.report import THESIS_RMSE
from exertion.trainer.training import SHORT_LABELS

BUNDLED = ("model: the bundled default, trained by exertion on its generated sample sessions "
           "(not real participants); pass --model for your own")


def _names(text: str | None) -> list[str] | None:
    return [c.strip() for c in text.split(",") if c.strip()] if text else None


@click.command()
@click.argument("tables", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True,
              type=OutputPath(folder=True, marker="manifest.json"),
              help="Model folder to write (manifest.json, arrays.npz, report.html).")
@click.option("--channels", help="Comma-separated channels (default: all in the tables).")
@click.option("--inputs", default="work_j,power_w,rcn,epoc", show_default=True,
              help="Input columns; those missing in over 10 % of rows are left out.")
@click.option("--jobs", default=1, show_default=True, type=click.IntRange(1, 64),
              help="Parallel workers for the search.")
@click.option("--max-rows", default=2000, show_default=True, type=click.IntRange(100, 10**6),
              help="Rows used (thinned evenly in time beyond this).")
@click.option("--metabolic", type=click.Choice(["published", "fitted"]), default="published",
              show_default=True, help="The model's heart-rate part: the thesis's published "
              "formula (physiology-checked default) or the formula refitted to these tables.")
@click.option("--scheduler", metavar="tcp://HOST:PORT", default=None,
              help="Run the C/gamma search on this Dask cluster (pip install "
                   "'exertion[cluster]'); --jobs is then the cluster's.")
def train(tables, output, channels, inputs, jobs, max_rows, metabolic, scheduler):
    """Learn one expression model per channel from training tables; write the
    model and its report (CV tables, curves, heart rate)."""
    out = check_output(output, inputs=tables, folder=True)
    if scheduler:
        from exertion.trainer.cluster import check_scheduler

        check_scheduler(scheduler)      # before the progress bar: a bad address is one line
    bars = []    # made once the tables are checked, so an error is the only line

    def start(n):
        bars.append(tqdm(total=n + 1, desc="train", unit="model", file=sys.stderr))

    def tick(what):
        bars[0].set_postfix_str(what)
        bars[0].update()
    try:
        built = build_model(tables, out, _names(inputs) or [], _names(channels), jobs,
                            max_rows, metabolic, tick, start, scheduler)
    finally:
        for b in bars:
            b.close()
    res = built.result
    for note in res.notes:
        click.echo(note, err=True)
    click.echo(f"{output}: {len(res.fits)} channel models on {', '.join(res.inputs)} "
               f"({len(res.rows['key'])} rows, {res.seconds:.0f} s; search "
               f"{res.search.get('where', 'here')})")
    header = "  ".join(f"{SHORT_LABELS[m]:>14s}" for m in res.cv[res.channels[0]])
    for scheme in res.schemes:
        click.echo(f"CV RMSE (0-100), {scheme}:")
        click.echo(f"  {'':15s}{header}  thesis")
        for ch in res.channels:
            vals = "  ".join(f"{v[scheme]:14.1f}" for v in res.cv[ch].values())
            click.echo(f"  {ch:15s}{vals}  {THESIS_RMSE.get(ch, float('nan')):6.2f}")
    click.echo(f"report: {built.report}")


PERSON_OPTIONS = [
    click.option("--model", "model_dir", type=click.Path(file_okay=False),
                 help="Model folder (default: the model bundled with exertion)."),
    click.option("--age", type=Number(5, 110, "years"), required=True, help="Years."),
    click.option("--sex", type=click.Choice(["m", "f", "male", "female"]), required=True),
    click.option("--height", type=HEIGHT, required=True, help="Body height, m (or cm)."),
    click.option("--weight", type=Number(15, 300, "kg"), required=True, help="Body mass, kg."),
    click.option("--training-level", type=Number(0, 10), required=True,
                 help="0-10, the heart-rate monitor's activity class."),
    click.option("--expressivity", default=None, metavar="V,V,..|CH=V,..",
                 help="Per-channel gain (1 = the training participants' average); values in "
                      "the model's channel order or channel=value pairs."),
    click.option("--load", "loads", multiple=True, metavar="WHERE=KG",
                 help="A carried load: left=5, right=5 or back=10 (repeat)."),
    click.option("--rcn0", type=Number(0, 1), default=0.05, show_default=True,
                 help="Starting normalised heart rate (0 = resting)."),
    click.option("--mapping", type=click.Path(dir_okay=False), help="Joint mapping (TOML)."),
]


def variation_options(default: float):
    """--variation (natural variation, trainer/variation.py) and --seed."""
    def apply(f):
        f = click.option("--seed", default=0, show_default=True,
                         type=click.IntRange(0, 2**32 - 1),
                         help="The variation's seed: the same seed, the same face.")(f)
        return click.option("--variation", default=default, show_default=True,
                            type=Number(0, 1),
                            help="Natural variation: seeded noise, blinks (a blink curve) and "
                                 "breath events (mouth_expiration and swallow curves); 0 is "
                                 "the plain prediction.")(f)
    return apply


def person_options(f):
    """The options that say who moves (as ``predict`` takes them)."""
    for option in reversed(PERSON_OPTIONS):
        f = option(f)
    return f


def predict_person(motion_file, model_dir, age, sex, height, weight, training_level,
                   expressivity, loads, rcn0, mapping, repeat=1, variation=0.0, seed=0):
    """(Prediction, model, character) for a motion and the person options."""
    h_cm = height_cm(height)
    model = load_model(model_dir) if model_dir else load_default_model()
    gains = parse_expressivity(expressivity, model.channels)
    load_kg = parse_loads(loads)
    p = Participant("character", "male" if sex in ("m", "male") else "female", age, h_cm,
                    weight, training_level)
    res = predict_motion(model, read_bvh(motion_file), p, load_kg, gains, rcn0, mapping,
                         repeat, variation, seed)
    character = {"age": age, "sex": p.sex, "height_cm": h_cm, "weight_kg": weight,
                 "training_level": training_level, "expressivity": gains, "loads_kg": load_kg}
    return res, model, character


@click.command()
@click.argument("motion_file", metavar="MOTION.bvh", type=click.Path(dir_okay=False))
@person_options
@click.option("--repeat", default=1, show_default=True, type=click.IntRange(1, 1000),
              help="Play the motion this many times back to back (a looped clip).")
@variation_options(0.0)
@click.option("-o", "--output", required=True, type=OutputPath((".csv", ".json")),
              help="curves.csv or curves.json (per frame).")
def predict(motion_file, model_dir, age, sex, height, weight, training_level, expressivity,
            loads, rcn0, mapping, repeat, variation, seed, output):
    """Blend-shape curves, heart rate and metabolism per frame of a motion."""
    check_output(output, inputs=[motion_file, mapping], suffixes=(".csv", ".json"))
    res, model, character = predict_person(motion_file, model_dir, age, sex, height, weight,
                                           training_level, expressivity, loads, rcn0,
                                           mapping, repeat, variation, seed)
    if variation:
        character["variation"] = {"amount": variation, "seed": seed}
    write_prediction(res, output, motion_file, model, character)
    if model_dir is None:
        click.echo(BUNDLED)
    for note in res.notes:
        click.echo(f"  {note}")
    s = res.summary()
    hr0, hr1, hr_peak = s["hr"]
    click.echo(f"{motion_file}: {s['frames']} frames, {s['duration_s']:.1f} s; heart rate "
               f"{hr0:.0f} -> {hr1:.0f} bpm (peak {hr_peak:.0f}), rcn {s['rcn'][0]:.2f} -> "
               f"{s['rcn'][1]:.2f}")
    click.echo("channel           first quarter  last quarter   peak   (0-100)")
    for ch, (first, last, peak) in s["channels"].items():
        click.echo(f"  {ch:15s} {100 * first:12.1f} {100 * last:13.1f} {100 * peak:6.1f}")
    click.echo(f"curves: {output}")


@click.command("onnx")
@click.argument("model_dir", required=False, type=click.Path(file_okay=False))
@click.option("-o", "--output", required=True, type=OutputPath((".onnx",)),
              help="The .onnx file to write.")
def onnx_cmd(model_dir, output):
    """Export a model (default: the bundled one) as ONNX for game engines."""
    check_output(output, suffixes=(".onnx",))
    model = load_model(model_dir) if model_dir else load_default_model()
    path = export_onnx(model, output)
    click.echo(f"{path}: ONNX (opset 17), {path.stat().st_size // 1024} KB")
    c = len(model.channels)
    click.echo(f"  in:  inputs [N, {len(model.inputs)}] float32 = {', '.join(model.inputs)}; "
               f"expressivity [{c}] float32; face_in [N, {c}] float32 (last frame's face); "
               "dt [1] float32 (s)")
    click.echo(f"  out: channels [N, {c}] float32 in [0, 1] = {', '.join(model.channels)} "
               f"(the drive); face [N, {c}] float32 (to show, and to pass back as face_in; "
               "first frame: face_in 0, dt 1e9)")
    if model.provenance.get("generated_data"):
        click.echo("  (this model was trained on generated sample sessions, not real participants)")


COMMANDS = [train, predict, onnx_cmd]
