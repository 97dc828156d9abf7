"""Assisted keying: measures, proposals, the layer file, the command and the
annotator's accept, with the real face-landmark model where it is needed."""

import json
import shutil

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import SAMPLES, shared
from exertion.assist.landmarks import INDEX, POINTS, FaceTrack
from exertion.assist.measures import measure
from exertion.assist.propose import Settings, propose, reject_blinks, thin_keys, to_layer
from exertion.channels import DEFAULT_CHANNELS
from exertion.errors import InputError, SessionError
from exertion.io.proposal_file import parse_layer, read_layer, write_layer
from exertion.proposal import is_proposal_file

CHANNELS = {c.id: c for c in DEFAULT_CHANNELS}


def _rotation(yaw, pitch, roll):
    cy, sy, cp, sp, cr, sr = (np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch),
                              np.cos(roll), np.sin(roll))
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    return rz @ rx @ ry


def _face(n, rng, opening):
    """A face of random points whose inner lips part by ``opening`` (in units
    of the inter-ocular distance), seen under a different pose each frame."""
    base = rng.normal(0, 1, (len(POINTS), 3))
    base[INDEX[33]] = (-1, 0, 0)
    base[INDEX[263]] = (1, 0, 0)             # inter-ocular distance 2
    pts = np.empty((n, len(POINTS), 3))
    for i in range(n):
        f = base.copy()
        f[INDEX[13]] = (0, 1.5, 0.2)
        f[INDEX[14]] = (0, 1.5 + 2 * opening[i], 0.2)
        r = _rotation(*rng.uniform(-0.5, 0.5, 3))
        pts[i] = rng.uniform(50, 200) * f @ r.T + rng.uniform(0, 500, 3)
    return pts


def test_mouth_aperture_is_the_same_under_any_head_pose_and_distance():
    rng = np.random.default_rng(3)
    opening = np.linspace(0, 0.3, 40)
    fm = measure(FaceTrack(_face(40, rng, opening).astype(np.float32), 30.0, 640, 480),
                 max_turn_deg=180)
    assert fm.found.all()
    assert np.allclose(fm.values["mouth_aperture"], opening, atol=2e-3)
    assert np.nanmax(fm.turn_deg) > 10          # the poses did differ


def test_frames_without_a_face_stay_gaps_and_far_turns_are_dropped():
    rng = np.random.default_rng(4)
    pts = _face(30, rng, np.full(30, 0.1))
    pts[10:15] = np.nan
    fm = measure(FaceTrack(pts.astype(np.float32), 30.0, 640, 480), max_turn_deg=200)
    assert np.isnan(fm.values["mouth_aperture"][10:15]).all()
    assert np.isfinite(fm.values["mouth_aperture"][:10]).all()
    strict = measure(FaceTrack(pts.astype(np.float32), 30.0, 640, 480), max_turn_deg=1)
    assert np.isnan(strict.values["mouth_aperture"]).sum() > 5


def test_blinks_are_bridged_and_marked_but_a_slow_squint_is_kept():
    fps = 30.0
    eye = np.full(300, 0.12)
    eye[150:] = np.linspace(0.12, 0.07, 150)          # a squint building over 5 s
    eye[60:64] = [0.05, 0.01, 0.01, 0.05]             # a blink
    out, blink = reject_blinks(eye, fps, 0.6, 0.5)
    assert blink[60:64].all() and blink.sum() <= 8
    assert np.allclose(out[58:66], 0.12, atol=1e-9)
    assert np.allclose(out[150:], eye[150:])


def _measures(n=600, fps=30.0, rest_s=5.0, seed=0):
    from exertion.assist.measures import FaceMeasures

    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    effort = np.clip((t - rest_s) / (t[-1] - rest_s), 0, 1)
    vals = {"mouth_aperture": 0.04 + 0.2 * effort + rng.normal(0, 0.003, n),
            "mouth_width": 0.5 + 0.1 * effort + rng.normal(0, 0.002, n),
            "eye_aperture": 0.12 - 0.04 * effort + rng.normal(0, 0.001, n),
            "brow_height": 0.37 - 0.05 * effort + rng.normal(0, 0.001, n)}
    found = np.ones(n, bool)
    found[300:330] = False
    for v in vals.values():
        v[~found] = np.nan
    return FaceMeasures(vals, np.zeros(n), found, fps), effort


