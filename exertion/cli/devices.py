"""``devices``: the MIDI surface and the 3D mouse as exertion sees them."""

from __future__ import annotations

import queue
import time

import click

from exertion.devices.manager import Devices

MONITOR_PERIOD_S = 0.02


@click.command()
@click.option("--monitor", is_flag=True, help="Print decoded events live (Ctrl+C stops).")
@click.option("--port", help="Use the MIDI port whose name contains this.")
def devices(monitor, port):
    """MIDI systems, ports and HID devices found, the matched profile and status."""
    d = Devices(port=port, poll_s=0.5)
    for what, state in d.report():
        click.echo(f"{what:15s}{state}")
    if not monitor:
        return
    click.echo("monitoring (Ctrl+C stops): every MIDI message as it came, then what it "
               "means to exertion…")
    raw: queue.SimpleQueue = queue.SimpleQueue()
    d.midi.monitor = raw
    d.start()
    try:
        while True:
            lines = []
            while True:
                try:
                    at, msg = raw.get_nowait()
                except queue.Empty:
                    break
                lines.append((at, f"MIDI  {str(msg).rsplit(' time=', 1)[0]}"))
            lines += [(getattr(e, "time", 0.0) or time.perf_counter(), f"  ->  {_meaning(e)}")
                      for e in d.drain()]
            for at, text in sorted(lines, key=lambda x: x[0]):
                click.echo(f"{_clock(at)}  {text}")
            time.sleep(MONITOR_PERIOD_S)
    except KeyboardInterrupt:
        pass
    finally:
        d.stop()


def _meaning(e) -> str:
    """A decoded event in the words of the window."""
    from exertion.devices import events as ev

    if isinstance(e, ev.ChannelValue):
        return f"fader {e.index + 1}: {e.value:.3f}"
    if isinstance(e, ev.Transport):
        return f"transport: {e.action.replace('_', ' ')}"
    if isinstance(e, ev.Button):
        return f"button {e.name.replace('_', ' ')}" + (f" {e.index + 1}" if e.index >= 0 else "")
    if isinstance(e, ev.Shuttle):
        return f"3D mouse shuttle: {e.speed:+g}x"
    if isinstance(e, ev.Jog):
        return f"3D mouse jog: {e.frames:+d} frames"
    if isinstance(e, ev.Control):
        return f"control {e.cc}: {e.value} (learning)"
    if isinstance(e, ev.Status):
        return f"status ({e.device}): {e.text}"
    return str(e)


def _clock(at: float) -> str:
    """A perf_counter time as the wall clock, to the millisecond."""
    wall = time.time() - (time.perf_counter() - at)
    return time.strftime("%H:%M:%S", time.localtime(wall)) + f".{int(wall % 1 * 1000):03d}"


COMMANDS = [devices]
