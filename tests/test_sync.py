"""Beep sync: real speech and gym noise, an MP4/AAC round trip, known beeps."""

import shutil
import subprocess
import sys

import numpy as np
import pytest

from exertion.io.audio import read_audio
from exertion.io.sync import NoBeep, detect_beep
from conftest import SAMPLES, shared

RATE = 48000


def _speech(seconds):
    from scipy.signal import resample_poly

    a = read_audio(shared("video/grid-bbaf2n.mpg"))
    s = resample_poly(a.samples, 160, 147) if a.rate == 44100 else a.samples
    reps = int(np.ceil(seconds * RATE / len(s)))
    return np.tile(s, reps)[: int(seconds * RATE)]


def _gym(seconds, rng):
    n = int(seconds * RATE)
    white = rng.normal(0, 1, n)
    k = np.exp(-np.arange(48) / 10.0)
    noise = np.convolve(white, k / k.sum(), mode="same") + 0.1 * white
    for t0 in rng.uniform(0, seconds - 0.5, 6):  # clanks
        i = int(t0 * RATE)
        t = np.arange(int(0.3 * RATE)) / RATE
        noise[i:i + len(t)] += 3 * np.sin(2 * np.pi * rng.uniform(500, 2500) * t) * np.exp(-t * 15)
    return noise


def _beep(freq, seconds=0.1, ramp=0.005):
    m = int(seconds * RATE)
    env = np.minimum(1, np.minimum(np.arange(m), m - np.arange(m)) / (ramp * RATE))
    return env * np.sin(2 * np.pi * freq * np.arange(m) / RATE)


def mix(seconds, beeps, snr_db, seed=0, speech=True):
    """Background (speech + gym) and beeps at (time, freq); SNR: beep RMS over
    background RMS."""
    rng = np.random.default_rng(seed)
    bg = _gym(seconds, rng)
    bg = bg / np.sqrt(np.mean(bg ** 2))
    if speech:
        sp = _speech(seconds)
        bg = bg + 2.0 * sp / (np.sqrt(np.mean(sp ** 2)) + 1e-9)
        bg = bg / np.sqrt(np.mean(bg ** 2))
    out = 0.05 * bg
    for t, f in beeps:
        b = _beep(f)
        b *= 0.05 * 10 ** (snr_db / 20) / np.sqrt(np.mean(b[int(0.005 * RATE):-int(0.005 * RATE)]
                                                          ** 2))
        i = int(round(t * RATE))
        out[i:i + len(b)] += b
    return out.astype(np.float32)


def write_mp4(path, audio):
    """A small video with the sound as AAC, as a camera writes it."""
    from exertion.samples.testvideo import write_index_video

    return write_index_video(path, int(len(audio) / RATE * 10), 64, 48, fps=10, audio=audio)


@pytest.mark.parametrize("snr_db", [10, 0, -6])
@pytest.mark.parametrize("seed", [1, 2])
def test_beep_in_speech_and_gym_noise_through_aac(tmp_path, snr_db, seed):
    rng = np.random.default_rng(seed)
    t_beep = float(rng.uniform(3, 9))
    f = write_mp4(tmp_path / "clip.mp4", mix(12, [(t_beep, 3000.0)], snr_db, seed))
    audio = read_audio(f)
    try:
        r = detect_beep(audio)  # frequency unknown: searched
    except NoBeep:
        assert snr_db < 0, "a beep at 0 dB or more must be found"
        return
    err_ms = abs(r.onset_s - t_beep) * 1000
    if snr_db >= 0:
        assert err_ms <= 1.0, f"error {err_ms:.2f} ms at {snr_db} dB"
        assert abs(r.frequency_hz - 3000) < 30 and r.confidence > 0.5
    else:
        assert err_ms <= 5.0 or r.confidence < 0.5


