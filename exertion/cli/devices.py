"""``devices``: the MIDI surface and the 3D mouse as exertion sees them."""

from __future__ import annotations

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
    click.echo("monitoring (Ctrl+C stops)…")
    d.start()
    try:
        while True:
            for e in d.drain():
                click.echo(f"{time.strftime('%H:%M:%S')}  {e}")
            time.sleep(MONITOR_PERIOD_S)
    except KeyboardInterrupt:
        pass
    finally:
        d.stop()


COMMANDS = [devices]