class _Exercise:
    def __init__(self, a, b, kind="cardio"):
        self.start_s, self.end_s, self.kind = a, b, kind


def test_proposals_rise_with_the_measures_from_the_rest_neutral_and_keep_gaps():
    fm, effort = _measures()
    p = propose(fm, list(CHANNELS), [_Exercise(5, 100)])
    for ch, v in p.values.items():
        assert np.isnan(v[300:330]).all(), ch
        ok = np.isfinite(v)
        assert np.corrcoef(v[ok], effort[ok])[0, 1] > 0.95, ch
        assert np.nanmedian(v[:150]) < 0.05 and np.nanmax(v) <= 1.0
        assert p.scaling[ch]["neutral_from"].startswith("rest segments")
    layer = to_layer(p, "assist", CHANNELS, 30.0, Settings(), {"model": "test"})
    assert layer.gaps == [(pytest.approx(10.0), pytest.approx(329 / 30))]
    for pc in layer.channels.values():
        assert not ((pc.times > 10.0) & (pc.times < 329 / 30)).any()   # no key in the gap
        assert len(pc.times) < 300                                     # thinned


def test_without_rest_the_neutral_is_a_low_percentile_and_said():
    fm, _ = _measures(rest_s=0.0)
    p = propose(fm, ["mouth_open"], [_Exercise(0, 100)])
    assert "percentile" in p.scaling["mouth_open"]["neutral_from"]


def test_thinned_keys_stay_within_the_tolerance_of_each_run():
    t = np.arange(200) / 30
    v = np.where(np.arange(200) < 100, np.sin(t) * 0.5 + 0.5, np.nan)
    kt, kv = thin_keys(t, v, 0.01)
    ok = np.isfinite(v)
    assert np.abs(np.interp(t[ok], kt, kv) - v[ok]).max() <= 0.01 + 1e-9
    assert len(kt) < 40


# -- the layer file --------------------------------------------------------------

def _layer():
    fm, _ = _measures()
    p = propose(fm, list(CHANNELS), [_Exercise(5, 100)])
    return to_layer(p, "assist", CHANNELS, 30.0, Settings(), {"model": "test"})


def test_a_layer_round_trips_and_is_told_from_an_annotators_file(tmp_path):
    from exertion.io.annotation_file import write_annotation
    from exertion.annotation import Annotation

    layer = _layer()
    path = tmp_path / "assist.json"
    write_layer(path, layer)
    assert is_proposal_file(path)
    back = read_layer(path, DEFAULT_CHANNELS)
    for cid, pc in layer.channels.items():
        assert np.allclose(back.channels[cid].times, pc.times, atol=1e-6)
        assert np.allclose(back.channels[cid].values, pc.values, atol=1e-5)
    assert np.allclose(back.gaps, layer.gaps, atol=1e-6)
    json.loads(path.read_text())          # strict JSON
    keys = tmp_path / "alice.json"
    write_annotation(keys, Annotation("alice"))
    assert not is_proposal_file(keys)
    layer.name = "alice"
    with pytest.raises(InputError, match="annotator's keys"):
        write_layer(keys, layer)


def test_layers_are_nobodys_keys_in_a_session(tmp_path):
    from exertion.io.session_file import load_session
    from exertion.io.store import AnnotationStore

    d = tmp_path / "s"
    shutil.copytree(SAMPLES / "cardio", d)
    s = load_session(d)
    before = s.annotators()
    write_layer(s.annotation_path("assist"), _layer())
    assert s.annotators() == before and s.proposal_layers() == ["assist"]
    with pytest.raises(InputError, match="proposal layer"):
        AnnotationStore.open(s, "assist")


