"""The MIDI surface and the 3D mouse, wired into the window: their plain
events become the same changes and actions as the sliders and keys.

Faders use soft takeover: after anything else moved a channel (a seek, an
undo, the keyboard), a fader changes it only once it comes back to it; the
slider meanwhile shows where the fader is. The surface's LEDs follow the
play state and, in pass mode, the active channel.
"""

from __future__ import annotations

from PySide6.QtCore import QObject, Qt, QTimer

import re

from exertion.annotator.midi_learn import MidiLearn
from exertion.annotator.workers import now
from exertion.devices import events as ev
from exertion.devices.profile import profile_toml, user_profile_dir
from exertion.devices.takeover import TOLERANCE, Takeover
from exertion.io.atomic import atomic_write_text

POLL_MS = 20             # devices are drained at least this often (and at once on events)
LED_PERIOD_S = 0.1       # LEDs are refreshed at most this often

# the surface's transport buttons -> window actions ("record" keys every channel)
TRANSPORT_ACTIONS = {"play": "play_pause", "stop": "pause", "rewind": "shuttle_back",
                     "fast_forward": "shuttle_forward", "previous": "prev_key",
                     "next": "next_key", "marker_set": "loop_out"}


class DeviceInput(QObject):
    def __init__(self, window, devices):
        super().__init__(window)
        self.w = window
        self.devices = devices
        self.takeover = {c: Takeover() for c in window.channel_ids}
        self.positions: dict[str, float] = {}    # fader positions not yet picked up
        self.shuttling = False
        self._last_leds = 0.0
        self.learn: MidiLearn | None = None
        if devices is None:
            return
        window.status_devices.setText(devices.status_text())
        self.timer = QTimer(self)
        self.timer.setInterval(POLL_MS)
        self.timer.timeout.connect(self.drain)
        self.timer.start()
        # a device thread says "events are waiting": queued to the UI thread,
        # so a fader move is applied at once rather than at the next tick
        window.device_event.connect(self.drain, Qt.ConnectionType.QueuedConnection)
        devices.notify = window.device_event.emit

    def stop(self):
        """Stop polling and the devices' threads (the window closes)."""
        if self.devices is not None:
            self.timer.stop()
            self.devices.stop()

    def drain(self):
        """Apply every waiting event, then redraw once: a burst of fader
        messages is applied without a redraw after each, and an idle window
        (whose tick has slowed) still shows a fader at once."""
        if self.devices is None:
            return
        events = self.devices.drain()
        for e in events:
            self.handle(e)
        self.upkeep()
        if events:
            self.w._refresh()
            self.w._retime()

    # -- MIDI learn ------------------------------------------------------------------
    def start_learn(self) -> str:
        midi = self.devices.midi if self.devices is not None else None
        if midi is None or midi.profile is None:
            return "MIDI learn needs a MIDI surface connected (Devices > Status says what is found)"
        labels = [c.label for c in self.w.session.channels]
        self.learn = MidiLearn(list(self.w.channel_ids), labels, midi.profile)
        midi.learning = True
        return self.learn.prompt

    def cancel_learn(self) -> str | None:
        if self.learn is None:
            return None
        self.learn = None
        self.devices.midi.learning = False
        return "MIDI learn cancelled: the faders are as they were"

    def _learned(self, e) -> str:
        learn = self.learn
        if not learn.feed(e.cc, e.value):
            return learn.prompt
        if not learn.done:
            return learn.prompt
        midi = self.devices.midi
        profile = learn.result()
        self.learn = None
        midi.learning = False
        midi.profile = profile
        midi.profiles.insert(0, profile)
        folder = user_profile_dir()
        path = folder / (re.sub(r"[^A-Za-z0-9_.-]", "_", profile.name) + ".toml")
        ccs = ", ".join(f"{i + 1}: CC {c}" for i, c in enumerate(profile.faders))
        try:
            folder.mkdir(parents=True, exist_ok=True)
            atomic_write_text(path, profile_toml(profile, "learned by exertion (MIDI learn)"))
        except OSError as err:
            return f"MIDI learn: faders {ccs}; not kept for next time ({err})"
        return f"MIDI learn: faders {ccs}; kept in {path}"

    def handle(self, e):
        w, tr, k = self.w, self.w.transport, self.w.keying
        if isinstance(e, ev.Control):
            if self.learn is not None:
                w.statusBar().showMessage(self._learned(e), 0 if self.learn else 8000)
            return
        if isinstance(e, ev.Status):
            w.status_devices.setText(self.devices.status_text())
        elif isinstance(e, ev.ChannelValue):
            if e.index >= len(w.channel_ids):
                return
            ch = w.channel_ids[e.index]
            if self.takeover[ch].feed(e.value, k.value(ch)):
                self.positions.pop(ch, None)
                w.change(ch, e.value, e.time or now(), refresh=False)   # keyed at arrival
            else:
                self.positions[ch] = e.value
        elif isinstance(e, ev.Transport):
            if e.action == "record":
                for c in w.channel_ids:
                    w.change(c, k.value(c), e.time or now())
            elif e.action == "cycle":
                w.act("loop_clear" if tr.loop else "loop_in")
            elif e.action in TRANSPORT_ACTIONS:
                w.act(TRANSPORT_ACTIONS[e.action])
        elif isinstance(e, ev.Shuttle):
            if e.speed == 0:
                if self.shuttling:
                    tr.pause()
                self.shuttling = False
            else:
                tr.play(e.speed)
                self.shuttling = True
        elif isinstance(e, ev.Jog):
            tr.step_frames(e.frames)
        elif isinstance(e, ev.Button):
            ch = (w.channel_ids[e.index] if 0 <= e.index < len(w.channel_ids)
                  else k.active_channel)
            if e.name == "select" and not k.pass_mode:
                k.select(ch)
            elif e.name == "key_here":
                w.change(ch, k.value(ch), e.time or now())
            elif e.name == "delete_here":
                w.store.editor.delete_key_at(ch, tr.time)
            elif e.name == "play_pause":
                tr.toggle()

    def upkeep(self):
        """Faders whose value moved under them (seek, undo) must pick it up
        again; the LEDs follow play state and the pass's channel."""
        k = self.w.keying
        for ch, to in self.takeover.items():
            if to.picked and to.position is not None and not k.held(ch) \
                    and abs(k.value(ch) - to.position) > TOLERANCE:
                to.release()
                self.positions[ch] = to.position
        t = now()
        if self.devices is not None and t - self._last_leds > LED_PERIOD_S:
            self._last_leds = t
            self.devices.midi.show_state(self.w.transport.playing,
                                         k.active if k.pass_mode else None)
