"""A second camera for the tests: the main video's sound delayed by a
fraction of a second (quieter, with hiss), under a small grey picture."""

import numpy as np


def delayed_camera(main_video, out, delay_s: float, seconds: float | None = None):
    """The camera started ``delay_s`` before the main video: its sound is the
    main's, later by delay_s (offset_s = +delay_s)."""
    import av
    from scipy.ndimage import shift

    from exertion.io.audio import read_audio

    a = read_audio(main_video, (0.0, seconds) if seconds else None)
    rate = a.rate
    x = a.samples.astype(np.float64)
    n = int(np.floor(delay_s * rate))
    y = np.concatenate([np.zeros(n), x])
    y = shift(y, delay_s * rate - n, order=3, mode="constant")
    y = 0.6 * y + 0.002 * np.random.default_rng(0).standard_normal(len(y))
    with av.open(str(out), "w") as c:
        vs = c.add_stream("libx264", rate=30)
        vs.width = vs.height = 32
        vs.pix_fmt = "yuv420p"
        au = c.add_stream("aac", rate=rate)
        frame = np.full((32, 32, 3), 200, np.uint8)
        for _ in range(int(len(y) / rate * 30)):
            for p in vs.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")):
                c.mux(p)
        for p in vs.encode():
            c.mux(p)
        y32 = y.astype(np.float32)
        for i in range(0, len(y32) - 1024, 1024):
            f = av.AudioFrame.from_ndarray(y32[None, i:i + 1024], format="flt", layout="mono")
            f.sample_rate = rate
            f.pts = i
            for p in au.encode(f):
                c.mux(p)
        for p in au.encode():
            c.mux(p)
    return out


def add_camera(session_dir, name, file):
    p = session_dir / "session.toml"
    p.write_text(p.read_text().replace(
        '[media]\nvideo = "video.mp4"',
        f'[media]\nvideo = "video.mp4"\n\n[[media.cameras]]\nname = "{name}"\nfile = "{file}"'))
