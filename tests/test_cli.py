import json
import subprocess
import sys

import numpy as np
import pytest

from exertion import __version__
from exertion.io.session_file import load_session
from exertion.io.store import AnnotationStore
from helpers import VALID, make_session


def run(*args):
    return subprocess.run([sys.executable, "-m", "exertion", *map(str, args)],
                          capture_output=True, text=True)


def test_version():
    r = run("--version")
    assert r.returncode == 0 and __version__ in r.stdout


def test_help_lists_commands():
    r = run("--help")
    assert r.returncode == 0 and "check" in r.stdout and "info" in r.stdout


def test_check_prints_the_precise_error_and_exits_2(tmp_path):
    folder = make_session(tmp_path / "s", VALID.replace("age = 29", "age = 'thirty'"))
    r = run("check", folder)
    assert r.returncode == 2
    assert r.stderr.strip() == ("session.toml: participant.age: expected a number from 5 to "
                                "110, got 'thirty'")
    assert "Traceback" not in r.stderr


def test_check_names_a_bad_annotation_file(tmp_path):
    folder = make_session(tmp_path / "s")
    (folder / "annotations").mkdir()
    (folder / "annotations" / "zoe.json").write_text('{"schema_version": 2, "annotator": "zoe"')
    r = run("check", folder)
    assert r.returncode == 2
    assert r.stderr.startswith("annotations/zoe.json: not valid JSON (line 1, column")


def test_check_ok(tmp_path):
    r = run("check", make_session(tmp_path / "s"))
    assert r.returncode == 0 and "ok" in r.stdout


def test_missing_folder_is_one_line_exit_2(tmp_path):
    r = run("info", tmp_path / "nope")
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "no such folder" in r.stderr
    assert "Traceback" not in r.stderr


def test_info_reports_participant_log_sync_and_annotators(tmp_path):
    folder = make_session(tmp_path / "s")
    session = load_session(folder)
    with AnnotationStore.open(session, "alice") as store:
        store.editor.write_run("brows", np.arange(5) / 10, np.full(5, 0.5))
    r = run("info", folder, "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["participant"]["age"] == 29
    assert info["heart_rate"]["span_log_s"] == [0.0, 20.0]
    assert info["heart_rate"]["span_video_s"] == [2.5, 22.5]
    assert info["annotators"]["alice"]["keys"] == 5
    text = run("info", folder).stdout
    assert "annotator    alice: 5 keys" in text and "beep at 2.5000 s (manual)" in text


@pytest.mark.parametrize("option", ["--smooth", "--peak-percentile"])
@pytest.mark.parametrize("value", ["nan", "inf", "-1"])
def test_assist_refuses_numbers_that_are_none_before_any_work(option, value):
    import subprocess
    import sys

    from conftest import SAMPLES

    r = subprocess.run([sys.executable, "-m", "exertion", "assist", str(SAMPLES / "cardio"),
                        option, value], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and f"Invalid value for '{option}'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
