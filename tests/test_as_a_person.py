"""The annotator used as a person uses it: a real X window (Xvfb at a
laptop's 1366x768, openbox managing it), keys and the mouse through
xdotool, a virtual nanoKONTROL2 over JACK; judged by the files on disk and
the pixels on screen (tests/desktop.py)."""

import hashlib
import json
import shutil
import time
import tomllib

import numpy as np
import pytest

from conftest import SAMPLES
from desktop import Desktop, centre, missing

pytestmark = pytest.mark.skipif(bool(missing()), reason=f"needs {', '.join(missing())} "
                                "(Debian xvfb, openbox, xdotool; .ci/run installs them)")


@pytest.fixture(scope="module")
def desktop(tmp_path_factory):
    d = Desktop(tmp_path_factory.mktemp("config"))
    yield d
    d.close()


@pytest.fixture
def session(tmp_path):
    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    return d


def _keys(session, annotator):
    data = json.loads((session / "annotations" / f"{annotator}.json").read_text())
    return {c["id"]: list(zip(c["times"], c["values"])) for c in data["channels"]}


def _place(desktop, session, annotator):
    cfg = tomllib.loads((desktop.env_config / "exertion" / "settings.toml").read_text())
    for p in cfg.get("places", []):
        if p["annotator"] == annotator and p["session"] == str(session.resolve()):
            return p
    return None


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _region(img, rect, window=None):
    x, y, w, h = rect
    return img[y:y + h, x:x + w].astype(int)


def test_open_menus_take_their_arrows_and_esc_closes_them(desktop, session, tmp_path):
    where = desktop.open(session, "menus")
    desktop.key("End", "Home")                                   # the playhead at 0
    before = desktop.screenshot(tmp_path / "before.png")
    desktop.key("alt+f")                                         # File opens
    desktop.key("Down", "Down")
    opened = desktop.screenshot(tmp_path / "file-menu.png")
    fx, fy, fw, fh = where["menus"]["File"]
    below = [fx, fy + fh, 200, 120]                              # where the menu drops
    assert np.abs(_region(opened, below) - _region(before, below)).mean() > 10   # it is open
    desktop.key("Escape")
    desktop.key("alt+v", "Right", "Escape", "Escape")            # View open: Right is the menu's
    desktop.key("ctrl+q")
    assert desktop.quit_app(keys=()) == 0
    keys = _keys(session, "menus")
    assert all(v == [] for v in keys.values()), keys             # Down keyed nothing
    assert _place(desktop, session, "menus")["time"] == 0.0      # Right stepped nothing


def test_a_spin_box_keeps_its_keys_then_enter_gives_them_back(desktop, session):
    where = desktop.open(session, "fields")
    desktop.key("Home")
    desktop.click(*centre(where["sync_offset"]))
    desktop.key("ctrl+a")
    desktop.type("3.5")
    desktop.key("Return")                                        # taken; the keys go back
    desktop.key("Up", "Up", "q")                                 # channel 1 up three times
    assert desktop.quit_app() == 0
    sync = tomllib.loads((session / "session.toml").read_text())["sync"]
    assert sync["hr_offset_s"] == pytest.approx(3.5)
    keys = _keys(session, "fields")
    assert keys["mouth_stretch"] == [(0.0, pytest.approx(0.15))]


def test_esc_leaves_a_field_without_the_typing_and_keys_work_again(desktop, session):
    where = desktop.open(session, "esc")
    desktop.key("Home")
    desktop.click(*centre(where["jump_box"]))
    desktop.key("ctrl+a")
    desktop.type("99")
    desktop.key("Escape", "bracketright")                        # ] jumps N (still 10) frames
    desktop.key("Up")
    assert desktop.quit_app() == 0
    assert _keys(session, "esc")["mouth_stretch"] == [(pytest.approx(10 / 30), 0.05)]


