"""The participant video of a sample session: the procedural head with the
participant's own identity, driven by the ground-truth curves, with camera
shake, slow lighting change, blinks, a gym backdrop and gym sound with the
heart-rate monitor's beep. 640x480, 30 fps, H.264 + AAC."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np

from exertion.samples.effort import FPS, Truth
from exertion.samples.scenarios import Scenario
from exertion.viewer.procedural import Identity, build_head
from exertion.viewer.render import HeadRenderer

WIDTH, HEIGHT = 640, 480
RATE = 48000


def _backdrop(rng) -> np.ndarray:
    """A gym wall: warm gradient, a window band, equipment silhouettes."""
    h, w = HEIGHT + 40, WIDTH + 40
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    img = np.empty((h, w, 3), np.float32)
    img[...] = np.array([0.42, 0.40, 0.37]) + (y / h)[..., None] * np.array([-0.12, -0.12, -0.1])
    img[(y > 60) & (y < 150)] = np.array([0.62, 0.68, 0.72])            # windows
    for k in range(0, w, 110):
        img[(y > 60) & (y < 150) & (np.abs(x - k) < 5)] = (0.25, 0.25, 0.26)   # mullions
    img[y > h * 0.78] = np.array([0.30, 0.27, 0.25])                    # floor
    for cx, top, bw in ((70, 230, 60), (560, 250, 70), (480, 300, 24)):
        img[(np.abs(x - cx) < bw / 2) & (y > top)] = (0.16, 0.16, 0.18)     # machines, rack
    img += rng.normal(0, 0.012, img.shape).astype(np.float32)
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


def _audio(sc: Scenario, rng) -> np.ndarray:
    n = int(sc.duration_s * RATE)
    t = np.arange(n) / RATE
    # room noise: white noise through a gentle low-pass (pinkish)
    white = rng.normal(0, 1, n)
    k = np.exp(-np.arange(64) / 12.0)
    noise = np.convolve(white, k / k.sum(), mode="same") * 0.05 + white * 0.004
    sig = noise
    # a ventilation hum
    sig = sig + 0.006 * np.sin(2 * np.pi * 100 * t) + 0.003 * np.sin(2 * np.pi * 200 * t)
    for ph in sc.phases:
        if ph.rep_period_s:       # weights: a clank at the end of each rep
            for r0 in np.arange(ph.start_s, ph.end_s, ph.rep_period_s):
                sig = _add(sig, _clank(rng), int((r0 + ph.rep_period_s * 0.95) * RATE))
        elif ph.intensity > 0.2:  # treadmill: footfalls
            step = 0.75 - 0.4 * ph.intensity
            for s0 in np.arange(ph.start_s, ph.end_s, step):
                sig = _add(sig, _thump(rng, ph.intensity), int(s0 * RATE))
    for s0 in rng.uniform(min(8, sc.duration_s * 0.3), sc.duration_s * 0.9, 4):  # voices
        sig = _add(sig, _voice(rng, 1.5 + rng.uniform(0, 1.5)), int(s0 * RATE))
    # the heart-rate monitor's beep: 120 ms, 5 ms ramps
    m = int(0.12 * RATE)
    env = np.minimum(1, np.minimum(np.arange(m), m - np.arange(m)) / (0.005 * RATE))
    beep = 0.25 * env * np.sin(2 * np.pi * sc.beep_hz * np.arange(m) / RATE)
    sig = _add(sig, beep, int(round(sc.beep_s * RATE)))
    return np.clip(sig, -1, 1).astype(np.float32)


def _add(sig, piece, at):
    end = min(len(sig), at + len(piece))
    if at < end:
        sig[at:end] += piece[:end - at]
    return sig


def _clank(rng):
    m = int(0.35 * RATE)
    t = np.arange(m) / RATE
    freqs = rng.uniform(400, 3000, 5)
    return sum(0.05 * np.sin(2 * np.pi * f * t) * np.exp(-t * rng.uniform(8, 20))
               for f in freqs)


def _thump(rng, intensity):
    m = int(0.12 * RATE)
    t = np.arange(m) / RATE
    return (0.04 + 0.05 * intensity) * np.sin(2 * np.pi * 70 * t) * np.exp(-t * 35) \
        + rng.normal(0, 0.01, m) * np.exp(-t * 60)


def _voice(rng, seconds):
    """Speech-like: a buzzing source through moving formants, in syllables."""
    m = int(seconds * RATE)
    t = np.arange(m) / RATE
    f0 = 120 + 25 * np.sin(2 * np.pi * 0.7 * t)
    src = np.sign(np.sin(2 * np.pi * np.cumsum(f0) / RATE)) * 0.5
    out = np.zeros(m)
    for f1 in (rng.uniform(500, 800), rng.uniform(1100, 1800)):
        out += np.sin(2 * np.pi * f1 * t) * src
    syll = np.clip(np.sin(2 * np.pi * rng.uniform(3.5, 5) * t), 0, 1) ** 2
    return 0.02 * out * syll * np.minimum(1, np.minimum(t, seconds - t) * 4)


def write_participant_video(sc: Scenario, truth: Truth, path: Path) -> None:
    import av

    rng = np.random.default_rng(sc.seed + 7)
    ident = Identity(**{k: v for k, v in sc.identity.items()})
    head = build_head(ident, name=f"participant {sc.participant.id}")
    backdrop = _backdrop(rng)
    n = len(truth.frame_t)
    # camera shake: smoothed random walks (mm, degrees); light drifting slowly
    shake = np.cumsum(rng.normal(0, 1, (n, 4)), axis=0)
    shake -= np.convolve(shake[:, 0], np.ones(1), "same")[:, None] * 0
    for j in range(4):
        s = shake[:, j]
        shake[:, j] = s - np.convolve(s, np.ones(61) / 61, mode="same")
    shake *= np.array([0.0012, 0.0012, 0.002, 0.25]) / (np.abs(shake).max(axis=0) + 1e-9)
    gain = 1.0 + 0.12 * np.sin(2 * np.pi * truth.frame_t / 47.0) \
        + 0.05 * np.sin(2 * np.pi * truth.frame_t / 13.0)
    blinks = np.zeros(n)
    t_blink = 2.0
    while t_blink < sc.duration_s:
        i0 = int(t_blink * FPS)
        blinks[i0:i0 + 6] = np.array([0.5, 1.0, 1.0, 0.7, 0.35, 0.1])[:max(0, min(6, n - i0))]
        t_blink += rng.uniform(2.5, 6.0)

    out = av.open(str(path), "w")
    vs = out.add_stream("libx264", rate=int(FPS))
    vs.width, vs.height, vs.pix_fmt = WIDTH, HEIGHT, "yuv420p"
    vs.options = {"crf": "30", "preset": "medium", "x264-params": "keyint=60:min-keyint=30"}
    vs.codec_context.gop_size = 60
    aus = out.add_stream("aac", rate=RATE)
    aus.layout = "mono"
    aus.bit_rate = 48000
    audio = _audio(sc, rng)
    audio_at = 0

    def mux_audio(until: int):
        nonlocal audio_at
        while audio_at < min(until, len(audio)):
            chunk = audio[audio_at:audio_at + 1024]
            af = av.AudioFrame.from_ndarray(chunk[None, :], format="flt", layout="mono")
            af.sample_rate = RATE
            af.pts = audio_at
            af.time_base = Fraction(1, RATE)
            for p in aus.encode(af):
                out.mux(p)
            audio_at += len(chunk)

    with HeadRenderer(head, WIDTH, HEIGHT, samples=4, yfov=0.5) as r:
        for i in range(n):
            values = {ch: float(v[i]) for ch, v in truth.curves.items()}
            targets = head.target_weights(values)
            targets["eyeBlink_L"] = targets["eyeBlink_R"] = float(blinks[i])
            r.set_view(offset=shake[i, :3], roll_deg=float(shake[i, 3]), light_gain=float(gain[i]))
            color, depth = r.render_with_depth(targets=targets)
            ox = int(20 + shake[i, 0] * 4000)
            oy = int(20 - shake[i, 1] * 4000)
            bg = backdrop[oy:oy + HEIGHT, ox:ox + WIDTH]
            frame = np.where((depth > 0)[..., None], color, bg)
            vf = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")
            vf.pts = i
            vf.time_base = Fraction(1, int(FPS))
            for p in vs.encode(vf):
                out.mux(p)
            mux_audio(int((i + 1) / FPS * RATE))  # interleaved, as cameras write
        for p in vs.encode(None):
            out.mux(p)
    mux_audio(len(audio))
    for p in aus.encode(None):
        out.mux(p)
    out.close()
