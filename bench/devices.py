"""Fader messages at 200 Hz through a real MIDI stack (JACK, as on a
user's machine: a virtual port named like a nanoKONTROL2) into the
annotator offscreen: p95 latency from sending the message to the applied
edit. Baseline in the same run: the same messages received by a bare mido
callback (the stack's own latency).

Then, playing at 1x: how far each key a fader message writes is from the
frame the picture showed when the message arrived (reference: the send
time plus the stack's median latency), keyed at the event's arrival time
(rebuilt from rtmidi's own message deltas, devices.clock) against keyed
when the UI thread drains the event, as before.

Goals: p95 <= 5 ms (issue 5); key frame at arrival p95 <= 1 ms (issue 18). Needs jackd (Debian jackd2); starts one with a
64-frame period (and stops it) when none runs. JACK hands MIDI over once
per period, so a running jackd with -p 256 (5.3 ms) alone takes the budget.

    python bench/devices.py [--no-avatar]

--no-avatar leaves the avatar unrendered: on this machine the avatar is
drawn in software on the same two cores, and the figure shows what that
costs the fader path.
"""

import os
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main():
    import mido
    from PySide6.QtWidgets import QApplication

    from exertion.annotator.app import build_window
    from exertion.devices.fake import FakeHid
    from exertion.devices.manager import Devices
    from exertion.devices import jack as jack_server
    from exertion.devices.midi import MidiSystem

    if not jack_server.available():
        print("jackd is not installed (Debian jackd2): nothing measured")
        return
    # a 64-frame period (1.3 ms) when it starts one: JACK delivers MIDI once
    # per period, so the period bounds the stack's own latency
    with jack_server.jack_midi(period=64) as backend:
        out = backend.open_output("nanoKONTROL2 MIDI 1", virtual=True)
        time.sleep(0.3)

        # baseline: a bare callback
        from collections import defaultdict, deque

        def matched(sends, arrivals):
            """Latency of each arrival against the latest earlier send of its value
            (a value recurs only every 126 messages, 0.6 s, so this is its send)."""
            out = []
            for t, v in arrivals:
                prior = [s for s in sends.get(v, ()) if s <= t]
                if prior:
                    out.append((t - prior[-1]) * 1000)
            return np.array(out)

        name = [n for n in backend.get_input_names() if "nanoKONTROL2" in n][0]
        sent, got = defaultdict(deque), []
        inp = backend.open_input(name, callback=lambda m: got.append(
            (time.perf_counter(), m.value)))
        for i in range(400):
            v = i % 128
            sent[v].append(time.perf_counter())
            out.send(mido.Message("control_change", control=9, value=v))
            time.sleep(0.005)
        time.sleep(0.1)
        inp.close()
        base = matched(sent, got)

        app = QApplication.instance() or QApplication(sys.argv[:1])
        tmp = Path(tempfile.mkdtemp(prefix="exertion-dev-"))
        shutil.copytree(ROOT / "sample_sessions" / "cardio", tmp / "s",
                        ignore=shutil.ignore_patterns("annotations"))
        render = "--no-avatar" not in sys.argv
        devices = Devices(MidiSystem(backend), FakeHid(present=False), poll_s=1.0)
        devices.start()
        w, _ = build_window(tmp / "s", "bench", avatar_size=256, devices=devices)
        if not render:  # what the figure is without software rendering on the same cores
            w.avatar.request = lambda req: None
        w.show()
        end = time.time() + 5
        while not devices.midi.status.ok and time.time() < end:
            app.processEvents()
            time.sleep(0.01)
        w.seek(20.0)
        sent = defaultdict(deque)
        applied = []
        w.store.editor.subscribe(lambda ch: applied.append(
            (time.perf_counter(), ch[0].added_v[0] if len(ch[0].added_v) else None)))
        stop = threading.Event()

        def sender():
            i = 0
            nxt = time.perf_counter()
            while not stop.is_set() and i < 2000:  # 10 s at 200 Hz
                v = (i % 126) + 1
                sent[round(v / 127, 6)].append(time.perf_counter())
                out.send(mido.Message("control_change", control=1, value=v))
                i += 1
                nxt += 0.005
                time.sleep(max(0.0, nxt - time.perf_counter()))
        th = threading.Thread(target=sender)
        th.start()
        while th.is_alive():
            app.processEvents()
            time.sleep(0.0002)
        for _ in range(50):
            app.processEvents()
            time.sleep(0.002)
        lat = matched(sent, [(t, round(float(v), 6)) for t, v in applied if v is not None])
        key_err = {mode: keys_while_playing(app, w, out, backend, name, mode,
                                            float(np.median(base)) / 1000)
                   for mode in ("arrival", "drain")}
        w.shutdown()
        out.close()
        print(f"JACK stack alone (bare mido callback): p50 {np.percentile(base, 50):.2f} ms, "
              f"p95 {np.percentile(base, 95):.2f} ms ({len(base)} messages)")
        print(f"fader at 200 Hz -> applied edit in the annotator"
              f"{'' if render else ' (avatar rendering off)'}: p50 "
              f"{np.percentile(lat, 50):.2f} ms, p95 {np.percentile(lat, 95):.2f} ms "
              f"({len(lat)} edits; {np.percentile(lat, 95) / np.percentile(base, 95):.1f}x "
              "the stack's own p95)")
        print(f"goal p95 <= 5 ms: {'met' if np.percentile(lat, 95) <= 5 else 'MISSED'}")
        for mode, err in key_err.items():
            what = ("keyed at the event's arrival (now)" if mode == "arrival"
                    else "keyed when the UI thread drains the event (before)")
            print(f"playing 1x, faders at 200 Hz, {what}: |key frame - frame on screen at "
                  f"arrival| p50 {np.percentile(err, 50):.2f} ms, p95 "
                  f"{np.percentile(err, 95):.2f} ms, max {err.max():.1f} ms; "
                  f"{100 * np.mean(err < 0.5):.1f} % on the right frame ({len(err)} keys)")
        p95 = np.percentile(key_err["arrival"], 95)
        print(f"goal p95 <= 1 ms: {'met' if p95 <= 1 else 'MISSED'}")

