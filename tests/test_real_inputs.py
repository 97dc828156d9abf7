"""Files as users bring them: BVH from every exporter, FIT from other
watches. Each real file in ../shared/data/motion is mapped by its
hierarchy, gives plausible work, and runs through predict."""

import json
import subprocess
import sys

import numpy as np
import pytest

from exertion.io.bvh import read_bvh
from exertion.io.hr import read_hr_log
from exertion.trainer.biomech import motion_work
from exertion.trainer.skeleton import map_skeleton, side_of
from conftest import shared
from fitfile import write_fit

# file: (up axis, units, {point: joint}, walks)
EXPORTERS = {
    "cmu-01_01-jumps.bvh": ("+Y", "CMU", {"l_shoulder": "LeftArm", "neck": "Neck"}, False),
    "cmu-12_01-walk.bvh": ("+Y", "CMU", {"l_wrist": "LeftHand", "r_knee": "RightLeg"}, True),
    "humanik-bvhtoolbox-walk01.bvh": ("+Y", "centimetres", {
        "l_shoulder": "LeftArm", "l_elbow": "LeftForeArm", "l_hip": "LeftUpLeg",
        "l_knee": "LeftLeg"}, True),
    "maya-rig-animutils-walk.bvh": ("+Y", "centimetres", {
        "l_shoulder": "L_upArm_jnt", "r_elbow": "R_lowArm_jnt", "l_knee": "L_lowLeg_jnt",
        "r_ankle": "R_foot_jnt", "hips": "FK_back1_jnt"}, True),
    "mocapbank-bvhpython-walk.bvh": ("+Y", "centimetres", {
        "l_shoulder": "LeftShoulder", "l_elbow": "LeftElbow", "l_wrist": "LeftWrist",
        "l_hip": "LeftHip", "r_ankle": "RightAnkle"}, False),
    "xyz-order-pymo-walk.bvh": ("+Y", "inches", {
        "l_shoulder": "LeftArm", "l_hand_end": "LeftHand_End", "r_toe_end":
        "RightToeBase end site"}, True),
    "zup-inches-pybvh-example.bvh": ("+Z", "inches", {
        "neck": "Neck", "r_shoulder": "RightArm", "l_knee": "LeftLeg"}, False),
    "secondlife-opencollar-kneel.bvh": ("+Y", "inches", {
        "l_shoulder": "lShldr", "l_elbow": "lForeArm", "l_hip": "lThigh", "r_knee": "rShin",
        "neck": "neck"}, False),
}


@pytest.mark.parametrize("name", sorted(EXPORTERS))
def test_every_exporter_maps_by_its_hierarchy(name):
    up, units, joints, _ = EXPORTERS[name]
    m = read_bvh(shared(f"motion/{name}"))
    sk = map_skeleton(m)
    assert sk.up_name == up
    assert units in sk.units
    for point, joint in joints.items():
        assert sk.where(point) == joint, point
    # the two sides are the two sides
    for p in ("shoulder", "elbow", "hip", "knee"):
        assert side_of(sk.where(f"l_{p}")) == "l" and side_of(sk.where(f"r_{p}")) == "r"


@pytest.mark.parametrize("name", sorted(EXPORTERS))
def test_every_exporter_gives_a_body_of_the_given_height_and_plausible_work(name):
    *_, walks = EXPORTERS[name]
    m = read_bvh(shared(f"motion/{name}"))
    r = motion_work(m, 1.75, 70, "male")
    e = r.energies
    pts = {p: np.asarray(v) for p, v in _tracks(e, m).items()}
    # scaled to the body: thigh and shank as de Leva's 1.75 m man has them (+-35 %)
    thigh = np.median(np.linalg.norm(pts["l_hip"] - pts["l_knee"], axis=1))
    shank = np.median(np.linalg.norm(pts["l_knee"] - pts["l_ankle"], axis=1))
    assert 0.65 * 0.245 * 1.75 < thigh < 1.35 * 0.245 * 1.75
    assert 0.65 * 0.246 * 1.75 < shank < 1.35 * 0.246 * 1.75
    # the hips stand (or kneel) above the feet, the head above the hips
    assert np.median(e.height(pts["hips"]) - e.height(pts["l_ankle"])) > 0.15
    assert np.median(e.height(pts["head_top"]) - e.height(pts["hips"])) > 0.4
    power_per_kg = r.power_w.mean() / 70
    assert 0.05 < power_per_kg < 15
    if walks:
        s = r.summary()
        assert s["distance_m"] > 0.2
        assert 0.3 <= r.work_j.sum() / 70 / s["distance_m"] <= 6, s


