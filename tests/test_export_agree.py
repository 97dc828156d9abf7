import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from exertion.analysis.agreement import alpha, compute, icc, mean_abs_diff
from conftest import SAMPLES


def run(*args):
    return subprocess.run([sys.executable, "-m", "exertion", *map(str, args)],
                          capture_output=True, text=True)


def test_icc_reproduces_shrout_and_fleiss_1979():
    r = np.array([[9, 2, 5, 8], [6, 1, 3, 2], [8, 4, 6, 8], [7, 1, 2, 6], [10, 5, 6, 9],
                  [6, 2, 4, 7]], float)
    got = icc(r)
    for key, want in {"icc1_1": .17, "icc2_1": .29, "icc3_1": .71, "icc1_k": .44,
                      "icc2_k": .62, "icc3_k": .91}.items():
        assert got[key] == pytest.approx(want, abs=0.005), key


def test_alpha_reproduces_krippendorff_2011():
    n = np.nan
    data = np.array([[1, 2, 3, 3, 2, 1, 4, 1, 2, n, n, n],
                     [1, 2, 3, 3, 2, 2, 4, 1, 2, 5, n, 3],
                     [n, 3, 3, 3, 2, 3, 4, 2, 2, 5, 1, n],
                     [1, 2, 3, 3, 2, 4, 4, 1, 2, 5, 1, n]])
    for level, want in {"nominal": .743, "ordinal": .815, "interval": .849,
                        "ratio": .797}.items():
        assert alpha(data, level) == pytest.approx(want, abs=0.0015), level


def test_agreement_through_the_project_path():
    from exertion import Annotation
    from exertion.editor import Editor

    poses = [1.0, 2.0, 3.0, 4.0]
    anns = {}
    for name, vals in {"a": [0.1, 0.5, 0.9, 0.3], "b": [0.2, 0.5, 0.8, 0.3],
                       "c": [0.1, 0.6, 0.9, 0.4]}.items():
        a = Annotation(name, frame_rate=10)
        for ch in ("mouth_open", "brows"):
            Editor(a).write_run(ch, poses, vals)
        anns[name] = a
    ag = compute(anns, poses, ["mouth_open", "brows"])
    want = mean_abs_diff(np.array([[.1, .2, .1], [.5, .5, .6], [.9, .8, .9], [.3, .3, .4]]))
    assert ag.rows["mouth_open"]["mad_pct"] == pytest.approx(100 * want)
    assert ag.rows["overall"]["targets"] == 8
    assert ag.rows["brows"]["icc2_1"] > 0.8
    with pytest.raises(Exception, match="at least two annotators"):
        compute({"a": anns["a"]}, poses, ["brows"])


@pytest.fixture
def sessions(tmp_path):
    out = []
    for name in ("cardio", "strength"):
        shutil.copytree(SAMPLES / name, tmp_path / name)
        out.append(tmp_path / name)
    return out


def test_export_round_trips_in_every_format(tmp_path, sessions):
    import arff
    import pandas as pd
    import pyarrow.parquet as pq

    r = run("export", *sessions, "-o", tmp_path / "t.parquet")
    assert r.returncode == 0, r.stderr
    table = pq.read_table(tmp_path / "t.parquet")
    meta = json.loads(table.schema.metadata[b"exertion"])
    assert {p["session"] for p in meta["parts"]} == {"cardio", "strength"}
    assert meta["units"]["hr"] == "bpm" and "rcn" in meta["definitions"]
    df = table.to_pandas()
    assert set(df["annotator"]) == {"keyer"} and len(df) > 100
    r = run("export", sessions[0], "-o", tmp_path / "t.csv", "--rate", "video")
    assert r.returncode == 0, r.stderr
    csv = pd.read_csv(tmp_path / "t.csv")
    side = json.loads((tmp_path / "t.csv.json").read_text())
    assert side["parts"][0]["sources"]["vo2"] == "log" and side["parts"][0]["sources"][
        "rcn"] == "derived"
    assert np.all(np.diff(csv["frame"]) == 1)
    span = side["parts"][0]["span_video_s"]
    assert csv["video_time_s"].min() >= span[0] and csv["video_time_s"].max() <= span[1]
    r = run("export", sessions[1], "-o", tmp_path / "t.arff", "--all-annotators", "--rate", 1)
    assert r.returncode == 0, r.stderr
    data = arff.load(open(tmp_path / "t.arff"))
    names = [a[0] for a in data["attributes"]]
    assert "mouth_open_norm" in names and len(data["data"]) > 100
    # blind pose ratings are for agreement, never training rows
    assert {row[names.index("annotator")] for row in data["data"]} == {"keyer"}


