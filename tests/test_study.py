"""Many participants (issue 16, part 4): a generated study of several
participants whose sessions check, export and differ."""

import shutil
import subprocess
import sys
import tomllib

import pytest

from conftest import SAMPLES

from exertion.io.poses import raters
from exertion.io.session_file import load_session


def test_a_generated_study_checks_exports_and_varies(tmp_path):
    out = tmp_path / "study"
    r = subprocess.run([sys.executable, "-m", "exertion.samples.study", str(out),
                        "--participants", "3", "--seed", "4"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    doc = tomllib.loads((out / "study.toml").read_text())
    folders = [s["folder"] for s in doc["sessions"]]
    assert folders == ["P01-cardio", "P02-strength", "P03-cardio"]
    assert {a["name"] for a in doc["annotators"]} == {"keyer", "ann_a", "ann_b", "ann_c"}
    assert sum(a["kind"] == "poses" and a["blind"] for a in doc["assignments"]) == 9
    bodies = set()
    for f in folders:
        s = load_session(out / f)
        assert s.generated and s.video is not None and s.sync.method == "manual"
        assert s.annotators() == ["keyer"]                  # the full keying
        assert raters(s, "poses18") == ["ann_a", "ann_b", "ann_c"]     # blind, kept apart
        bodies.add((s.participant.age, s.participant.weight_kg))
        check = subprocess.run([sys.executable, "-m", "exertion", "check", str(out / f)],
                               capture_output=True, text=True, timeout=120)
        assert check.returncode == 0, check.stdout + check.stderr
    assert len(bodies) == 3                                       # three different people
    r = subprocess.run([sys.executable, "-m", "exertion", "export",
                        *(str(out / f) for f in folders), "--annotator", "keyer", "--rate", "1",
                        "-o", str(tmp_path / "t.csv")], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    import pandas as pd

    table = pd.read_csv(tmp_path / "t.csv")
    assert len(table) > 300 and set(table["participant"].astype(str)) == {"P01", "P02", "P03"}
    again = subprocess.run([sys.executable, "-m", "exertion.samples.study", str(tmp_path),
                            "--participants", "1"], capture_output=True, text=True, timeout=60)
    assert again.returncode != 0 and "other files" in again.stderr     # not over user files


def _run(*args, env=None):
    return subprocess.run([sys.executable, "-m", "exertion", *map(str, args)],
                          capture_output=True, text=True, timeout=300, env=env)


def test_a_study_folder_reports_progress_opens_the_next_and_exports_and_agrees(tmp_path):
    import json
    import os

    out = tmp_path / "study"
    r = subprocess.run([sys.executable, "-m", "exertion.samples.study", str(out),
                        "--participants", "2"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    with open(out / "study.toml", "a") as f:
        f.write('\n[[annotators]]\nname = "dana"\n\n[[assignments]]\nsession = "P02-strength"\n'
                'annotator = "dana"\nkind = "poses"\npose_set = "poses18"\n')
    r = _run("study", out, "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    dana = [a for a in doc["assignments"] if a["annotator"] == "dana"]
    assert dana == [{"session": "P02-strength", "annotator": "dana", "kind": "poses",
                     "pose_set": "poses18", "share": dict.fromkeys(
                         ["mouth_stretch", "mouth_open", "eye_squint", "brows"], 0.0),
                     "keys": 0, "modified": "", "done": False}]
    assert sum(a["done"] for a in doc["assignments"]) == 8
    assert doc["agreement"]["overall"]["icc2_1"] > 0.5
    text = _run("study", out).stdout
    assert "8 of 9 assignments done" in text and "ICC(2,1)" in text

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["XDG_CONFIG_HOME"] = str(tmp_path / "cfg")
    shot = tmp_path / "next.png"
    r = _run("annotate", "--study", out, "--next", "--annotator", "dana", "--quit-after", "2",
             "--screenshot", shot, env=env)
    assert r.returncode == 0, r.stderr
    assert "next for dana: P02-strength, pose set poses18 (blind)" in r.stderr and shot.exists()
    assert (out / "P02-strength" / "annotations" / "poses" / "poses18" / "dana.json").exists()
    assert not (out / "P02-strength" / "annotations" / "dana.json").exists()   # blind: apart
    r = _run("annotate", "--study", out, "--next", "--annotator", "keyer", env=env)
    assert r.returncode == 2 and "finished every assignment" in r.stderr

    r = _run("export", "--study", out, "--annotator", "keyer", "--rate", "1",
             "-o", tmp_path / "t.parquet")
    assert r.returncode == 0 and "from 2 annotations" in r.stdout, r.stderr
    r = _run("agree", "--study", out, "-o", tmp_path / "agree")
    assert r.returncode == 0, r.stderr
    assert "over 2 sessions" in r.stdout and "36 poses" in r.stdout
    assert json.loads((tmp_path / "agree" / "agreement.json").read_text())["poses"] == 36

    (out / "study.toml").write_text('[[sessions]]\nfolder = "nowhere"\n')
    r = _run("study", out)
    assert r.returncode == 2 and "sessions[0].folder: nowhere: no session there" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def _study(tmp_path, text):
    d = tmp_path / "st"
    d.mkdir(exist_ok=True)
    if not (d / "P01").exists():
        shutil.copytree(SAMPLES / "cardio", d / "P01")
    outside = tmp_path / "outside" / "P03"
    if not outside.exists():
        shutil.copytree(SAMPLES / "strength", outside)
    (d / "study.toml").write_text(text)
    return d


@pytest.mark.parametrize("text,words", [
    ('[[sessions]]\nfolder = "../outside/P03"\n', "outside the study folder"),
    ('[[sessions]]\nfolder = "{outside}"\n', "outside the study folder"),
    ('[[sesions]]\nfolder = "P01"\n', "sesions: not a table or field of a study (did you mean "
                                      "sessions?)"),
    ('[[sessions]]\nfolder = "P01"\n[[sessions]]\nfolder = "P01/"\n', "listed twice"),
    ('title = "empty"\n', "no [[sessions]]"),
    ('[[sessions]]\nfolde = "P01"\n', "folde: not a field here (did you mean folder?)"),
    ('title = 5\n[[sessions]]\nfolder = "P01"\n', "title: expected text"),
    ('[[sessions]]\nfolder = "P01"\n[[annotators]]\nname = "a"\n[[assignments]]\n'
     'session = "P01"\nannotator = "a"\n[[assignments]]\nsession = "P01"\nannotator = "a"\n',
     "the same as assignments[0]"),
])
def test_a_study_file_names_what_it_should_refuse(tmp_path, text, words):
    d = _study(tmp_path, text.replace("{outside}", str(tmp_path / "outside" / "P03")))
    for cmd in (("study", d), ("export", "--study", d, "-o", tmp_path / "t.csv")):
        r = _run(*cmd)
        assert r.returncode == 2, (cmd, r.stdout, r.stderr)
        assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "t.csv").exists()


def test_study_json_is_strict_json(tmp_path):
    import json

    d = _study(tmp_path, '[[sessions]]\nfolder = "P01"\n[[annotators]]\nname = "keyer"\n'
                         '[[assignments]]\nsession = "P01"\nannotator = "keyer"\n')
    r = _run("study", d, "--json")
    assert r.returncode == 0, r.stderr
    json.loads(r.stdout, parse_constant=lambda c: pytest.fail(f"{c} in --json"))


@pytest.mark.parametrize("text,words", [
    ('[[sessions]]\nfolder = "P01"\n[[annotators]]\nname = "../x"\n', "annotator name '../x'"),
    ('[[sessions]]\nfolder = "P01"\n[[annotators]]\nname = "a"\n[[assignments]]\n'
     'session = "P01"\nannotator = "a"\nkind = "poses"\npose_set = "../../poses/poses18"\n',
     "not a pose set's name"),
])
def test_study_names_that_would_reach_other_files_are_refused(tmp_path, text, words):
    d = _study(tmp_path, text)
    r = _run("study", d)
    assert r.returncode == 2 and words in r.stderr, r.stderr
