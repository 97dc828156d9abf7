import pytest

from exertion.errors import InputError, SessionError
from exertion.io.session_file import load_session, update_session_file, write_session
from helpers import VALID, make_session


def test_valid_session_loads(tmp_path):
    s = load_session(make_session(tmp_path / "s"))
    assert s.participant.age == 29 and s.participant.sex == "female"
    assert [e.name for e in s.exercises] == ["treadmill", "curls"]
    assert s.exercises[1].load_kg == 8 and s.exercises[1].where == "both_hands"
    assert s.sync.hr_offset_s == 2.5 and s.sync.method == "manual"
    assert [c.id for c in s.channels] == ["mouth_stretch", "mouth_open", "eye_squint", "brows"]
    assert s.hr_log == tmp_path / "s" / "hr.sdf"
    assert s.exercise_at(61).name == "curls"


CASES = [
    ("age = 29", "age = 'thirty'",
     "session.toml: participant.age: expected a number from 5 to 110, got 'thirty'"),
    ("age = 29", "age = 300", "session.toml: participant.age: expected a number from 5 to 110, "
     "got 300"),
    ('sex = "female"', 'sex = "x"',
     "session.toml: participant.sex: expected one of female, male, got 'x'"),
    ("weight_kg = 61.5\n", "", "session.toml: participant.weight_kg: missing (required)"),
    ("training_level = 6", "training_level = 11",
     "session.toml: participant.training_level: expected a number from 0 to 10, got 11"),
    ("height_cm = 168", "heigth_cm = 168",
     "session.toml: participant.heigth_cm: unknown field (known here: id, sex, age, height_cm, "
     "weight_kg, training_level, resting_metabolism_kcal)"),
    ('log = "hr.sdf"', 'log = "missing.sdf"',
     "session.toml: heart_rate.log: file not found: missing.sdf"),
    ('format = "auto"', 'format = "csv"',
     "session.toml: heart_rate.format: expected one of auto, sdf, table, fit, tcx, hrm, sml, "
     "movescount, got 'csv'"),
    ('method = "manual"', 'method = "guess"',
     "session.toml: sync.method: expected one of none, auto, manual, got 'guess'"),
    ("hr_offset_s = 2.5\n", "", "session.toml: sync.hr_offset_s: missing (required)"),
    ("end_s = 60\nname", "end_s = -1\nname",
     "session.toml: exercises[0].end_s: expected a number from 0 to 86400, got -1"),
    ("end_s = 120", "end_s = 50",
     "session.toml: exercises[1].end_s: must be after start_s (60), got 50"),
    ('kind = "cardio"', 'kind = "yoga"',
     "session.toml: exercises[0].kind: expected one of cardio, strength, got 'yoga'"),
    ('where = "both_hands"\n', "",
     "session.toml: exercises[1].where: required when load_kg > 0"),
    ('where = "both_hands"', 'where = "head"',
     "session.toml: exercises[1].where: expected one of left_hand, right_hand, both_hands, back, "
     "machine, got 'head'"),
    ("reps = 12", "reps = 2.5",
     "session.toml: exercises[1].reps: expected a whole number from 0 to 10000, got 2.5"),
    ("start_s = 60", "start_s = 30",
     "session.toml: exercises: 'treadmill' (0-60 s) overlaps 'curls' (30-120 s)"),
    ("format_version = 1", "format_version = 'one'",
     "session.toml: format_version: expected a whole number of at least 1, got 'one'"),
    ('title = "test session"', 'title = "t"\nvideo = "v.mp4"',
     "session.toml: video: unknown field"),
    ("[participant]", "[participant]\nid = 'dup'",
     "session.toml: not valid TOML: Cannot overwrite a value (at line "),
]


@pytest.mark.parametrize("old,new,message", CASES, ids=[c[2][13:60] for c in CASES])
def test_every_validation_message(tmp_path, old, new, message):
    assert old in VALID
    folder = make_session(tmp_path / "s", VALID.replace(old, new, 1))
    with pytest.raises(SessionError) as e:
        load_session(folder)
    assert any(p.startswith(message) for p in e.value.problems), e.value.problems


def test_all_problems_are_reported_at_once(tmp_path):
    text = VALID.replace("age = 29", "age = 'thirty'").replace('kind = "cardio"', 'kind = "x"')
    with pytest.raises(SessionError) as e:
        load_session(make_session(tmp_path / "s", text))
    assert len(e.value.problems) == 2


def test_declared_channels(tmp_path):
    text = VALID + '\n[[channels]]\nid = "mouth_open"\n\n[[channels]]\nid = "mouth_expiration"\n' \
                   'colour = "#112233"\n'
    s = load_session(make_session(tmp_path / "s", text))
    assert [c.id for c in s.channels] == ["mouth_open", "mouth_expiration"]
    assert s.channels[1].label == "Mouth expiration" and s.channels[1].colour == "#112233"
    bad = VALID + '\n[[channels]]\nid = "Mouth Open"\n'
    with pytest.raises(SessionError, match=r"channels\[0\]\.id: expected lower-case"):
        load_session(make_session(tmp_path / "t", bad))


def test_newer_format_is_refused_clearly(tmp_path):
    folder = make_session(tmp_path / "s", VALID.replace("format_version = 1", "format_version = 7"))
    with pytest.raises(SessionError, match="format_version 7 is newer than this exertion"):
        load_session(folder)


def test_not_a_session_folder(tmp_path):
    with pytest.raises(InputError, match="no session.toml"):
        load_session(tmp_path)
    with pytest.raises(InputError, match="no such folder"):
        load_session(tmp_path / "nope")


def test_write_and_update_keep_the_file_valid(tmp_path):
    folder = make_session(tmp_path / "s", "# my notes\n" + VALID)
    update_session_file(folder, "sync", {"hr_offset_s": 3.25, "method": "auto",
                                         "confidence": 0.9})
    text = (folder / "session.toml").read_text()
    assert text.startswith("# my notes")
    s = load_session(folder)
    assert (s.sync.hr_offset_s, s.sync.method, s.sync.confidence) == (3.25, "auto", 0.9)
    write_session(s)
    again = load_session(folder)
    assert again.exercises == s.exercises and again.participant == s.participant
    assert again.sync == s.sync


def test_the_avatar_table_is_read_written_and_checked(tmp_path):
    folder = make_session(tmp_path / "s", VALID + '\n[avatar]\nhead = "faces/alex.glb"\n'
                          'mapping = "/abs/map.toml"\n')
    s = load_session(folder)                 # a missing avatar does not stop a session
    assert s.avatar_head == folder / "faces" / "alex.glb"
    assert str(s.avatar_mapping) == "/abs/map.toml"
    write_session(s)
    again = load_session(folder)
    assert (again.avatar_head, again.avatar_mapping) == (s.avatar_head, s.avatar_mapping)
    assert 'head = "faces/alex.glb"' in (folder / "session.toml").read_text()
    bad = make_session(tmp_path / "b", VALID + '\n[avatar]\nhed = "x.glb"\n')
    with pytest.raises(SessionError, match="avatar.hed"):
        load_session(bad)
