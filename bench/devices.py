"""Fader messages at 200 Hz through a real MIDI stack (JACK, as on a
user's machine: a virtual port named like a nanoKONTROL2) into the
annotator offscreen: p95 latency from sending the message to the applied
edit. Baseline in the same run: the same messages received by a bare mido
callback (the stack's own latency).

Goal (issue 5): p95 <= 5 ms. Needs jackd (Debian jackd2); starts one with a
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

if __name__ == "__main__":
    main()
