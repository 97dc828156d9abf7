"""Live streams take any packet: the OSC reader is strict and bounded, a
running stream survives random and hostile packets and keeps sending faces,
a target that cannot be sent to is a line, not an exit (loopback only)."""

import socket
import struct
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exertion.io import osc

BODY = ["--age", "30", "--sex", "m", "--height", "1.78", "--weight", "75",
        "--training-level", "5"]


def _s(text: str) -> bytes:
    b = text.encode() + b"\0"
    return b + b"\0" * (-len(b) % 4)


def _bundle(*elements: bytes) -> bytes:
    return b"#bundle\0" + struct.pack(">Q", 1) + b"".join(
        struct.pack(">i", len(e)) + e for e in elements)


def _msg(address: str, tags: str, *payload: bytes) -> bytes:
    return _s(address) + _s("," + tags) + b"".join(payload)


def _nest(p: bytes, n: int) -> bytes:
    for _ in range(n):
        p = _bundle(p)
    return p


def test_the_reader_reads_what_python_osc_builds():
    from pythonosc.osc_bundle_builder import IMMEDIATELY, OscBundleBuilder
    from pythonosc.osc_message_builder import OscMessageBuilder

    b = OscBundleBuilder(IMMEDIATELY)
    m = OscMessageBuilder("/VMC/Ext/Bone/Pos")
    m.add_arg("Hips")
    for v in (0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0):
        m.add_arg(v, "f")
    b.add_content(m.build())
    m = OscMessageBuilder("/x")
    for a, t in ((7, "i"), (2.5, "d"), (b"\x01\x02\x03", "b"), (True, "T"), ("é", "s")):
        m.add_arg(a, t)
    b.add_content(m.build())
    got = osc.messages(b.build().dgram)
    assert got[0] == ("/VMC/Ext/Bone/Pos", ["Hips", 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    assert got[1] == ("/x", [7, 2.5, b"\x01\x02\x03", True, "é"])


@pytest.mark.parametrize("packet,words", [
    (_nest(_msg("/a", ""), 9), "nested more than"),
    (b"#bundle\0" + struct.pack(">Q", 1) + struct.pack(">i", -8), "element of size -8"),
    (b"#bundle\0" + struct.pack(">Q", 1) + struct.pack(">i", 1 << 30), "element of size"),
    (_s("/a") + _s(",b") + struct.pack(">i", -4), "blob"),
    (_s("/a") + _s(",i"), "past the end"),
    (_s("no-slash"), "does not start with '/'"),
    (b"/abc", "terminating zero"),
    (b"", "empty"),
])
def test_hostile_packets_are_refused_at_once(packet, words):
    t0 = time.perf_counter()
    with pytest.raises(osc.OscError, match=words):
        osc.messages(packet)
    assert time.perf_counter() - t0 < 0.1


def test_a_deep_nest_is_no_recursion_error():
    p = _msg("/a", "")
    for _ in range(5000):
        p = _bundle(p)
    with pytest.raises(osc.OscError):
        osc.messages(p[:65536 - (65536 % 4)])


def _valid_packets():
    from vmc_performer import bundles

    return [bundles(k / 60, 0.5) for k in range(3)] + [
        _msg("/exertion/power", "ff", struct.pack(">f", 100.0), struct.pack(">f", 50.0))]


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_the_reader_raises_only_its_own_error_on_any_bytes(data):
    base = data.draw(st.sampled_from(_valid_packets()))
    kind = data.draw(st.sampled_from(["random", "flip", "cut", "splice"]))
    if kind == "random":
        packet = data.draw(st.binary(max_size=512))
    elif kind == "flip":
        b = bytearray(base)
        for _ in range(data.draw(st.integers(1, 8))):
            i = data.draw(st.integers(0, len(b) - 1))
            b[i] = data.draw(st.integers(0, 255))
        packet = bytes(b)
    elif kind == "cut":
        packet = base[:data.draw(st.integers(0, len(base)))]
    else:
        i = data.draw(st.integers(0, len(base)))
        packet = base[:i] + data.draw(st.binary(max_size=64)) + base[i:]
    try:
        out = osc.messages(packet)
    except osc.OscError:
        return
    assert isinstance(out, list)


# -- running streams -------------------------------------------------------------------

def _port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def _hostile():
    """Packets that killed or froze the streams before, and random ones."""
    from pythonosc.osc_message_builder import OscMessageBuilder

    rng = np.random.default_rng(5)
    deep = _msg("/a", "")
    for _ in range(3000):
        deep = _bundle(deep)
    out = [deep[:60000], b"#bundle\0" + struct.pack(">Q", 1) + struct.pack(">i", -8)]
    for address, args in (("/VMC/Ext/Bone/Pos", ["LeftUpperLeg", 0, 0, 0, 0, 0, 0, 0]),
                          ("/VMC/Ext/Bone/Pos", ["Spine", float("nan"), 0, 0, 0, 0, 0, 1]),
                          ("/VMC/Ext/T", [float("nan")]),
                          ("/VMC/Ext/Bone/Pos", ["LeftEye", 0, 0, 0, 0, 0, 0, 1]),
                          ("/exertion/power", [float("inf"), float("nan"), -5.0, 1e30])):
        m = OscMessageBuilder(address)
        for a in args:
            m.add_arg(a) if isinstance(a, str) else m.add_arg(float(a), "f")
        out.append(m.build().dgram)
    out += [rng.integers(0, 256, int(rng.integers(1, 400)), dtype=np.uint8).tobytes()
            for _ in range(150)]
    return out


def _faces(rx) -> int:
    """How many faces arrived; each a well-formed bundle of weights in 0-1."""
    n = 0
    try:
        while True:
            msgs = osc.messages(rx.recv(65536))
            vals = [a[1] for addr, a in msgs if addr == "/VMC/Ext/Blend/Val"]
            assert vals and all(np.isfinite(v) and 0 <= v <= 1 for v in vals), msgs[:3]
            n += 1
    except (BlockingIOError, socket.timeout):
        return n


def test_a_motion_stream_survives_hostile_packets_and_keeps_sending():
    from vmc_performer import bundles, pose  # noqa: F401

    port = _port()
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    proc = subprocess.Popen([sys.executable, "-m", "exertion", "live", "--motion-from",
                             f"vmc://127.0.0.1:{port}", "--vmc",
                             f"127.0.0.1:{rx.getsockname()[1]}", "--duration", "6", *BODY],
                            stderr=subprocess.PIPE, text=True)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        deadline = time.time() + 60
        while "listening" not in proc.stderr.readline():
            assert time.time() < deadline and proc.poll() is None
        k = 0
        for k in range(60):                                   # a second of poses
            tx.sendto(bundles(k / 60, 0.5), ("127.0.0.1", port))
            time.sleep(1 / 60)
        before = _faces(rx)
        for p in _hostile():
            tx.sendto(p, ("127.0.0.1", port))
            time.sleep(0.001)
        for j in range(120):                                  # and two more seconds
            tx.sendto(bundles((k + 1 + j) / 60, 1.0), ("127.0.0.1", port))
            time.sleep(1 / 60)
        time.sleep(0.3)
        after = _faces(rx)
        assert proc.wait(30) == 0
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
        tx.close()
        rx.close()
    assert before > 40 and after > 100, (before, after, err)     # still sending
    assert "malformed packets dropped" in err and "Traceback" not in err


def test_a_power_stream_survives_hostile_packets_and_unsendable_targets():
    game = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    game.bind(("127.0.0.1", 0))
    game.settimeout(0.5)
    port = _port()
    proc = subprocess.Popen([sys.executable, "-m", "exertion", "live", "--power-from",
                             f"osc://127.0.0.1:{port}", "--characters", "2", "--duration", "3",
                             "--vmc", "[::1]:39539", "--livelink", "255.255.255.255:11111",
                             *BODY], stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 60
        while "listening" not in proc.stderr.readline():
            assert time.time() < deadline and proc.poll() is None
        for p in _hostile():
            game.sendto(p, ("127.0.0.1", port))
            time.sleep(0.001)
        for _ in range(3):                  # as a game does: power every frame
            game.sendto(_msg("/exertion/hello", ""), ("127.0.0.1", port))
            game.sendto(_msg("/exertion/power", "ff", struct.pack(">f", 100.0),
                             struct.pack(">f", 300.0)), ("127.0.0.1", port))
            time.sleep(0.02)
        got = 0
        end = time.time() + 10
        while time.time() < end and proc.poll() is None:
            try:
                osc.messages(game.recv(65536))
                got += 1
            except socket.timeout:
                pass
        assert proc.wait(30) == 0
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
        game.close()
    assert got > 50, err                                  # weights back every tick
    assert "malformed packets dropped" in err and "Traceback" not in err


@pytest.mark.parametrize("extra,words", [
    (["--subject", "x" * 70000], "--subject"),
])
def test_bad_stream_options_are_one_line(extra, words, tmp_path):
    r = subprocess.run([sys.executable, "-m", "exertion", "live", "--power-from",
                        "osc://127.0.0.1:0", *extra, *BODY], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and words in r.stderr
    assert "Traceback" not in r.stderr


def test_a_names_file_with_nan_is_refused(tmp_path):
    names = tmp_path / "names.toml"
    names.write_text("[names]\nmouth_open = { JawOpen = nan }\n")
    r = subprocess.run([sys.executable, "-m", "exertion", "live", "--power-from",
                        "osc://127.0.0.1:9", "--names", str(names), *BODY], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and "names.mouth_open.JawOpen: nan is not a weight" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def _encode(address: str, args) -> bytes:
    """An OSC message of any argument types (floats may be NaN or infinite)."""
    tags, payload = "", b""
    for a in args:
        if isinstance(a, bool):
            tags += "T" if a else "F"
        elif isinstance(a, int):
            tags += "i"
            payload += struct.pack(">i", a)
        elif isinstance(a, float):
            tags += "f"
            payload += struct.pack(">f", a)
        elif isinstance(a, str):
            tags += "s"
            payload += _s(a)
        else:
            tags += "b"
            payload += struct.pack(">i", len(a)) + a + b"\0" * (-len(a) % 4)
    return _msg(address, tags, payload)


ARG = st.one_of(st.floats(width=32), st.integers(-2 ** 31, 2 ** 31 - 1), st.booleans(),
                st.sampled_from(["Hips", "Spine", "LeftUpperLeg", "LeftEye", "", "root"]),
                st.binary(max_size=8))
ADDRESS = st.sampled_from(["/VMC/Ext/Bone/Pos", "/VMC/Ext/Root/Pos", "/VMC/Ext/T",
                           "/VMC/Ext/OK", "/exertion/power", "/exertion/hello", "/x"])


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.lists(st.tuples(ADDRESS, st.lists(ARG, max_size=10)), min_size=1, max_size=12),
       st.booleans())
def test_receivers_take_any_well_formed_messages(messages, bundled):
    """VMC poses and game power from messages of any types and values: the
    receivers raise nothing, and what they keep is finite."""
    from vmc_performer import bundles

    from exertion.io.power_link import parse_power
    from exertion.io.vmc_in import VmcReceiver
    from exertion.trainer.live_power import LivePower

    packets = [_encode(a, args) for a, args in messages]
    if bundled:
        packets = [_bundle(*packets)]
    power = np.zeros(3)
    for p in packets:
        parse_power(p, power)
    assert np.all(np.isfinite(power)) and np.all(power >= 0)
    rx = VmcReceiver("127.0.0.1", 0)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    lp = LivePower(1.7, 60, "female")
    try:
        got = []
        for k in range(8):                 # a performer, with the fuzz in between
            tx.sendto(bundles(k / 60, 0.5), ("127.0.0.1", rx.port))
            for p in packets:
                tx.sendto(p, ("127.0.0.1", rx.port))
            time.sleep(0.002)
            got += rx.poll()
        for pose in got:
            assert all(np.all(np.isfinite(v)) for pq in pose.bones.values() for v in pq)
            watts, dt = lp.push(pose)
            assert np.isfinite(watts) and np.isfinite(dt)
    finally:
        rx.close()
        tx.close()