def test_a_blind_session_leaves_the_full_keying_byte_for_byte(desktop, tmp_path):
    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d)
    full = d / "annotations" / "keyer.json"
    before = _sha(full)
    desktop.open(d, "keyer", "--poses", "poses18")
    desktop.key(*["q"] * 6, "period", "w", "w", "period", "period", "r")
    shot = desktop.screenshot(tmp_path / "blind.png")
    assert shot.shape[:2] == (768, 1366)
    assert desktop.quit_app() == 0
    assert _sha(full) == before
    rated = json.loads((d / "annotations" / "poses" / "poses18" / "keyer.json").read_text())
    got = {c["id"]: c["values"] for c in rated["channels"]}
    assert got["mouth_stretch"] == [pytest.approx(0.30)] and got["mouth_open"] == [0.1]
    assert got["brows"] == [0.05]


def test_the_loop_band_is_drawn_between_in_and_out(desktop, session, tmp_path):
    where = desktop.open(session, "loop")
    desktop.key("Home")
    for _ in range(10):
        desktop.key("shift+Right", gap=0.05)                     # 10 s
    desktop.key("i")
    for _ in range(20):
        desktop.key("shift+Right", gap=0.05)                     # 30 s
    desktop.key("o", "Home")
    time.sleep(0.4)
    img = desktop.screenshot(tmp_path / "loop.png")
    m = where["map"]
    y = int(m["by"] + m["ay"] * 0.93)                            # high on the plot, no curve

    def px(t):
        return img[y, int(m["bx"] + m["ax"] * t)].astype(int)
    inside, outside = px(20.0), px(45.0)
    assert inside[0] - outside[0] > 8 and inside[1] - outside[1] > 5   # a yellow tint
    assert np.abs(px(15.0) - inside).max() < 6                    # the band, all along
    assert desktop.quit_app() == 0


@pytest.fixture(scope="module")
def jack():
    from exertion.devices import jack as jack_server

    if not jack_server.available():
        pytest.skip("jackd (Debian jackd2) is not installed; .ci/run installs it")
    with jack_server.jack_midi(period=256) as backend:
        yield backend


def test_every_fader_burst_ends_where_the_hand_stopped(desktop, session, jack):
    """A virtual nanoKONTROL2 over JACK, seen by the window as hardware is:
    on each of 12 frames a burst of 5 fader moves 20 ms apart; each frame's
    key is the burst's last value."""
    import random

    import mido

    from exertion.devices.jack import BACKEND

    out = jack.open_output("nanoKONTROL2 MIDI 1", virtual=True)
    try:
        desktop.open(session, "fader", env={"MIDO_BACKEND": BACKEND})
        time.sleep(2.5)                                   # the surface is found (polled)
        desktop.key("Home")
        out.send(mido.Message("control_change", control=0, value=0))   # picked up at 0
        time.sleep(0.4)
        rng = random.Random(11)
        want = {}
        for frame in range(1, 13):
            desktop.key("Right", gap=0.25)
            values = [rng.randint(0, 127) for _ in range(5)]
            for v in values:
                out.send(mido.Message("control_change", control=0, value=v))
                time.sleep(0.02)
            want[frame] = values[-1] / 127
            time.sleep(0.45)                              # the hand rests: the gesture ends
        assert desktop.quit_app() == 0
    finally:
        out.close()
    keyed = {round(t * 30): v for t, v in _keys(session, "fader")["mouth_stretch"]}
    wrong = {f: (keyed.get(f), w) for f, w in want.items()
             if keyed.get(f) is None or abs(keyed[f] - w) > 1e-6}
    assert not wrong, desktop.log.read_text()[-1500:]