def test_a_table_row_matches_hand_computed_values(tmp_path, sessions):
    import pandas as pd

    from exertion.io.annotation_file import read_annotation
    from exertion.io.hr import read_hr_log
    from exertion.io.session_file import load_session

    r = run("export", sessions[1], "-o", tmp_path / "s.csv", "--rate", "video")
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(tmp_path / "s.csv")
    row = df[df["frame"] == 1500].iloc[0]  # 50 s: in the second set
    s = load_session(sessions[1])
    log = read_hr_log(s.hr_log)
    t_log = 50.0 - s.sync.hr_offset_s
    assert row["log_time_s"] == pytest.approx(t_log, abs=1e-5)
    hr = np.interp(t_log, log.hr.times, log.hr.values)
    assert row["hr"] == pytest.approx(hr, rel=1e-5)
    p = s.participant
    hr_max = 208 - 0.7 * p.age
    vo2max = (56.363 + 1.921 * 0.7 * p.training_level - 0.381 * p.age
              - 0.754 * p.weight_kg / (p.height_cm / 100) ** 2 + 10.987)
    hr_rest = 15.3 * hr_max / vo2max
    assert row["rcn"] == pytest.approx((hr - hr_rest) / (hr_max - hr_rest), rel=1e-4)
    assert row["exercise"] == "biceps curls, set 2" and row["load_kg"] == 10
    # work from the session's work log, continuous as synthesis computes it:
    # over the second from 50 s the rows' power averages that step's power
    from exertion.io.worklog import read_work_log

    wl = read_work_log(s.motion_work)
    second = df[(df["frame"] >= 1500) & (df["frame"] < 1530)]["power_w"]
    assert second.mean() == pytest.approx(wl.power_w[wl.times == 50.0][0], rel=0.01)
    assert row["power_w"] == pytest.approx(wl.smooth_power_at([50.0])[0], rel=1e-4)
    assert np.abs(np.diff(df["power_w"].to_numpy())).max() < 0.2 * wl.power_w.max()
    assert row["work_j"] == pytest.approx(row["power_w"] / 30, rel=1e-4)
    a, _, _ = read_annotation(s.annotation_path("keyer"), s.channels, 30.0)
    v = a.tracks["brows"].value_at(50.0)
    assert row["brows"] == pytest.approx(v, rel=1e-5)
    assert row["brows_norm"] == pytest.approx(v / a.tracks["brows"].values.max(), rel=1e-5)


def test_without_motion_strength_work_is_the_load_lifting_estimate(tmp_path, sessions):
    import pandas as pd

    from exertion.io.session_file import update_session_file

    folder = sessions[1]
    update_session_file(folder, "motion", {"work": None})
    r = run("export", folder, "-o", tmp_path / "s.parquet", "--rate", "video")
    assert r.returncode == 0, r.stderr
    df = pd.read_parquet(tmp_path / "s.parquet")
    row = df[df["frame"] == 1500].iloc[0]
    assert row["work_j"] == pytest.approx(10 * 9.81 * 0.35 * 10 / 22 / 30, rel=1e-4)
    assert df.loc[df["exercise"] == "", "work_j"].isna().all()   # rests: never invented


def test_export_needs_a_sync(tmp_path, sessions):
    text = (sessions[0] / "session.toml").read_text()
    start = text.index("[sync]")
    end = text.index("\n\n", start)
    (sessions[0] / "session.toml").write_text(text[:start] + '[sync]\nmethod = "none"'
                                              + text[end:])
    r = run("export", sessions[0], "-o", tmp_path / "x.csv")
    assert r.returncode == 2 and "not synced (run exertion sync first)" in r.stderr


