import random
import time

import av
import numpy as np
import pytest

from exertion.io.video import VideoError, VideoSource, make_proxy, probe
from exertion.samples.testvideo import read_index, write_index_video
from conftest import shared


@pytest.fixture(scope="module")
def indexed(tmp_path_factory):
    """H.264 with B-frames and a 40-frame GOP; every frame shows its index."""
    return write_index_video(tmp_path_factory.mktemp("v") / "idx.mp4", 200, gop=40,
                             bframes=2, audio=True)


def test_metadata(indexed):
    with VideoSource(indexed, prefetch=False) as s:
        i = s.info
        assert (i.frame_count, i.fps, i.width, i.height) == (200, 30.0, 320, 240)
        assert i.duration_s == pytest.approx(200 / 30)
        assert i.has_audio and i.codec == "h264" and i.rotation == 0
        assert i.keyframes == 5
        assert s.time_of(30) == pytest.approx(1.0)
        assert s.index_at(1.0) == 30 and s.index_at(1.0 + 0.5 / 30) == 30
        assert s.index_at(-3) == 0 and s.index_at(99) == 199


def test_random_access_is_frame_exact_in_both_directions(indexed):
    with VideoSource(indexed, prefetch=False, cache_mb=1) as s:  # tiny cache: real decoding
        order = random.Random(3).sample(range(200), 200)
        assert [read_index(s.frame(i)) for i in order] == order
        back = list(range(199, -1, -3))
        assert [read_index(s.frame(i)) for i in back] == back
        t, img = s.frame_at(2.0)
        assert t == 60 and read_index(img) == 60


def test_frames_behind_a_decoded_one_are_cached(indexed):
    with VideoSource(indexed, prefetch=False) as s:
        s.frame(79)
        assert all(s.cached(i) for i in range(40, 80))  # its GOP, decoded on the way
        t = time.perf_counter()
        for i in range(78, 39, -1):
            s.frame(i)
        assert time.perf_counter() - t < 0.05


def test_prefetch_follows_the_playing_direction(indexed):
    with VideoSource(indexed, prefetch_frames=20) as s:
        s.frame(100)
        s.hint(100, +1)
        deadline = time.time() + 5
        while not all(s.cached(i) for i in range(101, 121)) and time.time() < deadline:
            time.sleep(0.01)
        assert all(s.cached(i) for i in range(101, 121))
        s.frame(30)
        s.hint(30, -1)
        deadline = time.time() + 5
        while not all(s.cached(i) for i in range(10, 30)) and time.time() < deadline:
            time.sleep(0.01)
        assert all(s.cached(i) for i in range(10, 30))
        assert read_index(s.frame(12)) == 12


def _wait(cond, seconds=5.0):
    deadline = time.time() + seconds
    while not cond() and time.time() < deadline:
        time.sleep(0.01)
    return cond()


def test_backwards_the_prefetcher_decodes_the_group_before_the_playhead(indexed):
    """Played backwards, the group before the playhead's (keyframe to
    keyframe, frames 120-159 here) is decoded whole while the playhead is
    still in its own, and positions moving within the job do not restart it."""
    with VideoSource(indexed, prefetch_frames=10) as s:
        s.frame(175)
        s.hint(175, -1)
        assert _wait(lambda: all(s.cached(i) for i in range(160, 175)))   # the rest of its own
        for i in range(174, 168, -1):            # playing on backwards, a hint per frame
            s.frame(i)
            s.hint(i, -1)
            time.sleep(0.01)
        assert _wait(lambda: all(s.cached(i) for i in range(120, 160)))   # the group before
        assert [read_index(s.frame(i)) for i in (159, 140, 120)] == [159, 140, 120]


def test_backwards_with_a_small_cache_the_frames_passed_make_room(indexed):
    """A cache that holds 60 frames: the frames played past (more than
    prefetch_frames after the playhead) are dropped first, not the frames
    about to be shown."""
    per_frame = 320 * 240 * 3
    with VideoSource(indexed, prefetch_frames=5, cache_mb=1) as s:
        s._cache.budget = 75 * per_frame                  # frames_fitting() == 60
        assert s.frames_fitting() == 60
        for i in range(199, 150, -1):
            s.frame(i)
            s.hint(i, -1)
            time.sleep(0.005)
        assert _wait(lambda: all(s.cached(i) for i in range(120, 151)))
        assert not any(s.cached(i) for i in range(160, 200))   # played past: dropped
        assert s._cache.used <= s._cache.budget


def test_all_intra_proxy(indexed, tmp_path):
    calls = []
    proxy = make_proxy(indexed, tmp_path / "proxy.mp4", height=240,
                       progress=lambda d, n: calls.append((d, n)))
    assert calls[-1] == (200, 200)
    with VideoSource(indexed, proxy=proxy, prefetch=False, cache_mb=1) as s:
        assert s.info.frame_count == 200
        for i in random.Random(5).sample(range(200), 50):
            assert read_index(s.frame(i)) == i
    c = av.open(str(proxy))
    keys = sum(p.is_keyframe for p in c.demux(video=0) if p.size)
    c.close()
    assert keys == 200


def test_real_grid_clip_opens_and_decodes_exactly():
    clip = shared("video/grid-bbaf2n.mpg")
    c = av.open(str(clip))
    sequential = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    c.close()
    with VideoSource(clip, prefetch=False, cache_mb=1) as s:
        assert (s.frame_count, s.fps, s.info.width, s.info.height) == (75, 25.0, 360, 288)
        assert s.info.has_audio and s.info.codec == "mpeg1video"
        for i in random.Random(1).sample(range(75), 75):
            assert np.array_equal(s.frame(i), sequential[i]), i


@pytest.mark.parametrize("fraction", [0.001, 0.05, 0.5, 0.9, 0.99])
def test_truncated_grid_clip_is_a_clear_error(tmp_path, fraction):
    data = shared("video/grid-bbaf2n.mpg").read_bytes()
    cut = tmp_path / "cut.mpg"
    cut.write_bytes(data[: int(len(data) * fraction)])
    with pytest.raises(VideoError, match=r"cut.mpg: truncated: the MPEG program stream breaks"):
        VideoSource(cut)


@pytest.mark.parametrize("fraction", [0.3, 0.9, 0.999])
def test_truncated_mp4_is_a_clear_error(indexed, tmp_path, fraction):
    data = indexed.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: int(len(data) * fraction)])
    with pytest.raises(VideoError, match=r"cut.mp4: an MP4/MOV file without its index"):
        VideoSource(cut)


def test_not_a_video_empty_and_audio_only(tmp_path):
    (tmp_path / "a.mp4").write_text("certainly not a video")
    with pytest.raises(VideoError, match=r"a.mp4: not a readable video"):
        VideoSource(tmp_path / "a.mp4")
    (tmp_path / "e.mp4").write_bytes(b"")
    with pytest.raises(VideoError, match="e.mp4: empty file"):
        probe(tmp_path / "e.mp4")
    with pytest.raises(VideoError, match="no such file"):
        VideoSource(tmp_path / "missing.mp4")
    out = av.open(str(tmp_path / "sound.m4a"), "w")
    a = out.add_stream("aac", rate=48000)
    frame = av.AudioFrame.from_ndarray(np.zeros((1, 1024), np.float32), format="flt",
                                       layout="mono")
    frame.sample_rate = 48000
    for p in list(a.encode(frame)) + list(a.encode(None)):
        out.mux(p)
    out.close()
    with pytest.raises(VideoError, match="sound.m4a: no video stream"):
        VideoSource(tmp_path / "sound.m4a")
