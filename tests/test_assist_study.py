"""Assisted keying with the real face-landmark model: calibrated on an
annotator's keys, the face track kept and resumed, a study proposed here
and on a Dask LocalCluster, and the annotator's accept and refit."""

import json
import shutil

import numpy as np
import pytest

from conftest import SAMPLES

pytest.importorskip("mediapipe", reason="the [assist] extra is not installed")

SECONDS = 20.0


def _clip(folder, seconds=SECONDS):
    """The cardio sample cut to its first seconds, with the keyer's keys."""
    from exertion.samples.testvideo import copy_clip

    shutil.copytree(SAMPLES / "cardio", folder, ignore=shutil.ignore_patterns("video.mp4",
                                                                              "poses"))
    copy_clip(SAMPLES / "cardio" / "video.mp4", folder / "video.mp4", seconds)
    return folder


def _main(*args):
    from exertion.cli import main

    main([str(a) for a in args])


def _points(folder):
    with np.load(folder / "assist" / "landmarks.npz", allow_pickle=False) as z:
        return z["points"].copy()


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    d = _clip(tmp_path_factory.mktemp("cal") / "s")
    _main("assist", d, "--calibrate", "keyer", "--calibrate-span", 0, 10,
          "-o", d.parent / "frames.csv")
    return d


def test_calibrated_proposals_follow_the_annotators_keys(calibrated, capsys):
    layer = json.loads((calibrated / "annotations" / "assist-keyer.json").read_text())
    cal = layer["provenance"]["calibration"]
    assert cal["annotator"] == "keyer" and cal["keyed_spans_s"][0][0] == 0.0
    assert cal["keyed_spans_s"][-1][1] <= 10.0
    assert set(cal["channels"]) == {"mouth_stretch", "mouth_open", "eye_squint", "brows"}
    assert len(cal["channels"]["brows"]["weights"]) == 13
    rows = (calibrated.parent / "frames.csv").read_text().splitlines()
    assert len(rows) == 601
    truth = json.loads((SAMPLES / "cardio" / "truth.json").read_text())["curves"]
    vals = np.genfromtxt(rows[1:], delimiter=",")[:, 2:6]
    cols = rows[0].split(",")[2:6]
    later = slice(301, 600)                                  # after the keyed span
    for j, ch in enumerate(cols):
        v = vals[later, j]
        assert np.all((v >= 0) & (v <= 1))
        err = np.sqrt(np.mean((v - np.asarray(truth[ch])[later]) ** 2))
        assert err < 0.12, (ch, err)


def test_a_refit_reuses_the_face_track(calibrated, monkeypatch, capsys):
    from exertion.assist import landmarks

    def no_tracking(*a, **k):
        raise AssertionError("tracked again")

    monkeypatch.setattr(landmarks, "track_frames", no_tracking)
    before = (calibrated / "assist" / "landmarks.npz").stat().st_mtime_ns
    _main("assist", calibrated, "--calibrate", "keyer")          # all its keys now
    out = capsys.readouterr().out
    assert "calibrated on keyer's keys" in out and "held-out RMSE" in out
    assert (calibrated / "assist" / "landmarks.npz").stat().st_mtime_ns == before
    spans = json.loads((calibrated / "annotations" / "assist-keyer.json").read_text())[
        "provenance"]["calibration"]["keyed_spans_s"]
    assert spans[-1][1] > 19.0


def test_calibrating_on_nobody_is_one_line(calibrated, capsys):
    with pytest.raises(SystemExit) as e:
        _main("assist", calibrated, "--calibrate", "nobody")
    err = capsys.readouterr().err
    assert e.value.code == 2 and "no keys of annotator 'nobody'" in err and "keyer" in err
    assert err.count("\n") == 1


def test_an_interrupted_pass_resumes_where_it_stopped(tmp_path, monkeypatch, capsys):
    from exertion.assist import landmarks, store
    from exertion.errors import ExertionError

    monkeypatch.setattr(store, "CHUNK_FRAMES", 100)
    whole, cut = _clip(tmp_path / "whole", 10.0), _clip(tmp_path / "cut", 10.0)
    _main("assist", whole)
    real, calls = landmarks.track_frames, []

    def stops_at_the_third(video, start, stop, *a, **k):
        if start == 200 and not calls[2:]:
            calls.append("stopped")
            raise ExertionError("the machine went down")
        calls.append(start)
        return real(video, start, stop, *a, **k)

    monkeypatch.setattr(landmarks, "track_frames", stops_at_the_third)
    with pytest.raises(SystemExit):
        _main("assist", cut)
    assert calls == [0, 100, "stopped"]
    assert sorted(p.name for p in (cut / "assist" / "landmarks.partial").iterdir()) == [
        "000000000.npz", "000000100.npz"]
    assert not (cut / "annotations" / "assist.json").exists()
    _main("assist", cut)                                          # again: the rest only
    assert calls == [0, 100, "stopped", 200]
    assert not (cut / "assist" / "landmarks.partial").exists()
    assert np.array_equal(_points(cut), _points(whole), equal_nan=True)