def test_a_proposal_rescale_by_the_mouse_and_its_undo(desktop, session, tmp_path):
    """Drag a proposal curve down with the mouse: its range follows; Ctrl+S
    writes it to the layer; Ctrl+Z takes it back, and Ctrl+S writes that."""
    from exertion.io.proposal_file import read_layer, write_layer
    from exertion.io.session_file import load_session
    from exertion.proposal import ProposalLayer, ProposedChannel

    s = load_session(session)
    ch = {c.id: c for c in s.channels}
    t = np.arange(0, 60, 0.5)
    layer = ProposalLayer("assist", {"mouth_open": ProposedChannel(
        ch["mouth_open"], t, 0.6 + 0.1 * np.sin(t / 3), 0.0, 1.0)}, 30.0,
        provenance={"model_package": "test"})
    path = session / "annotations" / "assist.json"
    path.parent.mkdir(exist_ok=True)
    write_layer(path, layer)
    where = desktop.open(session, "drag")
    desktop.key("2")                                      # mouth open is the active channel
    m = where["map"]
    x = 20.0
    v = 0.6 + 0.1 * np.sin(x / 3)
    start = (m["bx"] + m["ax"] * x, m["by"] + m["ay"] * v)
    desktop.drag(start, (start[0], m["by"] + m["ay"] * v / 2))
    desktop.key("ctrl+s")
    hi = read_layer(path).channels["mouth_open"].hi
    assert hi == pytest.approx(0.5, abs=0.06)              # the point grabbed followed
    desktop.key("ctrl+z", "ctrl+s")
    assert read_layer(path).channels["mouth_open"].hi == 1.0
    assert desktop.quit_app() == 0
    assert _keys(session, "drag")["mouth_open"] == []       # a rescale keys nothing


def _preview(desktop, tmp_path):
    import subprocess
    import sys

    from conftest import SHARED

    motion = SHARED / "motion" / "cmu-01_01-jumps.bvh"
    if not motion.exists():
        pytest.skip("../shared/data/motion/cmu-01_01-jumps.bvh is not here")
    proc = subprocess.Popen([sys.executable, "-m", "exertion", "preview", str(motion), "--age",
                             "30", "--sex", "f", "--height", "1.7", "--weight", "65",
                             "--training-level", "5"], env=desktop.env, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    r = subprocess.run(["xdotool", "search", "--sync", "--onlyvisible", "--name",
                        "exertion preview"], env=desktop.env, capture_output=True, text=True,
                       timeout=90)
    wid = r.stdout.split()[0]
    subprocess.run(["xdotool", "windowactivate", "--sync", wid], env=desktop.env, timeout=30)
    time.sleep(2.0)                                        # the first faces arrive
    geo = subprocess.run(["xdotool", "getwindowgeometry", "--shell", wid], env=desktop.env,
                         capture_output=True, text=True, timeout=30).stdout
    g = dict(line.split("=") for line in geo.split())
    return proc, {k: int(g[k]) for k in ("X", "Y", "WIDTH", "HEIGHT")}


def test_the_preview_fits_a_laptop_takes_its_keys_and_ends_at_once(desktop, tmp_path):
    proc, g = _preview(desktop, tmp_path)
    try:
        assert g["Y"] + g["HEIGHT"] <= 768 and g["X"] + g["WIDTH"] <= 1366   # all on screen
        plot = (g["X"], g["Y"] + g["HEIGHT"] // 2, g["WIDTH"], g["HEIGHT"] // 2)
        a = _region(desktop.screenshot(tmp_path / "a.png"), plot)
        time.sleep(0.6)
        b = _region(desktop.screenshot(tmp_path / "b.png"), plot)
        assert np.abs(a - b).max() > 0                     # playing: the playhead moves
        desktop.key("space")                               # pause, wherever focus is
        time.sleep(0.3)
        c = _region(desktop.screenshot(tmp_path / "c.png"), plot)
        time.sleep(0.6)
        d = _region(desktop.screenshot(tmp_path / "d.png"), plot)
        assert np.abs(c - d).max() == 0
        t0 = time.monotonic()
        desktop.key("Escape")
        proc.wait(10)
        assert time.monotonic() - t0 < 1.0 + 0.12          # ends within a second
        assert proc.returncode == 0 and "preview closed" in proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
    proc, _ = _preview(desktop, tmp_path)
    try:
        desktop.key("ctrl+q")
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
