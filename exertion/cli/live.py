"""``live``: a motion's face streamed to an engine or avatar app, in real time."""

from __future__ import annotations

import sys
import time

import click
import numpy as np

from exertion.cli.model import BUNDLED, person_options, predict_person, variation_options
from exertion.cli.params import Number
from exertion.errors import InputError
from exertion.io.live import UdpOut

MAX_SUBJECT = 255      # bytes of a Live Link subject name (a packet stays one datagram)


@click.command()
@click.argument("motion_file", metavar="[MOTION.bvh]", required=False,
                type=click.Path(dir_okay=False))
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
@click.option("--device-id", metavar="UUID", default=None,
              help="The Live Link source's device id (default: this machine's, the same "
                   "every run).")
@click.option("--speed", default=1.0, show_default=True, type=Number(0.01, 100, "x"),
              help="Play faster or slower than real time.")
@click.option("--loop", is_flag=True, help="Start the motion over at its end.")
@click.option("--duration", type=Number(0.001, 1e7, "s"), default=None,
              help="Stop after this many seconds of streaming.")
@variation_options(0.5)
@click.option("--power-from", metavar="osc://[HOST]:PORT", default=None,
              help="No motion file: listen there for a game's /exertion/power messages (W per "
                   "character) and answer each tick with /exertion/weights.")
@click.option("--motion-from", metavar="vmc://[HOST]:PORT", default=None,
              help="No motion file: the skeleton a VMC performer (a body-tracking app) streams "
                   "there drives the face, frame by frame.")
@click.option("--characters", default=1, show_default=True, type=click.IntRange(1, 100000),
              help="With --power-from: how many characters (Live Link subjects SUBJECT0, "
                   "SUBJECT1 ...; VMC carries the first).")
@click.option("--rate", default=60.0, show_default=True, type=Number(1, 1000, "Hz"),
              help="With --power-from: ticks per second.")
def live(motion_file, model_dir, age, sex, height, weight, training_level, expressivity,
         loads, rcn0, mapping, vmc, livelink, names, subject, device_id, speed, loop, duration,
         variation, seed, power_from, motion_from, characters, rate):
    """Stream a motion's blend-shape weights frame by frame, paced by a clock:
    VMC (VSeeFace, Warudo, EVMC4U, VMC4UE, VMC4B) and/or Live Link Face
    (Unreal). Ctrl+C ends it.

    \b
    exertion live walk.bvh --age 30 --sex f --height 1.7 --weight 60 \\
        --training-level 5 --vmc 127.0.0.1:39539
    """
    from exertion.arkit import shape_array
    from exertion.io.live import (LIVELINK_PORT, VMC_PORT, VmcEncoder, livelink_packet,
                                  machine_device_id, parse_address, parse_device_id,
                                  shape_values, stream_names)
    from exertion.pacing import Pacer

    device = parse_device_id(device_id) if device_id is not None else machine_device_id()
    if len(subject.encode("utf-8")) > MAX_SUBJECT:
        raise click.BadParameter(f"at most {MAX_SUBJECT} bytes (a Live Link subject name)",
                                 param_hint="--subject")
    if sum(x is not None for x in (motion_file, power_from, motion_from)) > 1:
        raise click.UsageError("give one of MOTION.bvh, --power-from and --motion-from")
    if motion_from is not None:
        return _motion_mode(motion_from, duration, vmc, livelink, names, (subject, device),
                            model_dir,
                            age, sex, height, weight, training_level, expressivity, loads,
                            rcn0)
    if power_from is not None:
        return _power_mode(power_from, characters, rate, duration, vmc, livelink, names,
                           (subject, device), model_dir, age, sex, height, weight, training_level,
                           expressivity, rcn0)
    if motion_file is None:
        raise click.UsageError("give a MOTION.bvh (or --power-from osc://HOST:PORT)")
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
    arkit = shape_array({c: curves[:, i] for i, c in enumerate(channels)})
    sock = UdpOut(lambda line: click.echo(line, err=True))
    if model_dir is None:
        click.echo(BUNDLED, err=True)
    where = ", ".join(f"{k} {h}:{p}" for k, (h, p) in targets)
    click.echo(f"{motion_file}: {n} frames at {fps:.4g} fps x{speed:g} -> {where} "
               f"({len(shape_names)} VMC names: {', '.join(shape_names)})", err=True)
    pacer = Pacer(fps * speed)
    tty = sys.stderr.isatty()
    i = 0
    last_status = time.perf_counter()
    try:
        while loop or i < n:
            frame = i % n
            if duration is not None and (i / (fps * speed)) >= duration:
                break                       # before the wait: it counts the frame as sent
            pacer.wait(i)
            for kind, addr in targets:
                if kind == "vmc":
                    row = shape_values(name_map, dict(zip(channels, curves[frame])))
                    data = encoder.bundle([row[k] for k in shape_names])
                else:
                    data = livelink_packet(arkit[frame], i, fps, subject, device)
                sock.send(data, addr)       # nobody listening yet: counted, keeps going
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
               f"{pacer.late} late" + (f", {sock.errors} not delivered" if sock.errors else ""),
               err=True)


