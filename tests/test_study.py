"""Many participants (issue 16, part 4): a generated study of several
participants whose sessions check, export and differ."""

import subprocess
import sys
import tomllib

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
        assert set(s.annotators()) == {"keyer", "ann_a", "ann_b", "ann_c"}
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
