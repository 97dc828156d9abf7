import subprocess
import sys

import numpy as np
import pytest

from exertion.io.hr import read_hr_log
from exertion.io.inspect import check_session
from exertion.samples import SCENARIOS, generate
from conftest import SAMPLES


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_bundled_samples_pass_check(name):
    session, problems, notes = check_session(SAMPLES / name)
    assert problems == [] and notes == []
    assert session.generated
    assert session.participant.id == SCENARIOS[name].participant.id


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_generator_is_deterministic_and_matches_the_bundled_files(tmp_path, name):
    folder = generate(SCENARIOS[name], tmp_path, video=False)
    for f in ("hr.sdf", "truth.json"):
        assert (folder / f).read_bytes() == (SAMPLES / name / f).read_bytes(), f


def test_cardio_heart_rate_rises_then_recovers():
    log = read_hr_log(SAMPLES / "cardio" / "hr.sdf")
    t, hr = log.hr.times, log.hr.values
    beep = SCENARIOS["cardio"].beep_s
    rest = hr[t + beep < 10].mean()
    peak = hr[(t + beep > 110) & (t + beep < 125)].mean()
    end = hr[t + beep > 170].mean()
    assert peak > rest + 50
    assert rest < end < peak - 20
    assert len(log.rr_ms) > 300
    assert abs(log.rr_ms.sum() / 1000 - log.duration_s) < 3


def test_samples_module_runs(tmp_path):
    r = subprocess.run([sys.executable, "-c",
                        "from exertion.samples import generate_all; import sys; "
                        "print(generate_all(sys.argv[1], video=False))", str(tmp_path)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "strength" / "session.toml").exists()


def _audio(path):
    import av

    c = av.open(str(path))
    chunks, t0 = [], None
    for f in c.decode(audio=0):
        if t0 is None:
            t0 = float(f.pts * f.time_base)
        chunks.append(f.to_ndarray().mean(axis=0))
    rate = c.streams.audio[0].rate
    c.close()
    return np.concatenate(chunks), rate, t0


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_sample_video_is_640x480_30fps_h264_with_aac_audio(name):
    from exertion.io.video import VideoSource

    sc = SCENARIOS[name]
    with VideoSource(SAMPLES / name / "video.mp4", prefetch=False) as v:
        assert (v.info.width, v.info.height, v.info.fps, v.info.codec) == (640, 480, 30.0, "h264")
        assert v.info.has_audio
        assert v.frame_count == int(sc.duration_s * 30)
    import av

    c = av.open(str(SAMPLES / name / "video.mp4"))
    assert c.streams.audio[0].codec_context.name == "aac"
    c.close()


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_the_beep_is_in_the_audio_at_the_truth_time(name):
    sc = SCENARIOS[name]
    audio, rate, t0 = _audio(SAMPLES / name / "video.mp4")
    win = int(0.02 * rate)
    t = np.arange(win) / rate
    probe = np.exp(-2j * np.pi * sc.beep_hz * t)
    power = np.array([abs(np.dot(audio[i:i + win], probe))
                      for i in range(0, len(audio) - win, win // 2)])
    loudest = np.argmax(power) * (win // 2) / rate + (t0 or 0.0)
    assert abs(loudest - (sc.beep_s + 0.06)) < 0.07  # inside the 120 ms tone
    assert power.max() > 8 * np.median(power)


def test_the_participant_face_follows_the_true_mouth_curve():
    import json

    from exertion.io.video import VideoSource

    truth = json.loads((SAMPLES / "cardio" / "truth.json").read_text())
    mouth = np.asarray(truth["curves"]["mouth_open"])
    lo, hi = int(np.argmin(mouth[:3000])), int(np.argmax(mouth))
    assert mouth[hi] - mouth[lo] > 0.3
    with VideoSource(SAMPLES / "cardio" / "video.mp4", prefetch=False) as v:
        a, b = v.frame(lo).astype(int), v.frame(hi).astype(int)
    region = (slice(240, 400), slice(240, 400))  # the lower face
    dark = lambda img: (img[region].sum(axis=2) < 300).sum()  # noqa: E731 mouth interior
    assert dark(b) > 1.3 * dark(a) + 100


def test_samples_are_small_enough_to_bundle():
    total = sum(f.stat().st_size for f in SAMPLES.rglob("*") if f.is_file())
    assert total < 15 * 1024 * 1024
