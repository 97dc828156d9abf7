"""Proposals calibrated on an annotator's keys, their unsure spans, the
face track kept on disk (resumable), and accepting around unsure spans.
Synthetic measures here; the real model in test_assist_study.py."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exertion.annotation import Annotation
from exertion.assist.calibrate import (MIN_FRAMES, CalibrationError, calibrate, features,
                                       keyed_frames, propose_calibrated)
from exertion.assist.landmarks import POINTS, FaceTrack
from exertion.assist.measures import MEASURES, FaceMeasures
from exertion.channels import DEFAULT_CHANNELS
from exertion.errors import SessionError
from exertion.proposal import ProposedChannel
from exertion.track import Track

CH = ["mouth_stretch", "mouth_open", "eye_squint", "brows"]
FPS = 30.0


def _hidden(n, seed=0):
    """Four channels that wander independently (0-1) over n frames."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FPS
    out = {}
    for i, ch in enumerate(CH):
        phase = rng.uniform(0, 2 * np.pi, 3)
        v = sum(np.sin(2 * np.pi * t / p + ph) for p, ph in zip((23 + 7 * i, 9 + 3 * i, 41),
                                                                 phase))
        out[ch] = (v - v.min()) / (v.max() - v.min())
    return out


def _measures(hidden, seed=1, turned=None):
    """The 13 measures as fixed mixtures of the hidden channels (the brow
    measures run the other way: they fall as the brows channel rises)."""
    rng = np.random.default_rng(seed)
    n = len(hidden[CH[0]])
    y = np.column_stack([hidden[c] for c in CH])
    mix = rng.normal(0, 0.02, (len(MEASURES), 4))
    own = {"mouth_aperture": (1, 0.2), "mouth_width": (0, 0.1), "eye_aperture": (2, -0.05),
           "brow_height": (3, -0.06), "lip_gap_outer": (1, 0.15), "jaw_drop": (1, 0.1),
           "corner_height": (0, 0.05), "upper_lid": (2, -0.04), "lower_lid": (2, 0.03),
           "brow_inner": (3, -0.05), "brow_outer": (3, -0.04), "brow_gap": (3, -0.03)}
    for j, m in enumerate(MEASURES):
        if m in own:
            k, w = own[m]
            mix[j, k] = w
    x = 0.5 + y @ mix.T + rng.normal(0, 0.002, (n, len(MEASURES)))
    values = {m: x[:, j].copy() for j, m in enumerate(MEASURES)}
    turn = np.zeros(n) if turned is None else turned
    return FaceMeasures(values, turn, np.ones(n, bool), FPS)


def _annotation(name, hidden, until_s, scale=1.0, step=10):
    n = len(hidden[CH[0]])
    t = np.arange(0, n, step) / FPS
    t = t[t <= until_s]
    tracks = {c: Track(t, np.clip(scale * hidden[c][(t * FPS).round().astype(int)], 0, 1),
                       frame_rate=FPS) for c in CH}
    return Annotation(name, DEFAULT_CHANNELS, tracks | {
        c.id: Track(frame_rate=FPS) for c in DEFAULT_CHANNELS if c.id not in tracks}, FPS)


def _rmse(a, b):
    ok = np.isfinite(a)
    return float(np.sqrt(np.mean((a[ok] - b[ok]) ** 2)))


def test_calibrated_on_a_first_span_the_rest_follows_the_annotator():
    hidden = _hidden(3600)
    fm = _measures(hidden)
    feats = features(fm)
    cal = calibrate(feats, FPS, _annotation("alice", hidden, 40.0), CH)
    p, unsure = propose_calibrated(feats, fm, cal, CH)
    rest = np.arange(3600) / FPS > 40.0
    for ch in CH:
        assert _rmse(p.values[ch][rest], hidden[ch][rest]) < 0.05, ch
        assert np.nanmin(p.values[ch]) >= 0 and np.nanmax(p.values[ch]) <= 1
    # a measure that runs the other way gets a negative weight
    brows = dict(zip(feats.names, cal.fits["brows"].weights))
    assert brows["brow_height"] < 0
    assert cal.spans == [(0.0, 40.0)] and cal.keys["brows"] == 121
    d = cal.to_dict(feats.names)
    assert d["annotator"] == "alice" and set(d["channels"]) == set(CH)
    assert all(0 < d["channels"][c]["rmse_cv"] < 0.1 for c in CH)


def test_two_annotators_proposals_follow_their_own_scales():
    hidden = _hidden(3600)
    fm = _measures(hidden)
    feats = features(fm)
    full = propose_calibrated(feats, fm, calibrate(feats, FPS, _annotation("a", hidden, 60), CH),
                              CH)[0]
    half = propose_calibrated(feats, fm, calibrate(feats, FPS,
                                                   _annotation("b", hidden, 60, scale=0.5), CH),
                              CH)[0]
    for ch in CH:
        ratio = np.nanmean(half.values[ch]) / np.nanmean(full.values[ch])
        assert 0.4 < ratio < 0.6, (ch, ratio)
        assert np.corrcoef(half.values[ch], full.values[ch])[0, 1] > 0.98