def test_given_frequency_window_several_beeps_and_pick(tmp_path):
    audio_data = mix(14, [(2.0, 2500.0), (6.0, 2500.0), (10.0, 4000.0)], 6, speech=False)
    audio = read_audio(write_mp4(tmp_path / "c.mp4", audio_data))
    r = detect_beep(audio, frequency=2500.0)
    assert abs(r.onset_s - 2.0) < 0.002 and len(r.candidates) == 2
    assert abs(r.runner_up.onset_s - 6.0) < 0.01
    second = detect_beep(audio, frequency=2500.0, pick=1)
    assert abs(second.onset_s - 6.0) < 0.002
    windowed = detect_beep(audio, window=(8.0, 13.0))
    assert abs(windowed.onset_s - 10.0) < 0.002 and abs(windowed.frequency_hz - 4000) < 30


def test_no_beep_is_said_plainly(tmp_path):
    audio = read_audio(write_mp4(tmp_path / "quiet.mp4", mix(6, [], 0, speech=True)))
    with pytest.raises(NoBeep, match=r"no beep found at \d+ Hz: the best candidate .* dB over "
                                     r"the noise floor"):
        detect_beep(audio, frequency=3000.0)


@pytest.mark.parametrize("name", ["cardio", "strength"])
def test_sync_command_finds_the_sample_beeps_within_1_ms(tmp_path, name):
    import json

    from exertion.io.session_file import load_session

    d = tmp_path / name
    shutil.copytree(SAMPLES / name, d)
    r = subprocess.run([sys.executable, "-m", "exertion", "sync", str(d), "--json",
                        "--plot", str(tmp_path / "beep.png")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    truth = json.loads((d / "truth.json").read_text())["beep"]["video_time_s"]
    assert abs(out["hr_offset_s"] - truth) < 0.001
    s = load_session(d)
    assert s.sync.method == "auto" and abs(s.sync.hr_offset_s - truth) < 0.001
    assert (tmp_path / "beep.png").stat().st_size > 20_000


def test_sync_without_audio_is_one_clear_line(tmp_path):
    from exertion.samples.testvideo import write_index_video

    d = tmp_path / "s"
    shutil.copytree(SAMPLES / "strength", d)
    write_index_video(d / "video.mp4", 30)
    r = subprocess.run([sys.executable, "-m", "exertion", "sync", str(d)], capture_output=True,
                       text=True)
    assert r.returncode == 2 and "no audio track, so no beep to sync by" in r.stderr


def test_speech_without_a_beep_is_no_beep():
    """The GRID clip is a talking face: its loudest tonal stretches are vowels,
    not one steady pitch, so no offset is made up."""
    with pytest.raises(NoBeep, match="not one steady pitch"):
        detect_beep(read_audio(shared("video/grid-bbaf2n.mpg")))


def _impulsive(seconds, rng, clicks_per_s=30):
    """Noise with clicks: short decaying bursts 10-30 times its level."""
    n = int(seconds * RATE)
    x = rng.normal(0, 0.05, n)
    for t0 in rng.uniform(0, seconds, int(seconds * clicks_per_s)):
        i, m = int(t0 * RATE), int(rng.uniform(0.0005, 0.003) * RATE)
        burst = np.exp(-np.arange(m) / (m / 4)) * rng.normal(1, 0.3, m)
        x[i:i + m] += rng.choice([-1, 1]) * rng.uniform(0.5, 1.5) * burst[:len(x[i:i + m])]
    return x


@pytest.mark.parametrize("seed", [0, 5, 10])
def test_abrupt_beep_in_impulsive_noise_through_aac_within_1_ms(tmp_path, seed):
    rng = np.random.default_rng(seed)
    x = _impulsive(12, rng)
    t_beep = float(rng.uniform(3, 9))
    m = int(0.1 * RATE)
    i = int(round(t_beep * RATE))
    x[i:i + m] += 0.05 * 2 * np.sqrt(2) * np.sin(2 * np.pi * 3000 * np.arange(m) / RATE)  # 6 dB
    r = detect_beep(read_audio(write_mp4(tmp_path / "c.mp4", x.astype(np.float32))))
    assert abs(r.onset_s - t_beep) * 1000 <= 1.0