@settings(max_examples=300, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.recursive(st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=8),
                    lambda c: st.lists(c, max_size=4) | st.dictionaries(
                        st.sampled_from(["schema", "schema_version", "layer", "frame_rate",
                                         "channels", "gaps", "id", "times", "values", "lo",
                                         "hi", "provenance", "unsure"]), c, max_size=6),
                    max_leaves=30))
def test_fuzz_layer_parse_raises_only_its_own_errors(data):
    if isinstance(data, dict):
        data = {"schema": "exertion-proposals", "schema_version": 1, **data}
    try:
        parse_layer(data, "annotations/x.json", DEFAULT_CHANNELS)
    except SessionError:
        pass


# -- the real model ----------------------------------------------------------------

mp = pytest.importorskip("mediapipe", reason="the [assist] extra is not installed")


def test_the_model_sees_a_rendered_mouth_open_and_stretch():
    from exertion.assist.landmarks import FaceMesh
    from exertion.viewer.procedural import Identity, build_head
    from exertion.viewer.render import HeadRenderer

    head = build_head(Identity(), name="t")
    poses = [{}, {"mouth_open": 1.0}, {"mouth_stretch": 1.0}, {}]
    with HeadRenderer(head, 480, 360, samples=4, yfov=0.5) as r:
        imgs = [np.ascontiguousarray(r.render_with_depth(targets=head.target_weights(p))[0])
                for p in poses]
    with FaceMesh() as mesh:
        pts = np.array([mesh.points(i) for i in imgs])
    fm = measure(FaceTrack(pts, 30.0, 480, 360))
    ap, w = fm.values["mouth_aperture"], fm.values["mouth_width"]
    assert ap[1] > ap[0] + 0.1 and ap[1] > ap[3] + 0.1
    assert w[2] > w[0] + 0.03


def test_mouth_aperture_follows_speech_on_a_real_talking_face():
    """GRID corpus clip: the mouth opens as the speaker talks."""
    from exertion.assist.landmarks import track_video
    from exertion.io.audio import read_audio
    from exertion.io.video import VideoSource

    clip = shared("video/grid-bbaf2n.mpg")
    with VideoSource(clip, prefetch=False) as v:
        track = track_video(v)
        fps, n = v.fps, v.frame_count
    assert track.found.mean() > 0.95
    ap = measure(track).values["mouth_aperture"]
    a = read_audio(clip)
    hop = a.rate / fps
    start = int(round(-a.start_s * a.rate))      # the sound's 0 on the video clock
    x = a.samples
    env = np.array([np.sqrt(np.mean(x[max(0, start + int(i * hop)):
                                      max(1, start + int((i + 1) * hop))] ** 2) + 1e-12)
                    for i in range(n)])
    db = 20 * np.log10(env)
    ok = np.isfinite(ap)
    r = np.corrcoef(ap[ok], db[ok])[0, 1]
    assert r > 0.25, r                                  # 0.36 measured (bench/assist.py)
    loud, quiet = db >= np.median(db), db <= np.percentile(db, 20)
    assert np.nanmean(ap[loud]) > 2 * np.nanmean(ap[quiet])


def _short_session(tmp_path, seconds=8.0):
    """The cardio sample cut to its first seconds (rest, then walking)."""
    from exertion.samples.testvideo import copy_clip

    d = tmp_path / "short"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations",
                                                                         "video.mp4"))
    copy_clip(SAMPLES / "cardio" / "video.mp4", d / "video.mp4", seconds)
    return d


@pytest.fixture(scope="module")
def assisted(tmp_path_factory):
    """A short session after ``exertion assist -o``."""
    from exertion.cli import main

    d = _short_session(tmp_path_factory.mktemp("assist"))
    main(["assist", str(d), "-o", str(d.parent / "frames.csv")])
    return d


