"""The MIDI fader surface (mido + python-rtmidi).

mido picks its backend from ``MIDO_BACKEND`` (e.g.
``mido.backends.rtmidi/UNIX_JACK``), so one code path serves ALSA, JACK,
macOS and Windows. Ports are found by name substring (names differ by OS)
and polled: a surface plugged in later, or again, opens without a restart.
"""

from __future__ import annotations

import os
import queue
import threading
import time

from exertion.devices.clock import ArrivalClock
from exertion.devices.events import Button, ChannelValue, Control, Transport
from exertion.devices.polled import PolledDevice
from exertion.devices.profile import Profile, builtin_profiles, user_profile_dir

READ_BUSY_S = 0.001     # rtmidi's queue is read this often while a control moves
READ_IDLE_S = 0.005     # ... and this often after BUSY_FOR_S without a message
BUSY_FOR_S = 2.0


class MidiSystem:
    """Port listing and opening; ``module`` is mido, a mido Backend, or a fake
    with their API.

    With the rtmidi backend, port names are listed through one reused rtmidi
    client: mido makes a new client per listing, and making a client (JACK,
    ALSA) takes long enough, holding the interpreter, to stall the UI."""

    def __init__(self, module=None):
        if module is None:
            import mido

            module = mido
        self.mido = module
        self._listers = None

    def _rtmidi_listers(self):
        if self._listers is None:
            self._listers = False
            backend = getattr(self.mido, "backend", self.mido)    # mido itself, or a Backend
            name = getattr(backend, "name", None) or ""
            if name.startswith("mido.backends.rtmidi"):
                import rtmidi

                # mido keeps the API apart ("UNIX_JACK"); older ones only in the name
                api = getattr(backend, "api", None) or name.partition("/")[2]
                api_id = getattr(rtmidi, f"API_{api}", rtmidi.API_UNSPECIFIED) if api else \
                    rtmidi.API_UNSPECIFIED
                self._listers = (rtmidi.MidiIn(api_id), rtmidi.MidiOut(api_id))
        return self._listers

    def input_names(self) -> list[str]:
        listers = self._rtmidi_listers()
        if listers:
            return list(listers[0].get_ports())
        return list(self.mido.get_input_names())

    def output_names(self) -> list[str]:
        listers = self._rtmidi_listers()
        if listers:
            return list(listers[1].get_ports())
        return list(self.mido.get_output_names())

    def open_input(self, name, callback):
        return self.mido.open_input(name, callback=callback)

    def open_output(self, name):
        return self.mido.open_output(name)


def quiet_alsa(fn):
    """ALSA prints its own complaint to stderr when there is no sequencer;
    the status bar says it better."""
    try:
        fd = os.dup(2)
    except OSError:
        return fn()
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            return fn()
    finally:
        os.dup2(fd, 2)
        os.close(fd)


