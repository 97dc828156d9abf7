"""A real MIDI stack in user space: a JACK server with its dummy driver (no
sound card needed), for the tests and benchmarks that drive the annotator
through real MIDI ports. A virtual output port opened through it is seen by
any input, as hardware is."""

from __future__ import annotations

import contextlib
import shutil
import signal
import subprocess
import time

BACKEND = "mido.backends.rtmidi/UNIX_JACK"
STOP_WAIT_S = 2.0          # TERM, then KILL if it lingers this long
READY_TIMEOUT_S = 15.0


def available() -> bool:
    return shutil.which("jackd") is not None


def running() -> bool:
    return subprocess.run(["pgrep", "-x", "jackd"], capture_output=True).returncode == 0


def _stop(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(STOP_WAIT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


@contextlib.contextmanager
def jack_midi(period: int = 256, rate: int = 48000):
    """A mido backend on a JACK server: the running one, or one started here
    (``period`` frames: JACK hands MIDI over once per period) and stopped on
    exit. Waits until the server takes clients."""
    import mido

    proc = None
    if not running():
        proc = subprocess.Popen(["jackd", "--no-realtime", "-d", "dummy", "-r", str(rate),
                                 "-p", str(period)], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
    try:
        backend = mido.Backend(BACKEND, load=True)
        end = time.monotonic() + READY_TIMEOUT_S
        while True:
            try:
                backend.get_input_names()
                backend.open_output("exertion-probe", virtual=True).close()
                break
            except Exception:  # rtmidi raises its own kinds until the server is up
                if time.monotonic() > end:
                    raise
                time.sleep(0.2)
        yield backend
    finally:
        if proc is not None:
            _stop(proc)