def keys_while_playing(app, w, out, backend, name, mode: str, stack_s: float,
                       seconds: float = 6.0):
    """Play at 1x and move fader 1 at 200 Hz: for each key written, how far its
    frame is from the frame the picture showed when its message arrived (an
    independent callback on the same port stamps the arrivals). ``drain``
    keys at the time the UI thread handles the event, as before."""
    import dataclasses

    import mido

    from exertion.annotator.workers import now

    di = w.device_input.router
    handle = di.handle
    if mode == "drain":             # as before: the time the UI thread handles it
        di.handle = lambda e: handle(dataclasses.replace(e, time=now())
                                     if hasattr(e, "time") else e)
    # the reference: when each message was sent, plus the stack's own median
    # latency (a Python callback's clock would be late by whatever the
    # interpreter was doing, the very error measured here)
    sent = {}
    keys = []
    from_message = [False]          # keys a message wrote (not a tick's "held still" ones)
    change = w.keying.change

    calls = []

    def tagged(*a, **k):
        calls.append((a[2], round(a[1] * 127), time.perf_counter(), w.transport.time_at(a[2])))
        from_message[0] = True
        try:
            return change(*a, **k)
        finally:
            from_message[0] = False
    w.keying.change = tagged
    w.store.editor.subscribe(lambda ch: keys.extend(
        (float(t), round(float(v) * 127)) for c in ch for t, v in zip(c.added_t, c.added_v)
        if from_message[0] and getattr(c, "channel", None) == "mouth_stretch"))
    w.seek(30.0)
    w.transport.play(1.0)
    done = threading.Event()

    def sender():
        nxt = time.perf_counter()
        for i in range(int(seconds * 200)):
            v = i % 120                   # from 0: picked up at once
            sent.setdefault(v, []).append(time.perf_counter() + stack_s)
            out.send(mido.Message("control_change", control=0, value=v))
            nxt += 0.005
            time.sleep(max(0.0, nxt - time.perf_counter()))
        done.set()
    th = threading.Thread(target=sender)
    th.start()
    while not done.is_set():
        app.processEvents()
        time.sleep(0.0002)
    th.join()
    for _ in range(20):
        app.processEvents()
        time.sleep(0.002)
    tr = w.transport
    fps = tr.fps
    err, unpaired = [], 0
    for t_key, v in keys:
        stamps = sent.get(v, [])
        # the arrival whose picture frame is nearest this key; a value recurs
        # every 0.6 s, so a nearest one over 0.3 s away is another message
        # (the reference callback missed this one): left out, and counted
        frames = [np.floor(tr.time_at(a) * fps + 1e-6) / fps for a in stamps]
        e = min((abs(t_key - f) for f in frames), default=None)
        if e is None or e > 0.3:
            unpaired += 1
        else:
            err.append(e * 1000)
    d = []
    for now_, v, called, m in calls:
        st = sent.get(v, [])
        if st:
            a = min(st, key=lambda x: abs(x - now_))
            d.append((now_ - a, called - now_, m - tr.time_at(a)))
    d = np.array(d) * 1000
    print(f"  [{mode}] the time a key is written for - the message's arrival: p95 "
          f"{np.percentile(np.abs(d[:, 0]), 95):.1f} ms (the UI thread handled it "
          f"p95 {np.percentile(d[:, 1], 95):.1f} ms after that time); {unpaired} of "
          f"{len(keys)} keys left out (no send of their value within 0.3 s)")
    tr.pause()
    w.keying.release_all()
    w.keying.change = change
    di.handle = handle
    return np.array(err)


if __name__ == "__main__":
    main()
