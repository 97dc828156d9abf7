"""ELAN (issue 16, part 3): keys, exercises and pose sets written as tiers
and read back with pympi; ELAN tiers imported as exercises."""

import shutil
import subprocess
import sys

import numpy as np
import pytest
from pympi import Eaf

from exertion.io.poses import load_pose_set
from exertion.io.session_file import load_session
from exertion.io.store import current_keys
from conftest import SAMPLES


def run(*args):
    return subprocess.run([sys.executable, "-m", "exertion", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


@pytest.fixture
def strength(tmp_path):
    d = tmp_path / "strength"
    shutil.copytree(SAMPLES / "strength", d)
    return d


def test_keys_exercises_and_poses_become_tiers_pympi_reads_back(strength, tmp_path):
    out = tmp_path / "keys.eaf"
    r = run("elan", "export", strength, "-o", out, "--annotator", "keyer")
    assert r.returncode == 0, r.stderr
    eaf = Eaf(str(out))
    session = load_session(strength)
    tracks = current_keys(session, "keyer").annotation.tracks
    names = list(eaf.get_tier_names())
    assert names[:2] == ["exercises", "poses:poses18"]
    assert {f"keyer:{c}" for c in tracks} <= set(names)
    ex = sorted(eaf.get_annotation_data_for_tier("exercises"))
    assert [(a[0], a[1], a[2]) for a in ex] == [
        (round(e.start_s * 1000), round(e.end_s * 1000), e.name) for e in session.exercises]
    for channel, tr in tracks.items():
        spans = sorted(eaf.get_annotation_data_for_tier(f"keyer:{channel}"))
        assert [a[0] for a in spans] == [round(t * 1000) for t in tr.times]
        assert np.allclose([float(a[2]) for a in spans], tr.values, atol=5e-5)
        assert all(a[1] > a[0] for a in spans)
        assert all(b[0] == a[1] for a, b in zip(spans, spans[1:]))    # each to the next key
    poses = sorted(eaf.get_annotation_data_for_tier("poses:poses18"))
    assert [a[0] for a in poses] == [round(t * 1000) for t in load_pose_set(session, "poses18")]
    linked = eaf.get_linked_files()[0]
    assert (out.parent / linked["RELATIVE_MEDIA_URL"]).resolve() == \
        (strength / "video.mp4").resolve()                   # found from where the .eaf is
    import xml.etree.ElementTree as ET
    slots = ET.parse(out).getroot().find("TIME_ORDER")
    values = [int(s.get("TIME_VALUE")) for s in slots]
    assert [s.get("TIME_SLOT_ID") for s in slots] == [f"ts{i + 1}" for i in range(len(values))]
    assert values == sorted(values) and len(values) > 100      # in time order, as ELAN's own


def _eaf(path, tier, spans):
    e = Eaf(author="test")
    e.add_tier(tier)
    for a, b, v in spans:
        e.add_annotation(tier, a, b, v)
    e.to_file(str(path))
    return path


def test_an_elan_tier_becomes_exercises_keeping_the_rest_of_session_toml(strength, tmp_path):
    toml = strength / "session.toml"
    toml.write_text("# kept: my note\n" + toml.read_text())
    f = _eaf(tmp_path / "phases.eaf", "phases", [(1000, 5000, "warm-up"), (6000, 7500, "")])
    r = run("elan", "import", strength, f, "--tier", "phases", "--replace")
    assert r.returncode == 0, r.stderr
    s = load_session(strength)
    assert [(e.start_s, e.end_s, e.name, e.kind) for e in s.exercises] == [
        (1.0, 5.0, "warm-up", "cardio"), (6.0, 7.5, "exercise 2", "cardio")]
    assert toml.read_text().startswith("# kept: my note")
    assert run("check", strength).returncode == 0


def test_bad_elan_input_says_why_in_one_line(strength, tmp_path):
    over = _eaf(tmp_path / "o.eaf", "exercises", [(9000, 12000, "curls")])   # inside set 1
    broken = tmp_path / "b.eaf"
    broken.write_text("<ANNOTATION_DOCUMENT><TIER")
    crossing = _eaf(tmp_path / "c.eaf", "exercises", [(1000, 3000, "a"), (2000, 4000, "b")])
    before = (strength / "session.toml").read_text()
    for f, words in ((over, "overlaps the session's"), (broken, "not a readable ELAN file"),
                     (crossing, "overlap"), (tmp_path / "none.eaf", "no such file")):
        r = run("elan", "import", strength, f)
        assert r.returncode == 2 and words in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
    assert (strength / "session.toml").read_text() == before          # nothing written
    import shutil

    shutil.copy(strength / "annotations" / "keyer.json", strength / "annotations" / "bo.json")
    r = run("elan", "export", strength, "-o", tmp_path / "x.eaf")       # two full keyings
    assert r.returncode == 2 and "--annotator" in r.stderr


def test_the_elan_reader_raises_only_its_own_errors(tmp_path):
    from hypothesis import given

    from exertion.errors import ExertionError
    from exertion.io.elan import read_tier_as_exercises
    from test_fuzz import FUZZ, mutated

    seed = _eaf(tmp_path / "seed.eaf", "exercises",
                [(1000, 5000, "warm-up"), (6000, 7500, "run")]).read_bytes()

    @FUZZ
    @given(mutated(seed))
    def run_one(data):
        p = tmp_path / "f.eaf"
        p.write_bytes(data)
        try:
            read_tier_as_exercises(p, None, "cardio")
        except ExertionError as e:
            assert "\n" not in str(e)
    run_one()


def _raw_eaf(path, spans, tier="exercises"):
    """An .eaf written by hand (pympi refuses to make the hostile ones)."""
    from xml.sax.saxutils import escape

    slots, anns = [], []
    for k, (a, b, v) in enumerate(spans):
        slots += [f'<TIME_SLOT TIME_SLOT_ID="ts{2 * k}" TIME_VALUE="{a}"/>',
                  f'<TIME_SLOT TIME_SLOT_ID="ts{2 * k + 1}" TIME_VALUE="{b}"/>']
        anns.append(f'<ANNOTATION><ALIGNABLE_ANNOTATION ANNOTATION_ID="a{k}" '
                    f'TIME_SLOT_REF1="ts{2 * k}" TIME_SLOT_REF2="ts{2 * k + 1}">'
                    f'<ANNOTATION_VALUE>{escape(v)}</ANNOTATION_VALUE>'
                    '</ALIGNABLE_ANNOTATION></ANNOTATION>')
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<ANNOTATION_DOCUMENT AUTHOR="t" '
        'DATE="2026-01-01T00:00:00+00:00" FORMAT="3.0" VERSION="3.0" '
        'xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
        'xsi:noNamespaceSchemaLocation="http://www.mpi.nl/tools/elan/EAFv3.0.xsd">'
        '<HEADER MEDIA_FILE="" TIME_UNITS="milliseconds"/>'
        f'<TIME_ORDER>{"".join(slots)}</TIME_ORDER>'
        f'<TIER LINGUISTIC_TYPE_REF="default-lt" TIER_ID="{tier}">{"".join(anns)}</TIER>'
        '<LINGUISTIC_TYPE GRAPHIC_REFERENCES="false" LINGUISTIC_TYPE_ID="default-lt" '
        'TIME_ALIGNABLE="true"/></ANNOTATION_DOCUMENT>\n')
    return path


@pytest.mark.parametrize("spans,words", [
    ([(5000, 2000, "backwards")], "ends (2 s) before it starts (5 s)"),
    ([(1000, 10 ** 400, "forever")], "digits): spans lie from 0 to 24 h"),
    ([(1000, 10 ** 20, "far")], "spans lie from 0 to 24 h"),
    ([(1000, 900_000, "past the end")], "runs past the end of the session's video"),
    ([(1000, 2000, "bell\x85")], "control character (U+0085)"),
])
def test_hostile_elan_spans_are_refused_in_one_line(strength, tmp_path, spans, words):
    f = _raw_eaf(tmp_path / "x.eaf", spans)
    before = (strength / "session.toml").read_text()
    r = run("elan", "import", strength, f, "--replace")
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert (strength / "session.toml").read_text() == before


def test_spans_of_no_length_are_left_out_and_said(strength, tmp_path):
    f = _raw_eaf(tmp_path / "x.eaf", [(1000, 1000, "blip"), (2000, 4000, "walk")])
    r = run("elan", "import", strength, f, "--replace")
    assert r.returncode == 0, r.stderr
    assert "1 span of no length left out (the first at 1 s)" in r.stderr
    assert [e.name for e in load_session(strength).exercises] == ["walk"]


def test_an_exercise_name_with_a_control_character_still_exports_well_formed(strength,
                                                                             tmp_path):
    from xml.etree import ElementTree

    toml = strength / "session.toml"
    toml.write_text(toml.read_text().replace('name = "', 'name = "\\u0007', 1))
    r = run("elan", "export", strength, "-o", tmp_path / "x.eaf")
    assert r.returncode == 0, r.stderr
    ElementTree.parse(tmp_path / "x.eaf")                 # well-formed XML


@pytest.mark.parametrize("where", ["inside", "elsewhere"])
def test_elan_finds_the_video_wherever_the_eaf_is_written(strength, tmp_path, where):
    from xml.etree import ElementTree

    out = (strength if where == "inside" else tmp_path / "exports") / "x.eaf"
    out.parent.mkdir(exist_ok=True)
    r = run("elan", "export", strength, "-o", out)
    assert r.returncode == 0, r.stderr
    md = ElementTree.parse(out).getroot().find("HEADER/MEDIA_DESCRIPTOR")
    video = (strength / "video.mp4").resolve()
    assert md.get("MEDIA_URL") == video.as_uri()
    assert (out.parent / md.get("RELATIVE_MEDIA_URL")).resolve() == video