def test_a_handful_of_poses_calibrates_too():
    hidden = _hidden(3600)
    fm = _measures(hidden)
    feats = features(fm)
    ann = _annotation("poses", hidden, 120.0, step=200)     # 18 isolated keys per channel
    assert len(ann.track("brows")) == 18
    cal = calibrate(feats, FPS, ann, CH)
    assert cal.fits["brows"].frames == 18 and len(cal.spans) == 18
    p, _ = propose_calibrated(feats, fm, cal, CH)
    for ch in CH:
        assert _rmse(p.values[ch], hidden[ch]) < 0.08, ch


def test_keys_in_lockstep_or_over_a_narrow_range_are_said():
    hidden = _hidden(3600)
    lock = {c: v.copy() for c, v in hidden.items()}
    lock["brows"] = 0.1 + 0.8 * lock["mouth_stretch"]           # brows move with stretch
    lock["mouth_open"] = 0.05 + 0.1 * lock["mouth_open"]        # and mouth open hardly moves
    feats = features(_measures(lock))
    notes = calibrate(feats, FPS, _annotation("a", lock, 60.0), CH).notes
    assert any("mouth_stretch and brows are keyed in lockstep" in n for n in notes), notes
    assert any(n.startswith("mouth_open is keyed only from 0.0") for n in notes), notes
    assert len(notes) == 2
    assert calibrate(feats, FPS, _annotation("b", hidden, 60.0), CH).notes == []


def test_too_few_keys_is_one_line_naming_the_annotator():
    hidden = _hidden(900)
    feats = features(_measures(hidden))
    ann = _annotation("carl", hidden, 0.1, step=1)          # 4 frames
    with pytest.raises(CalibrationError) as e:
        calibrate(feats, FPS, ann, CH)
    assert "'carl'" in str(e.value) and str(MIN_FRAMES) in str(e.value)
    assert "\n" not in str(e.value)


def test_keyed_frames_are_dense_spans_and_isolated_poses():
    t = np.arange(300) / FPS
    m = keyed_frames(t, np.array([0.0, 1.0, 2.0, 6.0]), FPS, 300)
    assert m[:61].all() and not m[61:180].any() and m[180] and not m[181:].any()


def test_unsure_where_the_head_turns_or_the_face_goes_beyond_calibration():
    hidden = _hidden(3600)
    for c in CH:
        hidden[c][2400:2700] = 1.0            # beyond anything in the first minute
        hidden[c][:1800] *= 0.5
    turn = np.zeros(3600)
    turn[600:660] = 30.0
    fm = _measures(hidden, turned=turn)
    feats = features(fm)
    cal = calibrate(feats, FPS, _annotation("a", hidden, 60.0), CH)
    _, unsure = propose_calibrated(feats, fm, cal, CH)
    for ch in CH:
        assert unsure[ch][600:660].all(), ch              # turned
        assert unsure[ch][2450:2650].mean() > 0.9, ch     # beyond what it saw
        assert unsure[ch][:600].mean() < 0.05, ch


def _pc(unsure):
    ch = DEFAULT_CHANNELS[0]
    t = np.arange(0, 10.01, 0.5)
    return ProposedChannel(ch, t, np.full(len(t), 0.8), unsure=unsure)


def test_accepting_keeps_the_keys_and_curve_over_an_unsure_span():
    pc = _pc([(3.0 - 1 / 60, 5.0 + 1 / 60)])
    track = Track([0.0, 4.0, 10.0], [0.1, 0.3, 0.1], frame_rate=FPS)
    t, v = pc.accepted(0.0, 10.0, track, FPS)
    inside = (t >= 3.0 - 1e-6) & (t <= 5.0 + 1e-6)
    assert np.allclose(t[inside], [3.0, 4.0, 5.0])
    assert np.allclose(v[inside], [track.value_at(3.0), 0.3, track.value_at(5.0)])
    assert np.allclose(v[~inside], 0.8) and np.all(np.diff(t) > 0)
    t2, v2 = pc.accepted(0.0, 10.0, track, FPS, unsure=True)      # with Shift: all of it
    assert np.allclose(t2, pc.times) and np.allclose(v2, 0.8)
    assert pc.unsure_within(0, 10) == pytest.approx(2.0 + 1 / 30)


def test_accepting_with_no_keys_yet_leaves_the_unsure_span_empty():
    pc = _pc([(2.9, 5.1)])
    t, _ = pc.accepted(0.0, 10.0, Track(frame_rate=FPS), FPS)
    assert not np.any((t > 2.9) & (t < 5.1)) and len(t) == len(pc.times) - 5