def test_assist_writes_a_layer_with_provenance_and_per_frame_proposals(assisted):
    s_layer = json.loads((assisted / "annotations" / "assist.json").read_text())
    assert s_layer["schema"] == "exertion-proposals"
    prov = s_layer["provenance"]
    assert prov["model_package"].startswith("mediapipe ") and prov["frames"] == 240
    assert prov["frames_with_face"] == 240 and "settings" in prov
    assert {c["id"] for c in s_layer["channels"]} == set(CHANNELS)
    assert prov["scaling"]["mouth_open"]["neutral_from"].startswith("rest segments")
    rows = (assisted.parent / "frames.csv").read_text().splitlines()
    assert rows[0].split(",")[:6] == ["time_s", "frame", *CHANNELS]
    assert len(rows) == 241


def test_assist_never_replaces_an_annotators_file(assisted, capsys):
    from exertion.cli import main

    shutil.copy(SAMPLES / "cardio" / "annotations" / "keyer.json",
                assisted / "annotations" / "keyer.json")
    with pytest.raises(SystemExit) as e:
        main(["assist", str(assisted), "--layer", "keyer"])
    assert e.value.code == 2
    assert "annotator's keys" in capsys.readouterr().err
    assert not is_proposal_file(assisted / "annotations" / "keyer.json")


def test_without_the_model_assist_says_how_to_install_it(tmp_path, monkeypatch, capsys):
    import sys

    from exertion.cli import main

    monkeypatch.setitem(sys.modules, "mediapipe.python.solutions", None)
    monkeypatch.setitem(sys.modules, "mediapipe.python.solutions.face_mesh", None)
    d = tmp_path / "s"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations"))
    with pytest.raises(SystemExit) as e:
        main(["assist", str(d)])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1
    assert "pip install 'exertion[assist]'" in err and "--no-deps mediapipe==0.10.21" in err


# -- in the annotator ----------------------------------------------------------------

def test_accepting_proposals_is_one_undo_step_and_follows_the_dragged_range(qtbot, assisted):
    pytest.importorskip("PySide6")
    from exertion.annotator.app import build_window

    w, msgs = build_window(assisted, "bea", avatar_size=128)
    qtbot.addWidget(w)
    try:
        assert any("proposals 'assist'" in m for m in msgs)
        tracks = w.store.annotation.tracks
        assert all(len(tr) == 0 for tr in tracks.values())       # nothing until accepted
        pc = w.proposals.channels["mouth_open"]
        w.keying.select("mouth_open")
        w.transport.set_loop(2.0, 6.0)
        w.act("accept_proposal")
        tr = tracks["mouth_open"]
        inside = pc.times[(pc.times >= 2.0) & (pc.times <= 6.0)]
        assert np.allclose(tr.times, inside) and len(tr) > 3
        assert np.allclose(tr.values, pc.scaled(pc.values[np.isin(pc.times, inside)]))
        assert all(len(tracks[c]) == 0 for c in tracks if c != "mouth_open")
        w.act("undo")
        assert len(tracks["mouth_open"]) == 0                      # one step
        w._rescale_proposal("mouth_open", 0.0, 0.5)                # as a drag ends
        layer_file = assisted / "annotations" / "assist.json"
        assert read_layer(layer_file).channels["mouth_open"].hi == 1.0   # not at once
        assert w.history.undo_label() == "rescale Mouth open proposals"
        w.act("undo")                                              # one undo step
        assert w.proposals.channels["mouth_open"].hi == 1.0
        w.act("redo")
        assert w.proposals.channels["mouth_open"].hi == 0.5
        w.act("save")                                              # with the keys
        assert read_layer(layer_file).channels["mouth_open"].hi == 0.5
        w.transport.set_loop(None)
        w.act("accept_proposals_all")
        assert tracks["mouth_open"].values.max() <= 0.5 + 1e-9
        assert all(len(tracks[c]) > 0 for c in tracks)
        w.act("undo")
        assert all(len(tracks[c]) == 0 for c in tracks)
    finally:
        w.shutdown()


