"""Training and synthesis as a user runs them: export the samples, train,
read the report, predict from real motion capture."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from conftest import SAMPLES, shared
BODY = ["--age", "30", "--sex", "m", "--height", "1.78", "--weight", "75",
        "--training-level", "5"]


def run(*args):
    return subprocess.run([sys.executable, "-m", "exertion", *map(str, args)],
                          capture_output=True, text=True)


@pytest.fixture(scope="module")
def generated_motion(tmp_path_factory):
    """A generated motion capture (run, squats, curls), present on every machine."""
    from exertion.samples.mocap import generate

    return generate(tmp_path_factory.mktemp("mocap") / "m", minutes=1.5) / "motion.bvh"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("train")
    r = run("export", SAMPLES / "cardio", SAMPLES / "strength", "--rate", "1",
            "-o", d / "t.parquet")
    assert r.returncode == 0, r.stderr
    r = run("train", d / "t.parquet", "-o", d / "model", "--jobs", "2")
    assert r.returncode == 0, r.stderr
    return d, r


def test_train_writes_a_model_and_a_report_worth_reading(trained):
    d, r = trained
    man = json.loads((d / "model" / "manifest.json").read_text())
    assert man["inputs"] == ["work_j", "power_w", "rcn", "epoc"]
    assert set(man["channels"]) == {"mouth_stretch", "mouth_open", "eye_squint", "brows"}
    assert man["provenance"]["generated_data"] is True
    import hashlib
    digest = hashlib.sha256((d / "t.parquet").read_bytes()).hexdigest()[:16]
    assert man["provenance"]["tables"] == [f"t.parquet (sha256 {digest})"]   # no folder
    ev = man["evaluation"]["cv_rmse_0_100"]
    for ch, by_model in ev.items():
        assert set(by_model) == {"svr", "game_rule", "boosted_trees", "multi_output"}
        for scheme in ("participants", "blocks"):
            assert 0 < by_model["svr"][scheme] < 40, (ch, scheme)
        # the learnt model beats the games' ramp on the held-out blocks
        assert by_model["svr"]["blocks"] < by_model["game_rule"]["blocks"], ch
    page = (d / "model" / "report.html").read_text()
    for part in ("leave one participant out", "contiguous time blocks", "thesis",
                 "What the models learnt",
                 "generated sample sessions", "Heart rate predicted"):
        assert part in page
    imgs = [p for p in (d / "model" / "report").iterdir() if p.suffix == ".png"]
    assert {p.name for p in imgs} >= {"curves-brows.png", "heart-rate.png", "search.png",
                                      "response.png"}
    assert all(p.stat().st_size > 10_000 for p in imgs)
    assert "CV RMSE (0-100), blocks" in r.stdout
    # the refitted formula tracks the measured heart rate of the samples
    for h in man["evaluation"]["heart_rate"]:
        assert h["refit_r"] > 0.95


def test_predict_from_real_motion_rises_with_effort(trained, tmp_path):
    d, _ = trained
    JUMPS, WALK = shared("motion/cmu-01_01-jumps.bvh"), shared("motion/cmu-12_01-walk.bvh")
    r = run("predict", JUMPS, "--model", d / "model", *BODY, "--repeat", "8",
            "-o", tmp_path / "j.csv")
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(tmp_path / "j.csv")
    chans = ["mouth_stretch", "mouth_open", "eye_squint", "brows"]
    assert list(df.columns[:6]) == ["time_s", "frame", *chans]
    assert {"hr", "rcn", "vo2", "epoc", "respiration"} <= set(df.columns)
    assert ((df[chans] >= 0) & (df[chans] <= 1)).all().all()
    q = len(df) // 4
    # three minutes of jumping: heart rate, stretch and open mouth climb
    assert df["hr"].iloc[-q:].mean() > df["hr"].iloc[:q].mean() + 30
    for ch in ("mouth_stretch", "mouth_open"):
        assert df[ch].iloc[-q:].mean() > df[ch].iloc[:q].mean() + 0.1, ch
    # a walk is an easier effort than jumping
    r = run("predict", WALK, "--model", d / "model", *BODY, "-o", tmp_path / "w.json")
    assert r.returncode == 0, r.stderr
    walk = json.loads((tmp_path / "w.json").read_text())["frames"]
    jumps_first = df.iloc[:len(walk["time_s"]) * 3]
    assert np.mean(walk["mouth_stretch"]) < jumps_first["mouth_stretch"].mean()
    assert np.mean(walk["eye_squint"]) < jumps_first["eye_squint"].mean()


def test_expressivity_and_the_bundled_model(tmp_path, generated_motion):
    WALK = generated_motion
    r1 = run("predict", WALK, *BODY, "-o", tmp_path / "a.csv")
    r2 = run("predict", WALK, *BODY, "--expressivity", "0.5,1,1,1.16", "-o", tmp_path / "b.csv")
    assert r1.returncode == 0 and r2.returncode == 0, r1.stderr + r2.stderr
    assert "bundled default, trained by exertion on its generated sample sessions" in r1.stdout
    a, b = pd.read_csv(tmp_path / "a.csv"), pd.read_csv(tmp_path / "b.csv")
    assert np.allclose(b["mouth_stretch"], 0.5 * a["mouth_stretch"], atol=1e-4)
    assert np.allclose(b["mouth_open"], a["mouth_open"], atol=1e-6)
    assert np.allclose(b["brows"], np.clip(1.16 * a["brows"], 0, 1), atol=1e-4)
    bad = run("predict", WALK, *BODY, "--expressivity", "1,1", "-o", tmp_path / "c.csv")
    assert bad.returncode == 2 and "2 values for 4 channels" in bad.stderr
    bad = run("predict", WALK, *BODY, "--model", tmp_path, "-o", tmp_path / "c.csv")
    assert bad.returncode == 2 and "no manifest.json" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_loads_add_effort(tmp_path, generated_motion):
    from exertion.io.bvh import read_bvh
    from exertion.session import Participant
    from exertion.trainer.predict import load_default_model, predict_motion

    m = load_default_model()
    p = Participant("c", "male", 30, 178, 75, 5)
    motion = read_bvh(generated_motion)
    free = predict_motion(m, motion, p)
    loaded = predict_motion(m, motion, p, {"back": 20.0, "left": 5.0, "right": 5.0})
    assert loaded.state["power_w"].mean() > free.state["power_w"].mean() * 1.1


def test_work_logs_are_read_strictly(tmp_path):
    from exertion.errors import InputError
    from exertion.io.worklog import read_work_log

    f = tmp_path / "w.csv"
    f.write_text("# from an ergometer\ntime_s,work_j\n0,10\n1,20\n2,30\n")
    wl = read_work_log(f)
    assert list(wl.power_w) == [10, 20, 30]
    assert np.isnan(wl.power_at([-0.5, 3.5])).all() and wl.power_at([1.5])[0] == 20
    for text, msg in (("time_s,power_w\n0,1\n", "no work_j column"),
                      ("time_s,work_j\n0,1\n1,x\n", "line 3: work_j: expected a number"),
                      ("time_s,work_j\n0,1\n0,2\n",
                       "line 3: time_s must be a number that increases"),
                      ("time_s,work_j\n0,1\n1,-2\n", "work_j must be a finite number >= 0")):
        f.write_text(text)
        with pytest.raises(InputError, match=msg):
            read_work_log(f)


def test_a_sessions_motion_capture_gives_its_work_with_the_exercise_loads(tmp_path):
    from exertion.io.session_file import load_session
    from exertion.samples.mocap import generate
    from exertion.trainer.worksource import motion_work_log

    folder = generate(tmp_path / "m", minutes=2)
    s = load_session(folder)
    wl, how = motion_work_log(s)
    assert "motion capture" in how and len(wl.times) >= 110
    curl = next(e for e in s.exercises if e.name == "curl")
    s.exercises = [e for e in s.exercises if e is not curl]
    bare, _ = motion_work_log(s)
    m = (wl.times >= curl.start_s) & (wl.times < curl.end_s - 1)
    assert wl.power_w[m].mean() > bare.power_w[m].mean() + 5     # 8 kg in the hands
    assert np.allclose(wl.power_w[~m & (wl.times < curl.start_s)],
                       bare.power_w[~m & (wl.times < curl.start_s)])


def test_the_models_metabolic_part_decides_how_fast_heart_rate_follows_power():
    from types import SimpleNamespace

    from exertion.trainer.metabolic import MetabolicConstants, rcn_from_power, simulate_rcn
    from exertion.trainer.modelfile import METABOLIC_DEFAULT
    from exertion.trainer.predict import metabolic_rcn

    power = np.r_[np.full(120, 300.0), np.full(120, 0.0)]
    published = metabolic_rcn(SimpleNamespace(manifest={"metabolic": METABOLIC_DEFAULT}),
                              power, 5, 0.05)
    assert np.allclose(published, rcn_from_power(power, MetabolicConstants.published(5), 0.05))
    k = {"s": [60.0, 0.0], "c_up": [0.004, 0.0], "c_down": [0.002, 0.0]}
    fitted = metabolic_rcn(SimpleNamespace(manifest={"metabolic": {
        "model": "fitted", "step_s": 1.0, "trend": k}}), power, 5, 0.05)
    assert np.allclose(fitted, simulate_rcn(power, MetabolicConstants(60, 0.004, 0.002), 0.05))
    # per-second steps climb within a minute; the physiological default takes minutes
    assert fitted[60] > 0.9 and published[60] < 0.5
    assert published[119] > published[60] and published[-1] < published[119]


def test_onnx_export_computes_what_the_model_does(tmp_path):
    ort = pytest.importorskip("onnxruntime")
    from exertion.trainer.predict import load_default_model

    r = run("onnx", "-o", tmp_path / "m.onnx")
    assert r.returncode == 0, r.stderr
    assert "inputs [N, 4] float32 = work_j, power_w, rcn, epoc" in r.stdout
    import onnx
    meta = {p.key: p.value for p in onnx.load(str(tmp_path / "m.onnx")).metadata_props}
    assert "sample_sessions/cardio" in meta["provenance"] and "/tmp" not in meta["provenance"]
    m = load_default_model()
    s = ort.InferenceSession(str(tmp_path / "m.onnx"), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(1)
    # inside and well outside the training span (held at its edge by both)
    X = (m.lo + rng.uniform(-0.5, 1.5, (300, 4)) * (m.hi - m.lo)).astype(np.float32)
    gain = np.array([1.0, 0.7, 1.16, 0.9], np.float32)
    first = {"face_in": np.zeros((300, 4), np.float32), "dt": np.array([1e9], np.float32)}
    got, face = s.run(None, {"inputs": X, "expressivity": gain, **first})
    want = m.predict(X.astype(float), list(gain))
    assert got.shape == (300, 4)
    assert np.abs(got - np.column_stack([want[c] for c in m.channels])).max() < 1e-6
    assert np.abs(face - got).max() < 1e-6                 # the first frame: the drive
    bad = run("onnx", tmp_path, "-o", tmp_path / "x.onnx")
    assert bad.returncode == 2 and "no manifest.json" in bad.stderr


def _offline(motion_file):
    from exertion.io.bvh import read_bvh
    from exertion.session import Participant
    from exertion.trainer.predict import load_default_model, predict_motion

    m = load_default_model()
    return m, predict_motion(m, read_bvh(motion_file), Participant("c", "male", 30, 178, 75, 5))


def test_the_crowd_advances_as_predict_does_frame_by_frame(generated_motion):
    """Given predict's power frame by frame (window 0), the crowd's faces
    and metabolic state are predict's; with its trailing second on the raw
    power it follows the same curves about half a second later."""
    from exertion.io.bvh import read_bvh
    from exertion.trainer.biomech import energies, work
    from exertion.trainer.crowd import Crowd

    m, offline = _offline(generated_motion)
    power = offline.state["power_w"]
    dt = offline.time_s[1] - offline.time_s[0]
    # three characters: the same body twice (one at half expressivity), and a fitter one
    crowd = Crowd(m, [5, 5, 9], 30, True, 178, 75, window_s=0,
                  expressivity=[[1, 1, 1, 1], [0.5, 0.5, 0.5, 0.5], [1, 1, 1, 1]])
    frames, rcn = [], []
    for p in power:
        rcn.append(crowd.rcn.copy())
        frames.append(crowd.step(np.full(3, p), dt))
    W, R = np.array(frames), np.array(rcn)
    assert np.abs(R[:, 0] - offline.state["rcn"]).max() < 1e-6     # the same metabolic state
    for j, ch in enumerate(m.channels):
        assert np.abs(W[:, 0, j] - offline.curves[ch]).max() < 1e-6, ch
    n = len(R)
    assert (R[n // 2:, 2] < R[n // 2:, 0]).mean() > 0.8   # the fitter one works less hard
    assert np.all((W >= 0) & (W <= 1))
    assert np.allclose(W[:, 1], 0.5 * W[:, 0], atol=1e-9)   # gains below 1 never clip
    assert crowd.hr.shape == (3,) and np.all(crowd.hr > 60)
    e = energies(read_bvh(generated_motion), 1.78, 75, "male")
    _, _, _, per_frame = work(e, 1.0, "between")
    live = Crowd(m, [5], 30, True, 178, 75)
    L = np.array([live.step(per_frame[i:i + 1], dt)[0] for i in range(len(per_frame))])
    late = int(round(0.5 / dt))
    for j, ch in enumerate(m.channels):
        assert abs(L[:, j].mean() - offline.curves[ch].mean()) < 0.03, ch
        if np.std(offline.curves[ch]) > 0.02:
            assert np.corrcoef(L[late:, j], offline.curves[ch][:-late])[0, 1] > 0.9, ch


def test_the_onnx_graph_stepped_frame_by_frame_gives_predicts_curves(tmp_path,
                                                                    generated_motion):
    ort = pytest.importorskip("onnxruntime")
    from exertion.trainer.onnx_export import export_onnx
    from exertion.trainer.predict import expression_inputs

    m, offline = _offline(generated_motion)
    s = ort.InferenceSession(str(export_onnx(m, tmp_path / "m.onnx")),
                             providers=["CPUExecutionProvider"])
    row = m.manifest["provenance"]["row_step_s"]
    cols = {**offline.state, "work_j": offline.state["power_w"] * row}
    X = expression_inputs(m, cols).astype(np.float32)
    dt = offline.time_s[1] - offline.time_s[0]
    face, faces = np.zeros((1, 4), np.float32), []
    gain = np.ones(4, np.float32)
    for i in range(len(X)):
        step = np.array([1e9 if i == 0 else dt], np.float32)
        _, face = s.run(None, {"inputs": X[i:i + 1], "expressivity": gain, "face_in": face,
                               "dt": step})
        faces.append(face[0])
    F = np.array(faces)
    for j, ch in enumerate(m.channels):
        assert np.abs(F[:, j] - offline.curves[ch]).max() < 1e-4, ch


@pytest.mark.parametrize("bad", ["inf", "-inf", "1e999"])
def test_a_table_with_an_infinite_input_is_one_line_naming_column_and_row(trained, tmp_path,
                                                                           bad):
    d, _ = trained
    table = pd.read_parquet(d / "t.parquet")
    csv = tmp_path / "t.csv"
    table.to_csv(csv, index=False)
    lines = csv.read_text().splitlines()
    names = lines[0].split(",")
    col = names.index("rcn")
    row = lines[7].split(",")
    row[col] = bad
    lines[7] = ",".join(row)
    csv.write_text("\n".join(lines) + "\n")
    r = run("train", csv, "-o", tmp_path / "m")
    assert r.returncode == 2, r.stderr
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"{csv}: column rcn, row 7 (line 8)" in err and "not a finite number" in err
    assert not (tmp_path / "m").exists()


def test_onnx_export_loads_in_an_older_onnxruntime_with_the_same_output(tmp_path):
    """IR version 8 for opset 17: onnxruntime 1.17.3 (which reads IR 9 at
    most) loads the model and computes what this onnxruntime does."""
    import os

    onnx = pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    from pathlib import Path

    r = run("onnx", "-o", tmp_path / "m.onnx")
    assert r.returncode == 0, r.stderr
    assert onnx.load(str(tmp_path / "m.onnx")).ir_version == 8
    old = Path(os.environ.get("EXERTION_ORT117",
                              Path(__file__).resolve().parents[1] / ".ci" / "ort117" / "bin" /
                              "python"))
    if not old.exists():
        pytest.skip(f"no Python with onnxruntime 1.17.3 at {old} (.ci/run installs one)")
    X = np.random.default_rng(2).uniform(0, 1, (50, 4)).astype(np.float32)
    gain = np.ones(4, np.float32)
    np.save(tmp_path / "x.npy", X)
    code = ("import sys, numpy as np, onnxruntime as ort\n"
            "s = ort.InferenceSession(sys.argv[1], providers=['CPUExecutionProvider'])\n"
            "y = s.run(None, {'inputs': np.load(sys.argv[2]), "
            "'expressivity': np.ones(4, np.float32), 'face_in': np.zeros((50, 4), np.float32), "
            "'dt': np.array([1e9], np.float32)})[0]\n"
            "np.save(sys.argv[3], y); print(ort.__version__)\n")
    r = subprocess.run([str(old), "-c", code, str(tmp_path / "m.onnx"), str(tmp_path / "x.npy"),
                        str(tmp_path / "y.npy")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "1.17.3"
    s = ort.InferenceSession(str(tmp_path / "m.onnx"), providers=["CPUExecutionProvider"])
    want = s.run(None, {"inputs": X, "expressivity": gain,
                        "face_in": np.zeros((50, 4), np.float32),
                        "dt": np.array([1e9], np.float32)})[0]
    assert np.abs(np.load(tmp_path / "y.npy") - want).max() < 1e-6