class MidiSurface(PolledDevice):
    """A fader surface: found by port name and profile, polled every
    ``poll_s`` (plugged in again: it works again); its messages arrive on
    rtmidi's callback thread and become plain events."""

    kind = "midi"
    thread_name = "midi-poll"

    def __init__(self, events: queue.SimpleQueue, system: MidiSystem | None = None,
                 profiles: list[Profile] | None = None, port: str | None = None,
                 poll_s: float = 1.0):
        super().__init__(events, poll_s, "no MIDI surface")
        self._system = system
        self.profiles = profiles or builtin_profiles(user_profile_dir())
        self.port_hint = port
        self.profile: Profile | None = None
        self.port_name: str | None = None
        self._in = None
        self._out = None
        self._reader: threading.Thread | None = None
        self._port_lock = threading.Lock()
        self.received = 0
        self.learning = False     # MIDI learn: every control change goes out raw
        self.monitor: queue.SimpleQueue | None = None   # (arrival, message) of every message

    # -- ports -------------------------------------------------------------------
    def system(self) -> MidiSystem | None:
        if self._system is None:
            try:
                self._system = MidiSystem()
            except ImportError:
                self.set_status("no MIDI support installed (mido, python-rtmidi)")
                return None
        return self._system

    def poll(self) -> None:
        system = self.system()
        if system is None:
            return
        try:
            names = quiet_alsa(system.input_names)
        except (SystemError, OSError, RuntimeError) as e:
            self.close()
            msg = str(e)
            why = "ALSA sequencer not available" if "ALSA" in msg or "sequencer" in msg \
                else msg.split("\n")[0]
            self.set_status(f"no MIDI system ({why})")
            return
        if self._in is not None:
            if self.port_name not in names:
                self.close()
                self.set_status(f"MIDI surface unplugged ({self.profile.name}): waiting")
            return
        for name in names:
            prof = self._match(name)
            if prof is None:
                continue
            try:
                self._in = system.open_input(name, self._message)
            except (OSError, SystemError, IOError) as e:
                self.set_status(f"cannot open MIDI port {name}: {e}")
                return
            self.profile, self.port_name = prof, name
            self._stamp_at_arrival(self._in)
            self._out = None
            if prof.leds:
                outs = [n for n in quiet_alsa(system.output_names) if prof.matches(n)]
                if outs:
                    try:
                        self._out = system.open_output(outs[0])
                    except (OSError, SystemError, IOError):
                        self._out = None
            self.set_status(f"MIDI: {prof.name} ({name})", ok=True)
            return
        self.set_status("no MIDI surface" if not names else
                         f"no MIDI surface among {len(names)} port{'s' if len(names) > 1 else ''}")

    def _match(self, name: str) -> Profile | None:
        if self.port_hint is not None:
            if self.port_hint.lower() not in name.lower():
                return None
            for p in self.profiles:
                if p.matches(name):
                    return p
            return self.profiles[-1] if self.profiles else None
        for p in self.profiles:
            if p.matches(name):
                return p
        return None

    def close(self):
        with self._port_lock:          # never while the reader is in rtmidi
            ports, self._in, self._out = (self._in, self._out), None, None
        for port in ports:
            if port is not None:
                try:
                    port.close()
                except Exception:
                    pass
        reader, self._reader = self._reader, None
        if reader is not None and reader is not threading.current_thread():
            reader.join(timeout=1.0)

    # -- messages -------------------------------------------------------------------
    def _stamp_at_arrival(self, port) -> None:
        """With python-rtmidi under mido, read the messages from rtmidi's own
        queue on a thread of ours, each with rtmidi's time since the previous
        one, so that every event carries when it arrived (ArrivalClock), not
        when Python got to it.

        Not a callback: rtmidi calls it on the MIDI system's thread (JACK's
        process cycle), which would then wait for the interpreter lock while
        the window draws; JACK drops a cycle its client does not finish, with
        every message in it ("RtMidiIn Client was not finished"), so a fast
        fader move lost its last values. rtmidi's queue keeps them however
        late Python reads."""
        rt = getattr(port, "_rt", None)
        if rt is None or not hasattr(rt, "get_message"):
            return
        try:
            rt.cancel_callback()
        except Exception:           # an rtmidi we do not know: mido's callback stays
            return
        reader = threading.Thread(target=self._read, args=(rt, port), name="midi-in",
                                  daemon=True)
        self._reader = reader
        reader.start()

    def _read(self, rt, port) -> None:
        """The reader thread: every message in rtmidi's queue, in order, until
        the port closes or the device stops; it checks often while a control
        moves, less often when all is still."""
        import mido

        clock = ArrivalClock()
        parser = mido.Parser()
        last = float("-inf")
        while not self.stopping and self._in is port:
            with self._port_lock:
                if self._in is not port:
                    break
                try:
                    got = rt.get_message()
                except Exception:       # the port went away under us
                    break
            if got is None:
                seen = time.perf_counter()
                time.sleep(READ_BUSY_S if seen - last < BUSY_FOR_S else READ_IDLE_S)
                continue
            data, delta = got
            last = seen = time.perf_counter()
            arrived = clock.arrival(float(delta), seen)
            parser.feed(data)
            for msg in parser:
                self._message(msg, arrived)

    def _message(self, msg, arrived: float | None = None) -> None:
        now = time.perf_counter() if arrived is None else arrived
        self.received += 1
        if self.monitor is not None:
            self.monitor.put((now, msg))
        if msg.type != "control_change" or self.profile is None:
            return
        if self.learning:
            self.events.put(Control(msg.control, msg.value, self.profile.name, now))
            return
        p = self.profile
        if p.channel and msg.channel != p.channel - 1:
            return
        hit = p.decode(msg.control)
        if hit is None:
            return
        kind, what = hit
        src = p.name
        if kind == "faders":
            self.events.put(ChannelValue(what, msg.value / 127.0, src, now))
        elif kind == "transport":
            if msg.value >= 64:
                self.events.put(Transport(what, src, now))
        elif kind in ("select", "key_here", "delete_here") and msg.value >= 64:
            self.events.put(Button(kind, what, src, now))

    # -- LEDs ------------------------------------------------------------------------------
    def set_led(self, cc: int | None, on: bool) -> None:
        if self._out is None or cc is None or cc < 0:
            return
        import mido

        ch = (self.profile.channel or 1) - 1
        try:
            self._out.send(mido.Message("control_change", channel=ch, control=cc,
                                        value=127 if on else 0))
        except (OSError, ValueError):
            pass

    def show_state(self, playing: bool, active_channel: int | None) -> None:
        """Play LED; in pass mode the active channel's S button."""
        p = self.profile
        if p is None or not p.leds:
            return
        self.set_led(p.led_cc("play"), playing)
        self.set_led(p.led_cc("stop"), not playing)
        for i, cc in enumerate(p.select):
            self.set_led(cc, active_channel == i)