def _study(folder, names):
    folder.mkdir()
    lines = ['title = "assist test"']
    for n in names:
        _clip(folder / n, 10.0)
        lines += ["[[sessions]]", f'folder = "{n}"']
    (folder / "study.toml").write_text("\n".join(lines) + "\n")
    return folder


def test_a_study_on_a_dask_cluster_gives_the_frames_a_pass_here_gives(tmp_path, monkeypatch,
                                                                      capsys):
    distributed = pytest.importorskip("distributed")
    from exertion.assist import store

    monkeypatch.setattr(store, "CHUNK_FRAMES", 100)               # 3 chunks a session
    here = _study(tmp_path / "here", ["p1", "p2"])
    there = _study(tmp_path / "there", ["p1", "p2"])
    _main("assist", "--study", here)
    out = capsys.readouterr().out
    assert out.count("proposal layer 'assist'") == 2
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        _main("assist", "--study", there, "--scheduler", cluster.scheduler_address)
    for n in ("p1", "p2"):
        assert np.array_equal(_points(there / n), _points(here / n), equal_nan=True), n
        a = json.loads((here / n / "annotations" / "assist.json").read_text())
        b = json.loads((there / n / "annotations" / "assist.json").read_text())
        assert a["channels"] == b["channels"]
    capsys.readouterr()
    _main("assist", "--study", there)                             # done: nothing again
    assert "every session has its layer 'assist' already" in capsys.readouterr().out


def test_assist_needs_a_session_or_a_study(capsys):
    with pytest.raises(SystemExit) as e:
        _main("assist")
    assert e.value.code == 2 and "SESSION folder or --study" in capsys.readouterr().err


# -- in the annotator ----------------------------------------------------------------

def test_t_leaves_unsure_spans_shift_t_takes_them_and_ctrl_r_refits(qtbot, calibrated):
    pytest.importorskip("PySide6")
    from exertion.annotator.app import build_window
    from exertion.io.proposal_file import read_layer, write_layer

    path = calibrated / "annotations" / "assist-keyer.json"
    layer = read_layer(path)
    pc = layer.channels["brows"]
    pc.unsure = [(4.0 - 1 / 60, 6.0 + 1 / 60)]
    write_layer(path, layer)
    w, msgs = build_window(calibrated, "bea", avatar_size=128)     # another annotator
    qtbot.addWidget(w)
    try:
        assert w.proposals is None or w.proposals.name != "assist-keyer"
    finally:
        w.shutdown()
    w, msgs = build_window(calibrated, "keyer", avatar_size=128)
    qtbot.addWidget(w)
    try:
        assert w.proposals.name == "assist-keyer"                 # their own
        tr = w.store.annotation.tracks["brows"]
        kept = tr.times[(tr.times >= 4.0) & (tr.times <= 6.0)].copy()
        w.keying.select("brows")
        w.transport.set_loop(None)
        w.act("accept_proposal")
        assert " s unsure (Shift: that too)" in w.statusBar().currentMessage()
        inside = tr.times[(tr.times > 4.0) & (tr.times < 6.0)]
        assert set(np.round(kept[(kept > 4.0) & (kept < 6.0)], 6)) <= set(np.round(inside, 6))
        end = w.transport.duration
        outside = (tr.times < 3.9) | ((tr.times > 6.1) & (tr.times <= end))
        assert np.allclose(tr.times[outside], pc.times[(pc.times < 3.9) | (pc.times > 6.1)])
        w.act("undo")
        w.act("accept_proposal_unsure")
        video = tr.times <= end
        assert np.allclose(tr.times[video], pc.times)             # all of it, with Shift
        w.act("undo")
        # the weak curve is drawn where the channel is unsure, the sure one elsewhere
        x, y = w.timeline.unsure_curves["brows"].getData()
        assert np.all(np.isfinite(y[(x >= 4.0) & (x <= 6.0)]))
        before = path.stat().st_mtime_ns
        w.act("refit_proposals")
        qtbot.waitUntil(lambda: path.stat().st_mtime_ns != before
                        and "refitted" in w.statusBar().currentMessage(), timeout=60000)
        assert w.proposals.provenance["calibration"]["annotator"] == "keyer"
    finally:
        w.shutdown()
