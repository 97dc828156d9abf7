"""``live``: a motion's face streamed to an engine or avatar app, in real time."""

from __future__ import annotations

import socket
import sys
import time

import click
import numpy as np

from exertion.cli.model import BUNDLED, person_options, predict_person
from exertion.cli.params import Number
from exertion.errors import InputError


@click.command()
@click.argument("motion_file", metavar="MOTION.bvh", type=click.Path(dir_okay=False))
@person_options
@click.option("--vmc", "vmc", metavar="HOST:PORT", default=None,
              help="Send VMC protocol bundles (OSC/UDP) there (default 127.0.0.1:39539 when "
                   "no --livelink is given).")
@click.option("--livelink", metavar="HOST:PORT", default=None,
              help="Send Live Link Face packets (Unreal's ARKit face plugin) there "
                   "(port 11111 if none is given).")
@click.option("--names", default="arkit", show_default=True, metavar="arkit|vrm|FILE",
              help="VMC shape names: ARKit's PerfectSync names, VRM 0 presets, or a TOML "
                   "file's [names] table.")
@click.option("--subject", default="exertion", show_default=True,
              help="The Live Link subject name.")
@click.option("--speed", default=1.0, show_default=True, type=Number(0.01, 100, "x"),
              help="Play faster or slower than real time.")
@click.option("--loop", is_flag=True, help="Start the motion over at its end.")
@click.option("--duration", type=Number(0.001, 1e7, "s"), default=None,
              help="Stop after this many seconds of streaming.")
@click.option("--variation", default=0.5, show_default=True, type=Number(0, 1),
              help="Natural variation (noise, blinks, breath events); 0: exactly predict's "
                   "curves.")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0, 2**32 - 1),
              help="The variation's seed.")
def live(motion_file, model_dir, age, sex, height, weight, training_level, expressivity,
         loads, rcn0, mapping, vmc, livelink, names, subject, speed, loop, duration, variation,
         seed):
    """Stream a motion's blend-shape weights frame by frame, paced by a clock:
    VMC (VSeeFace, Warudo, EVMC4U, VMC4UE, VMC4B) and/or Live Link Face
    (Unreal). Ctrl+C ends it.

    \b
    exertion live walk.bvh --age 30 --sex f --height 1.7 --weight 60 \\
        --training-level 5 --vmc 127.0.0.1:39539
    """
    from exertion.arkit import ALL, shape_weights
    from exertion.io.live import (LIVELINK_PORT, VMC_PORT, VmcEncoder, livelink_packet,
                                  parse_address, shape_values, stream_names)
    from exertion.pacing import Pacer

    if vmc is None and livelink is None:
        vmc = f"127.0.0.1:{VMC_PORT}"
    targets = []
    if vmc is not None:
        targets.append(("vmc", parse_address(vmc, VMC_PORT, "--vmc")))
    if livelink is not None:
        targets.append(("livelink", parse_address(livelink, LIVELINK_PORT, "--livelink")))
    name_map = stream_names(names)
    res, _, _ = predict_person(motion_file, model_dir, age, sex, height, weight,
                               training_level, expressivity, loads, rcn0, mapping,
                               variation=variation, seed=seed)
    n = len(res.time_s)
    if n == 0:
        raise InputError(f"{motion_file}: no frames to stream")
    fps = (n - 1) / res.time_s[-1] if n > 1 and res.time_s[-1] > 0 else 30.0
    channels = list(res.curves)
    curves = np.column_stack([res.curves[c] for c in channels])
    first = shape_values(name_map, dict(zip(channels, curves[0])))
    shape_names = list(first)
    if not shape_names and any(k == "vmc" for k, _ in targets):
        raise InputError(f"--names {names}: none of the model's channels "
                         f"({', '.join(channels)}) has a name there")
    encoder = VmcEncoder(shape_names)
    arkit = np.zeros((n, len(ALL)))
    for name, col in shape_weights({c: curves[:, i] for i, c in enumerate(channels)}).items():
        arkit[:, ALL.index(name)] = col
    try:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    except OSError as e:
        raise InputError(f"cannot open a UDP socket: {e}") from None
    if model_dir is None:
        click.echo(BUNDLED, err=True)
    where = ", ".join(f"{k} {h}:{p}" for k, (h, p) in targets)
    click.echo(f"{motion_file}: {n} frames at {fps:.4g} fps x{speed:g} -> {where} "
               f"({len(shape_names)} VMC names: {', '.join(shape_names)})", err=True)
    pacer = Pacer(fps * speed)
    tty = sys.stderr.isatty()
    i = 0
    last_status = time.perf_counter()
    errors = 0
    try:
        while loop or i < n:
            frame = i % n
            pacer.wait(i)
            if duration is not None and (i / (fps * speed)) >= duration:
                break
            for kind, addr in targets:
                if kind == "vmc":
                    row = shape_values(name_map, dict(zip(channels, curves[frame])))
                    data = encoder.bundle([row[k] for k in shape_names])
                else:
                    data = livelink_packet(arkit[frame], i, fps, subject)
                try:
                    sock.sendto(data, addr)
                except OSError:
                    errors += 1     # nobody listening yet (ICMP refused): keep going
            i += 1
            now = time.perf_counter()
            if tty and now - last_status > 0.5:
                last_status = now
                sys.stderr.write(f"\r{pacer.sent} frames sent, {pacer.rate():.1f}/s, "
                                 f"{pacer.late} late   ")
                sys.stderr.flush()
    except KeyboardInterrupt:
        pass
    finally:
        sock.close()
    if tty:
        sys.stderr.write("\n")
    click.echo(f"{pacer.sent} frames sent, {pacer.rate():.1f}/s (asked {fps * speed:.4g}), "
               f"{pacer.late} late" + (f", {errors} not delivered" if errors else ""), err=True)


COMMANDS = [live]
