import json

import numpy as np
import pytest

from exertion import Annotation, Channel
from exertion.editor import Editor
from exertion.errors import InputError, SessionError
from exertion.io.annotation_file import (check_annotator_name, read_annotation,
                                         write_annotation)


def _annotation():
    a = Annotation("alice", frame_rate=30)
    e = Editor(a)
    e.write_run("brows", np.arange(10) / 30, np.linspace(0, 1, 10))
    e.set_key("mouth_open", 2.0, 0.25)
    e.set_interpolation("mouth_open", "monotone")
    return a


def test_round_trip_is_exact(tmp_path):
    a = _annotation()
    write_annotation(tmp_path / "alice.json", a, journal_generation=4)
    b, gen, notes = read_annotation(tmp_path / "alice.json", a.channels, 30)
    assert gen == 4 and notes == []
    for c in a.channels:
        assert np.array_equal(a.tracks[c.id].times, b.tracks[c.id].times)
        assert np.array_equal(a.tracks[c.id].values, b.tracks[c.id].values)
        assert a.tracks[c.id].interpolation == b.tracks[c.id].interpolation
    assert (b.annotator, b.created, b.modified) == (a.annotator, a.created, a.modified)


def test_schema_1_migrates(tmp_path):
    old = {"schema_version": 1, "annotator": "bob", "created": "2012-03-01T10:00:00+00:00",
           "channels": {"brows": {"interpolation": "step",
                                  "keys": [{"t": 0.5, "v": 0.2}, {"t": 1.0, "v": 0.6}]},
                        "mouth_open": {"keys": []}}}
    (tmp_path / "bob.json").write_text(json.dumps(old))
    a, gen, notes = read_annotation(tmp_path / "bob.json")
    assert notes == ["migrated from annotation schema 1 to 2"]
    assert a.tracks["brows"].times.tolist() == [0.5, 1.0]
    assert a.tracks["brows"].interpolation.value == "step"
    assert a.created == "2012-03-01T10:00:00+00:00"


def test_newer_schema_is_refused(tmp_path):
    (tmp_path / "a.json").write_text(json.dumps({"schema_version": 3, "annotator": "a"}))
    with pytest.raises(SessionError, match="schema_version 3 is newer than this exertion"):
        read_annotation(tmp_path / "a.json")


def _doc(**channel):
    ch = {"id": "brows", "interpolation": "linear", "times": [0.0, 1.0], "values": [0.1, 0.2]}
    ch.update(channel)
    return {"schema_version": 2, "annotator": "a", "channels": [ch]}


@pytest.mark.parametrize("doc,message", [
    (_doc(times=[0.0, "x"]), "annotations/a.json: channels[0].times[1]: expected a number, got 'x'"),
    (_doc(times=[1.0, 0.5]), "annotations/a.json: channels[0].times[1]: times must increase, "
     "got 0.5 after 1"),
    (_doc(values=[0.1, 1.5]), "annotations/a.json: channels[0].values[1]: expected a number "
     "from 0 to 1, got 1.5"),
    (_doc(values=[0.1]), "annotations/a.json: channels[0]: times has 2 entries but values has 1"),
    (_doc(interpolation="spline"), "annotations/a.json: channels[0].interpolation: expected one "
     "of linear, step, monotone, got 'spline'"),
    ({"annotator": "a", "channels": []}, "annotations/a.json: schema_version: expected a whole "
     "number of at least 1, got nothing"),
])
def test_annotation_problems_are_precise(tmp_path, doc, message):
    (tmp_path / "a.json").write_text(json.dumps(doc))
    with pytest.raises(SessionError) as e:
        read_annotation(tmp_path / "a.json")
    assert message in str(e.value)


def test_truncated_file_names_line_and_column(tmp_path):
    a = _annotation()
    write_annotation(tmp_path / "a.json", a)
    text = (tmp_path / "a.json").read_text()
    (tmp_path / "a.json").write_text(text[: len(text) // 2])
    with pytest.raises(SessionError, match=r"annotations/a.json: not valid JSON \(line 1, column"):
        read_annotation(tmp_path / "a.json")


def test_session_channels_come_first_and_file_only_channels_are_kept(tmp_path):
    a = _annotation()
    write_annotation(tmp_path / "a.json", a)
    session_channels = (Channel("brows", "Brows"), Channel("neck", "Neck"))
    b, _, _ = read_annotation(tmp_path / "a.json", session_channels)
    ids = [c.id for c in b.channels]
    assert ids[:2] == ["brows", "neck"] and "mouth_open" in ids
    assert len(b.tracks["mouth_open"]) == 1


@pytest.mark.parametrize("name", ["", "../x", "a b", "x.json", "-lead"])
def test_annotator_names_are_safe_file_names(name):
    with pytest.raises(InputError, match="annotator name"):
        check_annotator_name(name)


def test_keys_dragged_before_0_s_by_an_old_version_are_repaired_and_said(tmp_path):
    """Before the fix a key could be dragged past the start: such a file opens,
    the nearest key moves to 0 s, and the repair is named."""
    import json

    from exertion.annotation import Annotation
    from exertion.io.annotation_file import read_annotation, write_annotation

    f = tmp_path / "zoe.json"
    write_annotation(f, Annotation("zoe"))
    data = json.loads(f.read_text())
    for ch in data["channels"]:
        if ch["id"] == "brows":
            ch["times"], ch["values"] = [-0.5, -0.2, 1.0], [0.1, 0.4, 0.6]
        if ch["id"] == "mouth_open":
            ch["times"], ch["values"] = [-0.5, 0.0, 1.0], [0.1, 0.4, 0.6]
    f.write_text(json.dumps(data))
    a, _, notes = read_annotation(f)
    assert a.tracks["brows"].times.tolist() == [0.0, 1.0]
    assert a.tracks["brows"].values.tolist() == [0.4, 0.6]
    assert a.tracks["mouth_open"].times.tolist() == [0.0, 1.0]
    assert a.tracks["mouth_open"].values.tolist() == [0.4, 0.6]
    assert "brows: 2 keys before 0 s (dragged past the start): the nearest moved to 0 s, " \
           "1 dropped" in notes
    assert "mouth_open: 1 key before 0 s (dragged past the start) dropped: a key is at 0 s" \
        in notes


@pytest.mark.parametrize("n", [0, 1, 1999, 2000, 2001, 9000])
def test_the_file_text_made_in_pieces_is_what_one_json_call_makes(n):
    """record_text makes the JSON TEXT_CHUNK numbers at a time (one call
    over a long keying held the interpreter lock, and so the UI, for tens of
    milliseconds); the text is exactly json.dumps's, and reads back."""
    from exertion.annotation import Annotation
    from exertion.io.annotation_file import TEXT_CHUNK, annotation_to_json, record_text
    from exertion.track import Track

    assert TEXT_CHUNK == 2000
    rng = np.random.default_rng(n)
    t, v = np.sort(rng.random(n) * 100), rng.random(n)
    rec = annotation_to_json(Annotation("x", tracks={"brows": Track(t, v)}), 3, 7)
    lists = {**rec, "channels": [{**c, "times": c["times"].tolist(),
                                  "values": c["values"].tolist()} for c in rec["channels"]]}
    text = record_text(rec)
    assert text == json.dumps(lists, separators=(",", ":")) + "\n"
    assert json.loads(text) == lists