def _crowd(characters, model_dir, expressivity, training_level, age, sex, height, weight,
           rcn0):
    """(model, Crowd of that many characters of one body) for the live modes."""
    from exertion.cli.params import height_cm, parse_expressivity
    from exertion.trainer.crowd import Crowd
    from exertion.trainer.modelfile import load_model
    from exertion.trainer.predict import load_default_model

    model = load_model(model_dir) if model_dir else load_default_model()
    gains = parse_expressivity(expressivity, model.channels)
    gain = None if gains is None else [gains.get(c, 1.0) for c in model.channels]
    return model, Crowd(model, np.full(characters, float(training_level)), age,
                        sex in ("m", "male"), height_cm(height), weight, gain, rcn0)


def _motion_mode(motion_from, duration, vmc, livelink, names, source, model_dir, age, sex,
                 height, weight, training_level, expressivity, loads, rcn0):
    """A VMC performer's skeleton in, the face out for every pose received
    (``source``: the Live Link subject and device id)."""
    from exertion.arkit import shape_array
    from exertion.cli.params import height_cm, parse_loads
    from exertion.io.live import (LIVELINK_PORT, VMC_PORT, VmcEncoder, livelink_packet,
                                  parse_address, shape_values, stream_names)
    from exertion.io.vmc_in import VmcReceiver
    from exertion.trainer.live_power import LivePower

    if not motion_from.startswith("vmc://"):
        raise InputError(f"--motion-from {motion_from}: expected vmc://[HOST]:PORT")
    host, port = parse_address(motion_from[len("vmc://"):], 39540, "--motion-from")
    if vmc is None and livelink is None:
        vmc = f"127.0.0.1:{VMC_PORT}"
    vmc_addr = parse_address(vmc, VMC_PORT, "--vmc") if vmc else None
    ll_addr = parse_address(livelink, LIVELINK_PORT, "--livelink") if livelink else None
    model, crowd = _crowd(1, model_dir, expressivity, training_level, age, sex, height, weight,
                          rcn0)
    male = sex in ("m", "male")
    power = LivePower(height_cm(height) / 100, weight, "male" if male else "female",
                      parse_loads(loads))
    name_map = stream_names(names)
    shape_names = list(shape_values(name_map, {c: 0.5 for c in model.channels}))
    encoder = VmcEncoder(shape_names)
    try:
        rx = VmcReceiver(host, port)
    except OSError as e:
        raise InputError(f"--motion-from {motion_from}: cannot listen there ({e.strerror})") \
            from None
    out = UdpOut(lambda line: click.echo(line, err=True))
    click.echo(f"listening on {host}:{rx.port} for a VMC performer's bones; face to "
               f"{', '.join(str(a) for a in (vmc_addr, ll_addr) if a)}", err=True)
    poses = sent = 0
    start = None
    try:
        while duration is None or start is None or time.perf_counter() - start < duration:
            got = rx.poll()
            if not got:
                time.sleep(0.001)
                continue
            if start is None:
                start = time.perf_counter()
            for pose in got:
                poses += 1
                watts, dt = power.push(pose)
                if dt <= 0:
                    continue
                w = crowd.step(np.array([watts]), dt)[0]
                values = dict(zip(model.channels, w))
                if vmc_addr is not None:
                    row = shape_values(name_map, values)
                    out.send(encoder.bundle([row[k] for k in shape_names]), vmc_addr)
                if ll_addr is not None:
                    out.send(livelink_packet(shape_array(values), sent, 1.0 / dt, *source),
                             ll_addr)
                sent += 1
    except KeyboardInterrupt:
        pass
    finally:
        rx.close()
        out.close()
    for note in power.notes:
        click.echo(f"  {note}", err=True)
    click.echo(f"{poses} poses received, {sent} faces sent"
               + (f", {rx.dropped} malformed packets dropped" if rx.dropped else "")
               + (f", {rx.bad_values} messages with numbers that are no pose left out"
                  if rx.bad_values else "")
               + (f", {out.errors} not delivered" if out.errors else ""), err=True)