def test_a_layer_keeps_its_unsure_spans(tmp_path):
    from exertion.io.proposal_file import read_layer, write_layer
    from exertion.proposal import ProposalLayer

    pc = _pc([(1.0, 2.0), (4.5, 4.6)])
    path = tmp_path / "assist.json"
    write_layer(path, ProposalLayer("assist", {pc.channel.id: pc}, FPS))
    assert read_layer(path).channels[pc.channel.id].unsure == [(1.0, 2.0), (4.5, 4.6)]


def test_split_unsure_draws_each_part_once():
    pytest.importorskip("PySide6")
    from exertion.annotator.timeline import split_unsure

    t = np.arange(0, 10.01, 1.0)
    (ts, vs), (tw, vw) = split_unsure(t, t / 10, [(2.5, 6.5)])
    assert np.all(np.isnan(vs[(ts > 2.5) & (ts < 6.5)]))
    assert np.all(np.isfinite(vw[(tw >= 2.5) & (tw <= 6.5)]))
    assert np.all(np.isnan(vw[(tw < 2.5) | (tw > 6.5)]))
    assert np.allclose(vw[np.isfinite(vw)], tw[np.isfinite(vw)] / 10)   # on the curve


# -- the face track on disk ------------------------------------------------------------

def _key(frames=100):
    return {"video": "video.mp4", "bytes": 1234, "frames": frames, "fps": FPS,
            "points": list(POINTS)}


def _points(n, seed=0):
    p = np.random.default_rng(seed).normal(0, 1, (n, len(POINTS), 3)).astype(np.float32)
    p[10:20] = np.nan
    return p


def test_a_track_round_trips_and_another_videos_is_not_used(tmp_path):
    from exertion.assist import store

    pts = _points(100)
    store.write_track(tmp_path, _key(), FaceTrack(pts, FPS, 640, 480))
    back = store.read_track(tmp_path, _key())
    assert np.array_equal(back.points, pts, equal_nan=True) and back.width == 640
    assert store.read_track(tmp_path, {**_key(), "bytes": 999}) is None    # replaced video
    assert store.has_track(tmp_path, _key()) and not store.has_track(tmp_path,
                                                                      {**_key(), "bytes": 999})
    assert store.read_track(tmp_path / "nowhere", _key()) is None


def test_chunks_resume_where_a_pass_stopped(tmp_path, monkeypatch):
    from exertion.assist import store

    monkeypatch.setattr(store, "CHUNK_FRAMES", 30)
    part = store.Partial(tmp_path, _key(100))
    assert part.missing() == [(0, 30), (30, 60), (60, 90), (90, 100)]
    pts = _points(100)
    part.save(0, pts[:30])
    part.save(60, pts[60:90])
    assert part.missing() == [(30, 60), (90, 100)] and part.merged() is None
    (part.dir / "000000060.npz").write_bytes(b"garbage")          # a damaged chunk: again
    assert part.missing() == [(30, 60), (60, 90), (90, 100)]
    stale = store.Partial(tmp_path, {**_key(100), "bytes": 1})    # another video's chunks
    assert stale.missing() == stale.all
    for a, b in part.missing():
        part.save(a, pts[a:b])
    assert np.array_equal(part.merged(), pts, equal_nan=True)


def test_a_damaged_track_is_one_line(tmp_path):
    from exertion.assist import store

    path = store.track_file(tmp_path)
    path.parent.mkdir()
    path.write_bytes(b"PK\x03\x04 not really")
    for read in (store.read_track, store.has_track):
        with pytest.raises(SessionError) as e:
            read(tmp_path, _key())
        assert "assist/landmarks.npz" in str(e.value) and "\n" not in str(e.value)


def _npz(arrays):
    import io

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


@settings(max_examples=150, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.one_of(
    st.binary(max_size=300),
    st.builds(lambda h, shape: _npz({"header": np.array(h), "points": np.zeros(shape,
                                                                                 np.float32)}),
              st.text(max_size=60) | st.just('{"format":"exertion-face-track","frames":3}'),
              st.tuples(st.integers(0, 4), st.integers(0, 40), st.integers(0, 4))),
    st.builds(lambda name: _npz({name: np.arange(3)}), st.text(min_size=1, max_size=8)),
    st.builds(lambda: _npz({"header": np.array([object()], dtype=object),
                            "points": np.zeros(1)}))))
def test_fuzz_track_reader_raises_only_its_own_errors(tmp_path, data):
    from exertion.assist import store

    path = store.track_file(tmp_path)
    path.parent.mkdir(exist_ok=True)
    path.write_bytes(data)
    for read in (store.read_track, store.has_track):
        try:
            read(tmp_path, _key(3))
        except SessionError as e:
            assert "\n" not in str(e)
