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


def xruns(log) -> int | None:
    """The cycles the server started here has reported a client late for
    (``JackEngine::XRun``: that cycle's MIDI for the client is lost), or
    None for a server not started here (its log is not ours to read)."""
    if log is None:
        return None
    try:
        return log.read_text(errors="replace").count("JackEngine::XRun")
    except OSError:
        return None


@contextlib.contextmanager
def jack_midi(period: int = 256, rate: int = 48000):
    """A mido backend on a JACK server: the running one, or one started here
    (``period`` frames: JACK hands MIDI over once per period) and stopped on
    exit. Waits until the server takes clients. The backend's ``server_log``
    is the started server's log (None for a running one): without realtime
    scheduling, on busy cores, the server misses cycles and says so there."""
    import tempfile
    from pathlib import Path

    import mido

    proc, log = None, None
    if not running():
        fd, name = tempfile.mkstemp(prefix="jackd-", suffix=".log")
        log = Path(name)
        with open(fd, "wb") as out:
            proc = subprocess.Popen(["jackd", "--no-realtime", "-d", "dummy", "-r", str(rate),
                                     "-p", str(period)], stdout=out, stderr=subprocess.STDOUT)
    try:
        backend = mido.Backend(BACKEND, load=True)
        backend.server_log = log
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
        if log is not None:
            log.unlink(missing_ok=True)
