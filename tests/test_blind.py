"""Blind ratings stay blind: kept apart from the full keying, a window that
shows nothing that could steer a rating, read by agree, study and check."""

import hashlib
import json
import shutil
import subprocess
import sys

import pytest

from conftest import SAMPLES
from exertion.io.poses import load_pose_set, raters
from exertion.io.session_file import load_session
from exertion.io.store import current_keys, keys_path


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def session_dir(tmp_path):
    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d)
    return d


def test_blind_keying_never_touches_the_full_keying_and_shows_no_cue(qtbot, session_dir,
                                                                     monkeypatch, tmp_path):
    pytest.importorskip("PySide6")
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "cfg"))
    from exertion.annotator.app import build_window

    full = session_dir / "annotations" / "keyer.json"
    before = _sha(full)
    w, messages = build_window(session_dir, "keyer", poses_name="poses18", avatar_size=96,
                               model="default")
    qtbot.addWidget(w)
    w.show()
    qtbot.waitUntil(lambda: w.video_view.shown and w.avatar_view.shown, timeout=20000)
    try:
        poses = load_pose_set(w.session, "poses18")
        assert w.store.path == session_dir / "annotations" / "poses" / "poses18" / "keyer.json"
        assert any("model prediction not shown" in m for m in messages)
        # neutral start, though keyer's full keying has values here
        assert all(v == 0.0 for v in w.keying.values().values())
        assert current_keys(w.session, "keyer").annotation.tracks["brows"].value_at(
            w.transport.time) > 0.05
        # no curve (own included), no heart rate, no exercise names; the poses as markers
        assert not any(c.isVisible() for c in w.timeline.curves.values())
        assert not any(k.isVisible() for k in w.timeline.keys.values())
        assert "heart rate" not in w.legend.text() and "poses" in w.legend.text()
        assert not w.timeline.getPlotItem().getAxis("right").isVisible()
        x = w.timeline.hr_curve.getData()[0]
        assert x is None or len(x) == 0
        assert not w.sync_panel.isVisible()
        assert w.timeline.bands.bands == []
        assert len(w.timeline.pose_lines) == len(poses) == 18
        assert w.mode_label.text() == "BLIND: pose 1 of 18 (0 rated)"
        for _ in range(14):                                    # 0.70 at pose 1
            w.act("ch1_up")
        w.act("next_key")
        assert w.mode_label.text().startswith("BLIND: pose 2 of 18")
        assert all(v == 0.0 for v in w.keying.values().values())   # not pose 1's value
        for a in ("ch1_up", "ch2_up", "ch3_up", "ch4_up"):
            w.act(a)
        w._refresh(force=True)
        qtbot.wait(300)
        w._refresh(force=True)
        assert w.timeline.pose_rated[:2] == [False, True]     # pose 2: every channel rated
    finally:
        w.shutdown()
    assert _sha(full) == before                                  # byte for byte
    ratings = current_keys(load_session(session_dir), "keyer", pose_set="poses18").annotation
    assert ratings.tracks["mouth_stretch"].value_at(poses[0]) == pytest.approx(0.70)
    assert len(ratings.tracks["mouth_stretch"]) == 2 and len(ratings.tracks["brows"]) == 1
    assert raters(load_session(session_dir), "poses18") == ["ann_a", "ann_b", "ann_c", "keyer"]


def _run(*args):
    return subprocess.run([sys.executable, "-m", "exertion", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def test_agree_reads_ratings_and_older_blind_keys_in_a_full_keying_are_named(session_dir):
    s = load_session(session_dir)
    r = _run("agree", session_dir, "--poses", "poses18", "-o", session_dir / "rep", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["annotators"] == ["ann_a", "ann_b", "ann_c"]
    # an older session: ann_c's blind keys went into a full keying of theirs
    from exertion.editor import Editor
    from exertion.io.annotation_file import write_annotation

    rating = current_keys(s, "ann_c", pose_set="poses18").annotation
    full = current_keys(s, "keyer").annotation
    ed = Editor(full)
    for ch, tr in rating.tracks.items():
        for t, v in zip(tr.times, tr.values):
            ed.set_key(ch, float(t), float(v))
    full.annotator = "ann_c"
    keys_path(s, "ann_c", "poses18").unlink()
    write_annotation(s.annotation_path("ann_c"), full, 0)
    r = _run("check", session_dir)
    assert r.returncode == 0, r.stderr
    assert "annotations/ann_c.json: a full keying that also holds keys at 18 of the 18 poses " \
           "of 'poses18'" in r.stderr
    r = _run("agree", session_dir, "--poses", "poses18", "-o", session_dir / "rep2", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["annotators"] == ["ann_a", "ann_b", "ann_c"]   # read as it is
    r = _run("info", session_dir)
    assert "ratings      poses18 (blind): ann_a (72 keys), ann_b (72 keys)" in r.stdout


def test_older_pose_only_keys_carry_over_to_the_ratings_file(qtbot, session_dir, monkeypatch,
                                                             tmp_path):
    pytest.importorskip("PySide6")
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "cfg"))
    from exertion.annotator.app import build_window

    s = load_session(session_dir)
    old = keys_path(s, "ann_b", "poses18")
    legacy = s.annotation_path("ann_b")
    shutil.move(old, legacy)                       # as sessions were kept before
    before = _sha(legacy)
    w, messages = build_window(session_dir, "ann_b", poses_name="poses18", avatar_size=96)
    qtbot.addWidget(w)
    try:
        assert any("were copied to annotations/poses/poses18/ann_b.json" in m for m in messages)
        assert w.store.annotation.key_count == 72
        assert w.keying.values()["brows"] > 0           # pose 1's own rating, shown
    finally:
        w.shutdown()
    assert _sha(legacy) == before and old.exists()


def test_export_says_ratings_are_for_agreement(session_dir, tmp_path):
    r = _run("export", session_dir, "--annotator", "ann_a", "-o", tmp_path / "t.csv")
    assert r.returncode == 2
    assert "'ann_a' has only blind ratings of pose set 'poses18'" in r.stderr
    assert not (tmp_path / "t.csv").exists()
