"""Several cameras per session (issue 16, part 1): [[media.cameras]] read,
written and checked; a camera aligned to the main video by its sound
(GCC-PHAT) within 1 ms; shown and nudged in the annotator."""

import shutil
import subprocess
import sys

import numpy as np
import pytest

from exertion.io.camsync import camera_offset, gcc_phat
from exertion.io.session_file import load_session, write_session
from camera_maker import add_camera, delayed_camera
from conftest import SAMPLES
from helpers import VALID, make_session


@pytest.fixture(scope="module")
def camera(tmp_path_factory):
    d = tmp_path_factory.mktemp("cam")
    return delayed_camera(SAMPLES / "cardio" / "video.mp4", d / "side.mp4", 0.4321, 70)


def test_gcc_phat_finds_a_fractional_delay_in_coloured_noise():
    rng = np.random.default_rng(3)
    x = np.convolve(rng.standard_normal(48000), np.ones(8) / 8, "same")   # coloured
    from scipy.ndimage import shift

    y = shift(np.concatenate([np.zeros(500), x]), 0.37, order=3)[:len(x)]
    lag, conf = gcc_phat(x, y + 0.05 * rng.standard_normal(len(x)), 16000, 1.0)
    assert abs(lag - 500.37 / 16000) < 2e-5 and conf > 0.5
    lag, conf = gcc_phat(x, rng.standard_normal(len(x)), 16000, 1.0)      # unrelated
    assert conf < 0.3


def test_a_camera_is_aligned_by_its_sound_within_a_millisecond(camera):
    offset, conf = camera_offset(SAMPLES / "cardio" / "video.mp4", camera)
    assert abs(offset - 0.4321) < 0.001 and conf > 0.8


def test_cameras_in_session_toml_are_checked_synced_and_kept(tmp_path, camera):
    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    shutil.copy(camera, d / "side.mp4")
    add_camera(d, "side", "side.mp4")
    s = load_session(d)
    assert [(c.name, c.file.name, c.offset_s) for c in s.cameras] == [("side", "side.mp4", None)]
    r = subprocess.run([sys.executable, "-m", "exertion", "sync", str(d), "--cameras"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "camera side: offset +0.43" in r.stdout
    cam = load_session(d).cameras[0]
    assert abs(cam.offset_s - 0.4321) < 0.001 and cam.confidence > 0.8
    write_session(load_session(d))                      # written back as it was read
    assert load_session(d).cameras[0].offset_s == cam.offset_s
    bad = make_session(tmp_path / "bad", VALID.replace(
        "[heart_rate]", '[[media.cameras]]\nname = "a"\nfile = "gone.mp4"\n'
        'offset_s = "soon"\n\n[heart_rate]', 1))
    r = subprocess.run([sys.executable, "-m", "exertion", "check", str(bad)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "media.cameras[0].file: file not found: gone.mp4" in r.stdout + r.stderr
    assert "media.cameras[0].offset_s" in r.stdout + r.stderr


def test_v_shows_the_camera_seeking_with_the_main_video_and_a_nudge_is_saved(qtbot, tmp_path,
                                                                             camera):
    from exertion.annotator.app import build_window

    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    shutil.copy(camera, d / "side.mp4")
    add_camera(d, "side", "side.mp4")
    text = (d / "session.toml").read_text().replace('file = "side.mp4"',
                                                      'file = "side.mp4"\noffset_s = 0.4321')
    (d / "session.toml").write_text(text)
    w, _ = build_window(d, "alice", avatar_size=128)
    qtbot.addWidget(w)
    w.show()
    try:
        qtbot.waitUntil(lambda: w.video_view.shown > 0, timeout=20000)
        w.seek(10.0)
        qtbot.waitUntil(lambda: w._shown_frame == 300, timeout=20000)
        w.act("switch_camera")
        assert w.cameras.current == 1 and w.camera_nudge.isVisibleTo(w)
        want = round((10.0 + 0.4321) * 30)
        qtbot.waitUntil(lambda: w._shown_frame == want, timeout=20000)
        grey = w.video_view.pixmap().toImage().pixelColor(5, 5)
        assert grey.red() > 150                          # the camera's picture, not the main's
        w.seek(20.0)                                     # seeking moves the camera too
        qtbot.waitUntil(lambda: w._shown_frame == round(20.4321 * 30), timeout=20000)
        w.camera_nudge.nudge(1, 0)                       # +1 frame, saved as manual
        cam = load_session(d).cameras[0]
        assert cam.offset_s == pytest.approx(0.4321 + 1 / 30, abs=1e-6)
        assert cam.confidence is None
        qtbot.waitUntil(lambda: w._shown_frame == round((20.4321 + 1 / 30) * 30), timeout=20000)
        w.act("switch_camera")
        assert w.cameras.current == 0 and not w.camera_nudge.isVisibleTo(w)
        qtbot.waitUntil(lambda: w._shown_frame == 600, timeout=20000)
    finally:
        w.shutdown()


def test_check_names_a_truncated_camera_and_one_outside_the_folder(tmp_path):
    import subprocess
    import sys

    from conftest import SAMPLES

    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d)
    (d / "side.mp4").write_bytes((d / "video.mp4").read_bytes()[:300000])      # cut short
    outside = tmp_path / "elsewhere.mp4"
    shutil.copy(d / "video.mp4", outside)
    with open(d / "session.toml", "a") as f:
        f.write(f'\n[[media.cameras]]\nname = "side"\nfile = "side.mp4"\n'
                f'\n[[media.cameras]]\nname = "far"\nfile = "{outside}"\n')
    r = subprocess.run([sys.executable, "-m", "exertion", "check", str(d)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2
    assert "media.cameras[0] (side)" in r.stderr and "truncated" in r.stderr
    assert "media.cameras[1] (far)" in r.stderr and "outside the session folder" in r.stderr