def _power_mode(power_from, characters, rate, duration, vmc, livelink, names, source,
                model_dir, age, sex, height, weight, training_level, expressivity, rcn0):
    """A game's power in (OSC), every character's face out each tick
    (``source``: the Live Link subject's stem and device id)."""
    subject, device = source
    from exertion.arkit import shape_array
    from exertion.io.live import (LIVELINK_PORT, VMC_PORT, VmcEncoder, livelink_packets,
                                  parse_address, shape_values, stream_names)
    from exertion.io.power_link import PowerLink, channels_message, weights_bundle
    from exertion.pacing import Pacer

    if not power_from.startswith("osc://"):
        raise InputError(f"--power-from {power_from}: expected osc://[HOST]:PORT")
    host, port = parse_address(power_from[len("osc://"):], 0, "--power-from")
    name_map = stream_names(names)                 # a bad names file: one line, before listening
    model, crowd = _crowd(characters, model_dir, expressivity, training_level, age, sex,
                          height, weight, rcn0)
    try:
        link = PowerLink(host, port, characters)
    except OSError as e:
        raise InputError(f"--power-from {power_from}: cannot listen there ({e.strerror})") \
            from None
    vmc_addr = parse_address(vmc, VMC_PORT, "--vmc") if vmc else None
    ll_addr = parse_address(livelink, LIVELINK_PORT, "--livelink") if livelink else None
    shape_names = list(shape_values(name_map, {c: 0.5 for c in model.channels}))
    encoder = VmcEncoder(shape_names)
    width = len(str(characters - 1))
    subjects = [f"{subject}{k:0{width}d}" for k in range(characters)]
    out = UdpOut(lambda line: click.echo(line, err=True))
    click.echo(f"listening on {host}:{link.sock.getsockname()[1]} for /exertion/power "
               f"({characters} characters, {rate:g} Hz); channels {', '.join(model.channels)}",
               err=True)
    pacer = Pacer(rate)
    tick = 0
    try:
        while not link.heard:                       # the clock starts with the first power
            if link.poll():
                link.send(channels_message(model.channels))
            time.sleep(0.002)
        link.send(channels_message(model.channels))
        while duration is None or tick / rate < duration:
            pacer.wait(tick)
            if link.poll():
                link.send(channels_message(model.channels))
            w = crowd.step(link.power, 1.0 / rate)
            link.send(weights_bundle(tick, w))
            cols = {c: w[:, i] for i, c in enumerate(model.channels)}
            if vmc_addr is not None:
                row = shape_values(name_map, {c: v[0] for c, v in cols.items()})
                out.send(encoder.bundle([row[k] for k in shape_names]), vmc_addr)
            if ll_addr is not None:
                for row in livelink_packets(shape_array(cols), tick, rate, subjects, device):
                    out.send(row.tobytes(), ll_addr)
            tick += 1
    except KeyboardInterrupt:
        pass
    finally:
        link.close()
        out.close()
    click.echo(f"{tick} ticks for {characters} characters, {pacer.rate():.1f}/s (asked "
               f"{rate:g}), {pacer.late} late"
               + (f", {link.dropped} malformed packets dropped" if link.dropped else "")
               + (f", {out.errors} not delivered" if out.errors else ""), err=True)


COMMANDS = [live]