def _tracks(e, m):
    from exertion.trainer.kinematics import forward_kinematics
    from exertion.trainer.skeleton import point_tracks

    pos, _, ends = forward_kinematics(m, scale=e.scale)
    return point_tracks(e.skeleton.points, pos, ends)


def test_a_root_offset_held_in_the_position_channels_counts_once():
    m = read_bvh(shared("motion/humanik-bvhtoolbox-walk01.bvh"))
    assert m.root_offset_in_position
    e = motion_work(m, 1.85, 80, "male").energies
    # hips at about 103.5 cm on a 185 cm skeleton, not twice that
    assert 0.45 < np.median(e.height(e.hips)) / 1.85 < 0.65


@pytest.mark.parametrize("name", sorted(EXPORTERS))
def test_predict_runs_on_every_exporter(tmp_path, name):
    f = shared(f"motion/{name}")
    out = tmp_path / "curves.json"
    r = subprocess.run([sys.executable, "-m", "exertion", "predict", str(f), "--age", "30",
                        "--sex", "f", "--height", "1.68", "--weight", "60",
                        "--training-level", "5", "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    frames = doc["frames"]
    assert len(frames["time_s"]) == len(read_bvh(f).frames)
    for ch in ("mouth_open", "brows", "hr"):
        v = np.asarray(frames[ch], float)
        assert np.all(np.isfinite(v))
    assert 40 < min(frames["hr"]) <= max(frames["hr"]) < 210


def test_motion_skeleton_prints_the_mapping_units_and_axis():
    f = shared("motion/zup-inches-pybvh-example.bvh")
    r = subprocess.run([sys.executable, "-m", "exertion", "motion", str(f), "--skeleton",
                        "--height", "1.7"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "up axis      +Z (detected from the motion)" in r.stdout
    assert "inches" in r.stdout and "m per file unit" in r.stdout
    assert "l_knee     LeftLeg (hierarchy)" in r.stdout


def test_a_points_mapping_file_still_wins(tmp_path):
    f = shared("motion/cmu-12_01-walk.bvh")
    mapping = tmp_path / "map.toml"
    mapping.write_text('[points]\nl_hand_end = "LeftHand/end"\nneck = "Neck1"\n')
    with pytest.raises(Exception, match="LeftHand has no End Site"):
        map_skeleton(read_bvh(f), mapping)
    mapping.write_text('up = "y"\n[points]\nneck = "Neck1"\nl_hand_end = "LeftFingerBase"\n')
    sk = map_skeleton(read_bvh(f), mapping)
    assert sk.where("neck") == "Neck1" and sk.how["neck"] == "mapping file"
    assert sk.where("l_hand_end") == "LeftFingerBase"
    assert not sk.up_detected and sk.up_name == "+Y"


# -- heart-rate files from other watches ----------------------------------------

def test_suunto_fit_with_single_value_hrv_messages(tmp_path):
    f = tmp_path / "suunto.fit"
    write_fit(f, [100 + i % 7 for i in range(300)], rr_s=np.full(400, 0.6), manufacturer=23)
    log = read_hr_log(f)
    assert log.format == "fit" and len(log.hr.values) == 300
    assert log.rr_ms is not None and len(log.rr_ms) == 400
    assert np.allclose(log.rr_ms, 600)


def test_fit_with_relative_integer_timestamps(tmp_path):
    f = tmp_path / "rel.fit"
    write_fit(f, [80] * 90, start=4000, rr_s=np.full(60, 0.75), rr_per_message=4)
    log = read_hr_log(f)
    assert log.start is None and log.duration_s == 89
    assert any("relative time" in w for w in log.warnings)
    assert len(log.rr_ms) == 60


def test_fit_crc_mismatch_is_a_warning_of_the_log_not_a_python_warning(tmp_path):
    f = tmp_path / "crc.fit"
    write_fit(f, [120] * 30, bad_crc=True)
    r = subprocess.run([sys.executable, "-W", "default", "-m", "exertion", "hr", str(f)],
                       capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr == ""
    assert "warning      CRC mismatch: the file may be damaged (read anyway)" in r.stdout


def test_impossible_heart_rates_are_dropped_and_counted(tmp_path):
    f = tmp_path / "bad.fit"
    write_fit(f, [0, 10, 90, 91, 255, 92, 93])     # 255 is FIT's 'invalid' (no value)
    log = read_hr_log(f)
    assert list(log.hr.values) == [90, 91, 92, 93]
    assert any("2 samples with an impossible heart rate" in w for w in log.warnings)


def test_hr_json_is_strict_json(tmp_path):
    f = tmp_path / "nan.csv"
    f.write_text("Log time;FC\n00:00:01,0;NaN\n00:00:02,0;91\n00:00:03,0;inf\n00:00:04,0;93\n")
    r = subprocess.run([sys.executable, "-m", "exertion", "hr", str(f), "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout, parse_constant=lambda c: pytest.fail(f"{c} in --json output"))
    assert s["samples"] == 2 and s["hr_min"] == 91


def test_logs_shorter_than_their_header_says_warn(tmp_path):
    text = shared("hr/polar-rs800-rr.hrm").read_text(encoding="latin-1")
    hrm = tmp_path / "short.hrm"
    lines = text.splitlines()
    cut = lines.index("[HRData]") + 200          # keep 200 R-R rows of 4,591
    hrm.write_text("\n".join(lines[:cut]) + "\n", encoding="latin-1")
    log = read_hr_log(hrm)
    assert any("shorter than its header says" in w and "Length" in w for w in log.warnings)
    sdf = tmp_path / "short.sdf"
    t = shared("hr/suunto-t6-rr-stops.sdf").read_text(encoding="latin-1")
    head, _, rest = t.partition("[POINTS]")
    points = rest.split("[CUSTOM1]")[0].strip().splitlines()[:100]
    sdf.write_text(head + "[POINTS]\n" + "\n".join(points) + "\n", encoding="latin-1")
    log = read_hr_log(sdf)
    assert any("shorter than its header says" in w and "DURATION" in w for w in log.warnings)


def test_text_logs_in_broken_encodings_read(tmp_path):
    rows = "Log time;FC\n" + "".join(f"00:00:{i:02d},0;{90 + i}\n" for i in range(1, 30))
    odd = tmp_path / "odd.csv"
    odd.write_bytes(rows.encode("utf-16") + b"\x00")            # an odd byte count
    bad = tmp_path / "bad.csv"   # cp1252 after a UTF-8 BOM
    bad.write_bytes(b"\xef\xbb\xbf" + rows.replace("FC", "Fréquence cardiaque")
                    .encode("cp1252"))
    for f in (odd, bad):
        log = read_hr_log(f)
        assert len(log.hr.values) == 29


def test_movescount_sample_interval_zero_and_sml_with_bad_rr(tmp_path):
    mc = tmp_path / "m.xml"
    mc.write_text("<MovesCount><Moves><Move><Header><SampleInterval>0</SampleInterval>"
                  "</Header><Samples><HR>90 91 92 93</HR></Samples></Move></Moves></MovesCount>")
    log = read_hr_log(mc)
    assert len(log.hr.values) == 4 and any("SampleInterval" in w for w in log.warnings)
    sml = tmp_path / "s.sml"
    sml.write_text("<sml><DeviceLog><Samples><Sample><Time>1</Time><HR>1.5</HR></Sample>"
                   "<Sample><Time>2</Time><HR>x</HR></Sample>"
                   "<Sample><Time>3</Time><HR>1.6</HR></Sample></Samples>"
                   "<R-R><Data>800 80x 810</Data></R-R></DeviceLog></sml>")
    log = read_hr_log(sml)
    assert list(log.hr.values) == [90, 96]
    assert any("R-R list that does not parse" in w for w in log.warnings)
    assert any("1 samples whose Time or HR is not a number" in w for w in log.warnings)


def test_xml_with_entities_is_refused(tmp_path):
    f = tmp_path / "bomb.tcx"
    f.write_text('<?xml version="1.0"?><!DOCTYPE x [<!ENTITY a "aaaaaaaaaa">'
                 '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">]><TrainingCenterDatabase>&b;'
                 '</TrainingCenterDatabase>')
    from exertion.io.hr import HRLogError

    with pytest.raises(HRLogError, match="refused"):
        read_hr_log(f)
