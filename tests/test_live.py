"""``exertion live`` (issue 17, part 1): every frame reaches a VMC receiver
(python-osc, one datagram at a time so frames cannot interleave, and
pyliblo3, which shares no code with it) and a Live Link
receiver on loopback, with the names in order and the values of
``exertion predict`` on the same motion."""

import socket
import struct
import uuid
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from exertion.arkit import ALL, shape_weights
from exertion.io.live import VmcEncoder, machine_device_id, livelink_packet, shape_values, stream_names
from exertion.pacing import Pacer
from conftest import shared

BODY = ["--age", "30", "--sex", "f", "--height", "1.7", "--weight", "60",
        "--training-level", "5"]


def _expected(bvh):
    from exertion.cli.model import predict_person

    res, _, _ = predict_person(str(bvh), None, 30, "f", 1.7, 60, 5, None, (), 0.05, None)
    return res


def _live(bvh, *args, variation=0):
    return subprocess.run([sys.executable, "-m", "exertion", "live", str(bvh), *BODY,
                           "--speed", "8", "--variation", str(variation), *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def _frames(messages, n_names):
    """[(names, values)] per frame from (address, args) in arrival order."""
    frames, names, values = [], [], []
    for address, args in messages:
        if address == "/VMC/Ext/Blend/Val":
            names.append(args[0])
            values.append(args[1])
        elif address == "/VMC/Ext/Blend/Apply":
            frames.append((names, values))
            names, values = [], []
    return frames


def test_the_encoder_writes_python_oscs_bytes():
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    names = ["JawOpen", "MouthStretchLeft", "Ö", "BrowDownRight"]
    values = [0.0, 0.25, 0.5, 1.0]
    b = OscBundleBuilder(IMMEDIATELY)
    for n, v in zip(names, values):
        m = OscMessageBuilder("/VMC/Ext/Blend/Val")
        m.add_arg(n)
        m.add_arg(v, "f")
        b.add_content(m.build())
    b.add_content(OscMessageBuilder("/VMC/Ext/Blend/Apply").build())
    assert VmcEncoder(names).bundle(values) == b.build().dgram


def test_a_python_osc_receiver_gets_every_frame_as_predict_has_it():
    from pythonosc.dispatcher import Dispatcher
    from pythonosc.osc_server import BlockingOSCUDPServer

    bvh = shared("motion/cmu-12_01-walk.bvh")
    got = []
    lock = threading.Lock()

    def take(address, *args):
        with lock:
            got.append((address, args))
    d = Dispatcher()
    d.set_default_handler(take)
    server = BlockingOSCUDPServer(("127.0.0.1", 0), d)
    server.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    port = server.server_address[1]
    t = threading.Thread(target=server.serve_forever, daemon=True)
    t.start()
    try:
        r = _live(bvh, "--vmc", f"127.0.0.1:{port}")
        assert r.returncode == 0, r.stderr
        time.sleep(0.3)
    finally:
        server.shutdown()
        server.server_close()
    res = _expected(bvh)
    names = list(shape_values(stream_names("arkit"), {c: 0.5 for c in res.curves}))
    frames = _frames(got, len(names))
    assert len(frames) == len(res.time_s)                       # every frame
    assert all(f[0] == names for f in frames)                    # all names, in order
    want = shape_weights({c: v for c, v in res.curves.items()})
    for k, name in enumerate(names):
        sent = np.array([f[1][k] for f in frames])
        assert np.abs(sent - want[name]).max() < 1e-6, name
    assert f"{len(frames)} frames sent" in r.stderr


def test_pyliblo3_receives_the_same_frames():
    import pyliblo3 as liblo

    bvh = shared("motion/cmu-12_01-walk.bvh")
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    server = liblo.Server(port, liblo.UDP)
    got = []
    server.add_method(None, None, lambda path, args: got.append((path, tuple(args))))
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            server.recv(20)
    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        r = _live(bvh, "--vmc", f"127.0.0.1:{port}", "--names", "vrm")
        assert r.returncode == 0, r.stderr
        time.sleep(0.5)
    finally:
        stop.set()
        t.join(2)
        server.free()
    res = _expected(bvh)
    frames = _frames(got, 4)
    assert len(frames) == len(res.time_s)
    assert all(f[0] == ["A", "I", "Blink", "Angry"] for f in frames)
    a = np.array([f[1][f[0].index("A")] for f in frames])
    assert np.abs(a - np.clip(res.curves["mouth_open"], 0, 1)).max() < 1e-6


def _parse_livelink(data: bytes):
    """The test's own reading of a version-6 packet."""
    version = data[0]
    i = 1
    (n,) = struct.unpack_from(">i", data, i)
    device = data[i + 4:i + 4 + n].decode()
    i += 4 + n
    (n,) = struct.unpack_from(">i", data, i)
    subject = data[i + 4:i + 4 + n].decode()
    i += 4 + n
    frame, sub, num, den, count = struct.unpack_from(">ifiiB", data, i)
    i += 17
    values = struct.unpack_from(f">{count}f", data, i)
    assert i + 4 * count == len(data)
    return version, device, subject, frame, num, den, count, values


def test_live_link_packets_decode_with_arkits_order():
    bvh = shared("motion/cmu-12_01-walk.bvh")
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5)
    port = rx.getsockname()[1]
    packets = []

    def listen():
        try:
            while True:
                packets.append(rx.recv(4096))
        except (socket.timeout, OSError):
            pass
    t = threading.Thread(target=listen, daemon=True)
    t.start()
    r = _live(bvh, "--livelink", f"127.0.0.1:{port}", "--subject", "runner")
    assert r.returncode == 0, r.stderr
    t.join(10)
    rx.close()
    res = _expected(bvh)
    parsed = [_parse_livelink(p) for p in packets]
    assert len(parsed) == len(res.time_s)
    device = machine_device_id()               # this machine's, the same every run
    assert {p[:3] for p in parsed} == {(6, device, "runner")}
    assert len(device) == 36 and str(uuid.UUID(device)).upper() == device
    for raw in packets[:5]:             # as PyLiveLinkFace reads them: the name's length at 41
        (n,) = struct.unpack("!i", raw[41:45])
        assert raw[45:45 + n].decode("utf-8") == "runner"
        assert raw[5:41].decode("utf-8") == device
    assert [p[3] for p in parsed] == list(range(len(parsed)))
    assert {(p[4], p[5], p[6]) for p in parsed} == {(120, 1, 61)}
    jaw = np.array([p[7][ALL.index("JawOpen")] for p in parsed])
    assert np.abs(jaw - np.clip(res.curves["mouth_open"], 0, 1)).max() < 1e-6
    assert all(p[7][ALL.index("TongueOut")] == 0 for p in parsed)
    assert len(livelink_packet(np.zeros(61), 0, 30)) == 1 + 4 + 36 + 4 + 8 + 17 + 61 * 4


def test_the_pacer_keeps_to_its_clock_without_drift():
    now = [0.0]
    slept = []

    def sleep(s):
        slept.append(s)
        now[0] += s

    p = Pacer(100, clock=lambda: now[0], sleep=sleep)
    for i in range(50):
        p.wait(i)
        now[0] += 0.004                      # each frame takes 4 ms to make and send
    assert now[0] == pytest.approx(0.49 + 0.004)         # 50 frames: 0.49 s, no drift
    assert p.late == 0
    now[0] += 0.05                           # a stall of 5 frames
    p.wait(50)
    assert p.late == 1


def test_bad_live_options_say_why_in_one_line(tmp_path):
    bvh = shared("motion/cmu-12_01-walk.bvh")
    bad = tmp_path / "names.toml"
    bad.write_text("[names]\nmouth_open = 3\n")
    for args, words in ((["--vmc", "localhost:99999"], "port from 1 to 65535"),
                        (["--names", str(bad)], "names.mouth_open"),
                        (["--names", str(tmp_path / "none.toml")], "none.toml")):
        r = _live(bvh, *args)
        assert r.returncode == 2 and words in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1


def _receive_vmc(bvh, *args, **kw):
    from pythonosc.dispatcher import Dispatcher
    from pythonosc.osc_server import BlockingOSCUDPServer

    got = []
    d = Dispatcher()
    d.set_default_handler(lambda address, *a: got.append((address, a)))
    server = BlockingOSCUDPServer(("127.0.0.1", 0), d)
    server.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    t = threading.Thread(target=server.serve_forever, daemon=True)
    t.start()
    try:
        r = _live(bvh, "--vmc", f"127.0.0.1:{server.server_address[1]}", *args, **kw)
        assert r.returncode == 0, r.stderr
        time.sleep(0.3)
    finally:
        server.shutdown()
        server.server_close()
    return _frames(got, 0)


def test_live_varies_by_default_the_same_for_a_seed():
    """Blinks and breath shapes join the stream; a seed gives the same face."""
    bvh = shared("motion/cmu-12_01-walk.bvh")
    a = _receive_vmc(bvh, "--seed", "7", variation=0.5)
    b = _receive_vmc(bvh, "--seed", "7", variation=0.5)
    c = _receive_vmc(bvh, "--seed", "8", variation=0.5)
    names = a[0][0]
    assert {"EyeBlinkLeft", "EyeBlinkRight", "MouthFunnel"} <= set(names)
    assert [f[1] for f in a] == [f[1] for f in b]
    assert [f[1] for f in a] != [f[1] for f in c]


def test_a_games_power_in_gives_every_characters_face_back():
    """--power-from: three characters' power sent once, weights back each
    tick, equal to Crowd.step with that power (the clock starts with it)."""
    from pythonosc.osc_message_builder import OscMessageBuilder
    from pythonosc.osc_packet import OscPacket

    from exertion.trainer.crowd import Crowd
    from exertion.trainer.predict import load_default_model

    game = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    game.bind(("127.0.0.1", 0))
    game.settimeout(5)
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    proc = subprocess.Popen([sys.executable, "-m", "exertion", "live", "--power-from",
                             f"osc://127.0.0.1:{port}", "--characters", "3", "--duration", "1",
                             *BODY], stderr=subprocess.PIPE, text=True)
    try:
        hello = OscMessageBuilder("/exertion/hello").build().dgram
        deadline = time.time() + 60
        while "listening" not in (proc.stderr.readline() if proc.poll() is None else "x"):
            assert time.time() < deadline
        m = OscMessageBuilder("/exertion/power")
        for v in (0.0, 150.0, 400.0):
            m.add_arg(v, "f")
        game.sendto(hello, ("127.0.0.1", port))
        game.sendto(m.build().dgram, ("127.0.0.1", port))
        messages = []
        try:
            while True:
                messages += [x.message for x in OscPacket(game.recv(65536)).messages]
        except socket.timeout:
            pass
        assert proc.wait(30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        game.close()
    model = load_default_model()
    assert messages[0].address == "/exertion/channels"
    assert list(messages[0].params) == list(model.channels)
    ticks = [x.params[0] for x in messages if x.address == "/exertion/frame"]
    assert ticks == list(range(60))                            # 1 s at 60 Hz, none lost
    weights = [x.params for x in messages if x.address == "/exertion/weights"]
    got = np.array([w[1:] for w in weights]).reshape(60, 3, -1)
    crowd = Crowd(model, np.full(3, 5.0), 30, False, 170.0, 60.0)
    want = np.stack([crowd.step(np.array([0.0, 150.0, 400.0]), 1 / 60) for _ in range(60)])
    assert np.abs(got - want).max() < 1e-6
    assert (got[-1, 2] > got[-1, 0]).any()                     # more power, more effort


def _free_port():
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    return port


def test_a_vmc_performers_skeleton_drives_the_face_as_a_recording_would():
    """--motion-from vmc://: a performer walking in place, still for 3 s then
    vigorous for 3 s, streamed at 60 Hz; every pose gives a face, and the
    face moves with the effort. Its power per frame equals the offline
    biomechanics on the same poses (LivePower, 50 ms late)."""
    from pythonosc.osc_packet import OscPacket
    from vmc_performer import bundles, pose

    from exertion.io.vmc_in import Pose, poses_to_motion
    from exertion.trainer.biomech import energies, work
    from exertion.trainer.live_power import LivePower
    from exertion.trainer.skeleton import map_skeleton

    port = _free_port()
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.2)
    proc = subprocess.Popen([sys.executable, "-m", "exertion", "live", "--motion-from",
                             f"vmc://127.0.0.1:{port}", "--vmc",
                             f"127.0.0.1:{rx.getsockname()[1]}", "--duration", "30", *BODY],
                            stderr=subprocess.PIPE, text=True)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    faces = []
    try:
        deadline = time.time() + 60
        while "listening" not in proc.stderr.readline():
            assert time.time() < deadline and proc.poll() is None
        frames = [(k / 60, 0.0 if k < 180 else 1.0) for k in range(360)]
        start = time.perf_counter()
        for k, (t, vigour) in enumerate(frames):
            while time.perf_counter() < start + t:
                time.sleep(0.0005)
            tx.sendto(bundles(t, vigour), ("127.0.0.1", port))
            try:
                while True:
                    faces.append(OscPacket(rx.recv(65536)).messages)
            except (socket.timeout, BlockingIOError):
                pass
            rx.settimeout(0.0)
        rx.settimeout(2.0)
        try:
            while True:
                faces.append(OscPacket(rx.recv(65536)).messages)
        except socket.timeout:
            pass
    finally:
        proc.terminate()
        proc.wait(20)
        tx.close()
        rx.close()
    assert len(faces) >= 350                                  # a face for (nearly) every pose
    stretch = np.array([next(m.message.params[1] for m in f
                             if m.message.params[0] == "MouthStretchLeft") for f in faces])
    assert stretch[-30:].mean() > stretch[100:170].mean() + 0.05   # effort shows

    # the power the live mode computes is the offline biomechanics' per frame
    poses = []
    live = []
    lp = LivePower(1.7, 60, "female")
    for t, vigour in frames:
        p = Pose()
        p.bones, p.time = pose(t, vigour), t
        poses.append(p)
        live.append(lp.push(p)[0])
    m = poses_to_motion(poses, 1 / 60)
    e = energies(m, 1.7, 60, "female", skeleton=map_skeleton(m))
    per_frame = work(e, 1.0, "between")[3]
    assert np.abs(np.array(live)[20:-5] - per_frame[17:-8]).max() < 1e-3
    assert np.mean(live[200:]) > 100 and np.max(live[20:170]) < 1e-6


def test_ctrl_c_ends_a_looping_stream_cleanly_with_its_summary(tmp_path):
    import signal

    names = tmp_path / "names.toml"
    names.write_text("[names]\nmouth_open = { MouthOpenBig = 1.0 }\n")
    proc = subprocess.Popen([sys.executable, "-m", "exertion", "live",
                             str(shared("motion/cmu-12_01-walk.bvh")), *BODY, "--loop",
                             "--names", str(names), "--vmc", f"127.0.0.1:{_free_port()}"],
                            stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    header = ""
    while "frames at" not in header:
        header = proc.stderr.readline()
        assert time.time() < deadline and proc.poll() is None
    assert "(1 VMC names: MouthOpenBig)" in header
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(20) == 0
    rest = proc.stderr.read()
    assert "Traceback" not in rest and " frames sent, " in rest and " late" in rest


def test_a_timed_stream_reports_the_frames_it_sent():
    """--duration ends the stream: the closing count is the packets that
    left (it said one more, the frame it stopped at)."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.5)
    try:
        r = _live(shared("motion/cmu-12_01-walk.bvh"), "--livelink",
                  f"127.0.0.1:{rx.getsockname()[1]}", "--duration", "0.25")
        assert r.returncode == 0, r.stderr
        got = 0
        try:
            while True:
                rx.recv(65536)
                got += 1
        except socket.timeout:
            pass
    finally:
        rx.close()
    assert got > 100 and f"\n{got} frames sent, " in "\n" + r.stderr.splitlines()[-1]


def test_the_live_link_device_id_is_the_one_given_or_refused_in_one_line(tmp_path):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5)
    try:
        r = _live(shared("motion/cmu-12_01-walk.bvh"), "--livelink",
                  f"127.0.0.1:{rx.getsockname()[1]}", "--duration", "0.05",
                  "--device-id", "{6ba7b810-9dad-11d1-80b4-00c04fd430c8}")
        assert r.returncode == 0, r.stderr
        raw = rx.recv(4096)
    finally:
        rx.close()
    assert _parse_livelink(raw)[1] == "6BA7B810-9DAD-11D1-80B4-00C04FD430C8"
    r = _live(shared("motion/cmu-12_01-walk.bvh"), "--livelink", "127.0.0.1:9",
              "--device-id", "my-phone")
    assert r.returncode == 2 and "--device-id my-phone: not a UUID" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
