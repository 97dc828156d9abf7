"""Device events -> changes and actions, Qt-free.

Faders use soft takeover: after anything else moved a channel (a seek, an
undo, the keyboard), a fader changes it only once it comes back to it; the
target meanwhile shows where the fader is (``positions``). Transport
buttons become named actions, the 3D mouse's twist a shuttle speed, its
jog frames; MIDI learn takes the raw controls while it runs. The surface's
LEDs follow the play state and, in pass mode, the active channel.

The target is an ``exertion.controller.Controller``, or anything with its
few members: ``channel_ids``, ``channel_labels``, ``transport``, ``keying``,
``editor``, ``change(channel, value, t, refresh=...)``, ``act(name)``,
``say(text, ms)`` and ``device_status(text)``.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

from exertion.devices import events as ev
from exertion.devices.learn import MidiLearn
from exertion.devices.profile import user_profile_dir
from exertion.devices.takeover import TOLERANCE, Takeover

LED_PERIOD_S = 0.1       # LEDs are refreshed at most this often

# the surface's transport buttons -> named actions ("record" keys every channel)
TRANSPORT_ACTIONS = {"play": "play_pause", "stop": "pause", "rewind": "shuttle_back",
                     "fast_forward": "shuttle_forward", "previous": "prev_key",
                     "next": "next_key", "marker_set": "loop_out"}


def _arrival(e) -> float:
    """The event's arrival on the process clock (perf_counter), or now for an
    event made without one."""
    return e.time or time.perf_counter()


def learned_profile_path(profile) -> Path:
    return user_profile_dir() / (re.sub(r"[^A-Za-z0-9_.-]", "_", profile.name) + ".toml")


class DeviceRouter:
    def __init__(self, target, devices=None, keep=None):
        self.t = target
        self.devices = devices
        self.keep = keep                # keep(profile) -> where it was kept (MIDI learn)
        self.takeover = {c: Takeover() for c in target.channel_ids}
        self.positions: dict[str, float] = {}    # fader positions not yet picked up
        self.shuttling = False
        self.learn: MidiLearn | None = None
        self._last_leds = float("-inf")

    # -- events ------------------------------------------------------------------
    def handle(self, e) -> None:
        w, tr, k = self.t, self.t.transport, self.t.keying
        if isinstance(e, ev.Control):
            if self.learn is not None:
                said = self._learned(e)
                w.say(said, 0 if self.learn else 8000)
            return
        if isinstance(e, ev.Status):
            if self.devices is not None:
                w.device_status(self.devices.status_text())
        elif isinstance(e, ev.ChannelValue):
            if e.index >= len(w.channel_ids):
                return
            ch = w.channel_ids[e.index]
            self._recheck(ch)         # the value may have moved under it since the last tick
            if self.takeover[ch].feed(e.value, k.value(ch)):
                self.positions.pop(ch, None)
                w.change(ch, e.value, _arrival(e), refresh=False)     # keyed at its arrival
            else:
                self.positions[ch] = e.value
        elif isinstance(e, ev.Transport):
            if e.action == "record":
                for c in w.channel_ids:
                    w.change(c, k.value(c), _arrival(e))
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
                w.change(ch, k.value(ch), _arrival(e))
            elif e.name == "delete_here":
                w.editor.delete_key_at(ch, tr.time)
            elif e.name == "play_pause":
                tr.toggle()

    def upkeep(self, now: float) -> None:
        """Faders whose value moved under them (seek, undo) must pick it up
        again; the LEDs follow play state and the pass's channel."""
        k = self.t.keying
        for ch in self.takeover:
            self._recheck(ch)
        if self.devices is not None and now - self._last_leds > LED_PERIOD_S:
            self._last_leds = now
            self.devices.midi.show_state(self.t.transport.playing,
                                         k.active if k.pass_mode else None)

    def _recheck(self, ch: str) -> None:
        """A picked-up fader lets go when its channel's value moved away from
        it (a seek, an undo, another input)."""
        to, k = self.takeover[ch], self.t.keying
        if to.picked and to.position is not None and not k.held(ch) \
                and abs(k.value(ch) - to.position) > TOLERANCE:
            to.release()
            self.positions[ch] = to.position

    # -- MIDI learn ------------------------------------------------------------------
    def start_learn(self) -> str:
        midi = self.devices.midi if self.devices is not None else None
        if midi is None or midi.profile is None:
            return "MIDI learn needs a MIDI surface connected (Devices > Status says what is found)"
        self.learn = MidiLearn(list(self.t.channel_ids), list(self.t.channel_labels),
                               midi.profile)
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
        if not learn.feed(e.cc, e.value) or not learn.done:
            return learn.prompt
        midi = self.devices.midi
        profile = learn.result()
        self.learn = None
        midi.learning = False
        midi.profile = profile
        midi.profiles.insert(0, profile)
        ccs = ", ".join(f"{i + 1}: CC {c}" for i, c in enumerate(profile.faders))
        if self.keep is None:
            return f"MIDI learn: faders {ccs} (for this run)"
        try:
            where = self.keep(profile)
        except OSError as err:
            return f"MIDI learn: faders {ccs}; not kept for next time ({err})"
        return f"MIDI learn: faders {ccs}; kept in {where}"