def test_blind_mode_shows_no_proposals(qtbot, assisted):
    from exertion.annotator.app import build_window
    from exertion.io.poses import save_pose_set
    from exertion.io.session_file import load_session

    save_pose_set(load_session(assisted), "p", [(1.0, "rest", 0.0), (6.0, "walk", 0.0)], "test")
    w, _ = build_window(assisted, "cy", poses_name="p", avatar_size=128)
    qtbot.addWidget(w)
    try:
        assert w.proposals is None and not w.timeline.has_proposals
    finally:
        w.shutdown()


def test_the_rescale_drag_keeps_the_grabbed_point_under_the_hand():
    pytest.importorskip("PySide6")
    from exertion.annotator.timeline import rescale

    lo, hi = rescale(0.0, 1.0, 0.5, 0.25, False)
    assert (lo, hi) == (0.0, pytest.approx(0.5))
    lo, hi = rescale(0.0, 0.5, 0.4, 0.6, True)
    assert (lo, hi) == (pytest.approx(0.2), pytest.approx(0.7))
    assert rescale(0.2, 0.8, 0.2, 0.1, False) == (pytest.approx(0.1), 0.8)


def test_dragging_a_proposal_curve_with_the_mouse_rescales_it(qtbot, assisted):
    from PySide6.QtCore import QEvent, QPointF, Qt
    from PySide6.QtGui import QMouseEvent
    from PySide6.QtWidgets import QApplication

    from exertion.annotator.app import build_window

    w, _ = build_window(assisted, "dee", avatar_size=128)
    qtbot.addWidget(w)
    w.resize(1280, 900)
    w.show()
    try:
        tl = w.timeline
        for cid, item in tl.proposal_curves.items():     # only mouth_open to grab
            item.setVisible(cid == "mouth_open")
        pc = w.proposals.channels["mouth_open"]
        i = int(np.argmax(pc.values))
        t, v = float(pc.times[i]), float(pc.scaled()[i])
        vb = tl.getPlotItem().getViewBox()
        w.seek(max(0.0, t - 1.5))        # the view follows the playhead: near, not on, the point
        tl.getPlotItem().setXRange(max(0.0, t - 2), t + 2, padding=0)
        qtbot.wait(200)
        start = tl.mapFromScene(vb.mapViewToScene(pg_point(t, v)))
        end = tl.mapFromScene(vb.mapViewToScene(pg_point(t, v / 2)))
        vp = tl.viewport()
        left, none = Qt.MouseButton.LeftButton, Qt.MouseButton.NoButton

        def send(kind, pos, button, buttons):
            p = QPointF(pos)
            ev = QMouseEvent(kind, p, vp.mapToGlobal(p), button, buttons,
                             Qt.KeyboardModifier.NoModifier)
            QApplication.sendEvent(vp, ev)

        send(QEvent.Type.MouseButtonPress, start, left, left)
        for k in range(1, 11):           # a held button moving: pyqtgraph's drag
            send(QEvent.Type.MouseMove, start + (end - start) * (k / 10), none, left)
            qtbot.wait(15)
        send(QEvent.Type.MouseButtonRelease, end, left, none)
        qtbot.waitUntil(lambda: w.proposals.channels["mouth_open"].hi < 0.7, timeout=3000)
        w.act("save")
        assert read_layer(assisted / "annotations" / "assist.json").channels[
            "mouth_open"].hi == pytest.approx(w.proposals.channels["mouth_open"].hi)
    finally:
        w.shutdown()


def pg_point(x, y):
    from PySide6.QtCore import QPointF

    return QPointF(x, y)


def test_a_video_without_any_face_is_one_line_and_no_layer(tmp_path, capsys):
    from exertion.cli import main
    from exertion.samples.testvideo import write_index_video

    d = tmp_path / "noface"
    shutil.copytree(SAMPLES / "cardio", d, ignore=shutil.ignore_patterns("annotations",
                                                                         "video.mp4"))
    write_index_video(d / "video.mp4", 60)
    with pytest.raises(SystemExit) as e:
        main(["assist", str(d)])
    err = capsys.readouterr().err
    assert e.value.code == 1 and "no face found in any of its 60 frames" in err
    assert err.count("\n") == 1
    assert not (d / "annotations" / "assist.json").exists()