def test_poses_and_agree_commands(tmp_path, sessions):
    r = run("poses", sessions[0], "--count", "12", "--name", "mine")
    assert r.returncode == 0, r.stderr
    data = json.loads((sessions[0] / "poses" / "mine.json").read_text())
    times = [p["time_s"] for p in data["poses"]]
    assert len(times) == 12 and times == sorted(times)
    assert len({p["stratum"] for p in data["poses"]}) >= 3  # every exercise gets poses
    r = run("agree", sessions[0], "--poses", "poses18", "-o", tmp_path / "rep", "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["annotators"] == ["ann_a", "ann_b", "ann_c"]
    assert 2 < summary["by_channel"]["overall"]["mad_pct"] < 20
    html = (tmp_path / "rep" / "report.html").read_text()
    assert "ICC(2,1)" in html and "Bland-Altman" in html
    assert len(list((tmp_path / "rep").glob("bland-altman-*.png"))) == 3
    (sessions[0] / "annotations" / "poses" / "poses18" / "ann_b.json").unlink()
    (sessions[0] / "annotations" / "poses" / "poses18" / "ann_c.json").unlink()
    r = run("agree", sessions[0], "--poses", "poses18", "-o", tmp_path / "rep2")
    assert r.returncode == 2 and "at least two annotators" in r.stderr


WEKA = SAMPLES.parent / ".ci" / "weka" / "weka.jar"


def test_the_arff_export_reads_the_same_in_scipy_and_in_weka(tmp_path, sessions):
    """Two independent ARFF readers see the table the CSV export holds: scipy
    (which guesses quoting from the first row and reads no string attribute)
    and Weka itself (its CSV saver, run by java)."""
    import pandas as pd
    from scipy.io import arff as scipy_arff

    assert run("export", *sessions, "-o", tmp_path / "t.arff").returncode == 0
    assert run("export", *sessions, "-o", tmp_path / "t.csv").returncode == 0
    csv = pd.read_csv(tmp_path / "t.csv")
    data, meta = scipy_arff.loadarff(tmp_path / "t.arff")
    assert meta.names() == list(csv.columns) and len(data) == len(csv)
    for name in csv.columns:
        if not pd.api.types.is_numeric_dtype(csv[name]):
            got = [None if v == b"?" else v.decode() for v in data[name]]
            want = [None if pd.isna(v) else str(v) for v in csv[name]]
            assert got == want, name
        else:
            np.testing.assert_allclose(data[name], csv[name], rtol=1e-8, equal_nan=True)
    # fixed label sets are declared whole: a cardio-only and a strength-only
    # table share those attributes' headers, as a Weka train/test pair must
    assert meta["sex"][1] == ("female", "male")
    assert meta["exercise_kind"][1] == ("cardio", "strength", "rest")
    assert "" not in meta["exercise"][1] and "" not in meta["load_where"][1]
    if not WEKA.is_file() or shutil.which("java") is None:
        pytest.skip("Weka (.ci/weka/weka.jar, installed by .ci/run) or java missing")
    out = subprocess.run(["java", "--add-opens", "java.base/java.lang=ALL-UNNAMED", "-cp",
                          str(WEKA), "weka.core.converters.CSVSaver", "-i",
                          str(tmp_path / "t.arff"), "-o", str(tmp_path / "weka.csv")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    weka = pd.read_csv(tmp_path / "weka.csv", na_values="?", quotechar="'")
    assert list(weka.columns) == list(csv.columns) and len(weka) == len(csv)
    for name in csv.columns:
        if not pd.api.types.is_numeric_dtype(csv[name]):
            assert weka[name].fillna("").tolist() == csv[name].fillna("").tolist(), name
        else:
            np.testing.assert_allclose(weka[name], csv[name], rtol=1e-5, atol=1e-6,
                                       equal_nan=True)
