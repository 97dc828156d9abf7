import json
import subprocess
import sys

import numpy as np
import pytest

from exertion.io.hr import HRLogError, detect_format, read_hr_log
from exertion.io.hr.rr import clean_rr
from conftest import SHARED, shared


def test_suunto_sdf_header_matches_points_and_rr():
    log = read_hr_log(shared("hr/suunto-t6-rr-stops.sdf"))
    h = log.header
    assert log.format == "sdf" and len(log.hr.values) == 479
    assert log.start.isoformat() == "2009-05-07T14:16:07"
    assert log.hr.values.max() == float(h["MAXHR"]) == 174
    assert log.hr.values.min() == float(h["MINHR"]) == 82
    assert abs(log.hr.values.mean() - float(h["AVGHR"])) < 1
    assert abs(log.rr_ms.sum() / 1000 - float(h["DURATION"])) < 1.0
    assert np.all(np.diff(log.hr.times) > 0) and log.hr.times[1] - log.hr.times[0] == 10
    assert {"epoc", "respiration", "ventilation", "vo2", "energy"} <= set(log.extra)
    assert log.extra["epoc"].values.max() == pytest.approx(float(h["PEAKEPOC"]), abs=1)
    assert any("split beats merged" in w for w in log.warnings)


def test_rr_cleaning_merges_split_beats_and_drops_artefacts():
    rr = [600] * 20 + [200, 400] + [600] * 20 + [1500] + [600] * 20
    c = clean_rr(rr)
    assert c.merged == 1 and c.dropped == 1
    assert np.all(np.abs(c.rr_ms - 600) < 1)


def test_fit_files():
    f2 = read_hr_log(shared("hr/garmin-fenix-2-run.fit"))
    assert f2.format == "fit" and len(f2.hr.values) == 2808
    assert 45 * 60 < f2.duration_s < 50 * 60 and 60 < f2.hr.values.mean() < 200
    f5 = read_hr_log(shared("hr/garmin-fenix-5-run.fit"))
    assert f5.rr_ms is not None and len(f5.rr_ms) > 100
    assert 300 < np.median(f5.rr_ms) < 1500


def test_truncated_fit_names_the_file_and_the_byte():
    with pytest.raises(HRLogError, match=r"corrupt-unexpected-eof.fit: truncated FIT file: "
                                         r"it ends at byte 768"):
        read_hr_log(shared("hr/corrupt-unexpected-eof.fit"))


def test_tcx_and_polar_hrm():
    tcx = read_hr_log(shared("hr/garmin-run.tcx"))
    assert tcx.format == "tcx" and len(tcx.hr.values) == 383
    assert tcx.hr.values.max() == 189
    hrm = read_hr_log(shared("hr/polar-rs800-rr.hrm"))
    assert hrm.format == "hrm" and hrm.header["Interval"] == "238"
    assert abs(hrm.rr_ms.sum() / 1000 - (40 * 60 + 9.5)) < 2  # Length=00:40:09.5
    assert any("derived from R-R" in w for w in hrm.warnings)


@pytest.mark.parametrize("encoding,sep,decimal,header", [
    ("cp1252", ";", ",", "Heure;Temps;FC (bpm);Delta O2 (ml/kg);Ventilation (l/min);"
                         "Fréquence respiratoire (bpm);Con O2 (ml/kg/min);Con E (kcal)"),
    ("utf-16", "\t", ",", "Time\tLog time\tHR (bpm)\tEPOC\tVentilation\tRespiration rate\t"
                          "VO2\tEnergy"),
    ("utf-8", ",", ".", "Time,Log time,HR,EPOC,Ventilation,Respiration rate,VO2,Energy"),
])
def test_table_exports(tmp_path, encoding, sep, decimal, header):
    rows = [header]
    for i in range(5):
        vals = [f"16-12-09 15:{15 + i:02d}", f"00:00:{15 * i:02d}{decimal}0", f"{120 + i}",
                f"1{decimal}5", f"30{decimal}2", "22", f"18{decimal}5", f"0{decimal}{i}"]
        rows.append(sep.join(vals))
    f = tmp_path / "export.txt"
    f.write_bytes(("\r\n".join(rows) + "\r\n").encode(encoding))
    assert detect_format(f) == "table"
    log = read_hr_log(f)
    assert log.hr.values.tolist() == [120, 121, 122, 123, 124]
    assert log.hr.times.tolist() == [0, 15, 30, 45, 60]
    assert log.extra["ventilation"].values[0] == pytest.approx(30.2)
    assert log.extra["vo2"].values[0] == pytest.approx(18.5)
    assert log.extra["energy"].values[3] == pytest.approx(0.3)


def test_sml_and_movescount(tmp_path):
    sml = tmp_path / "move.sml"
    samples = "".join(f"<Sample><Time>{t}</Time><HR>{(100 + t) / 60:.4f}</HR></Sample>"
                      for t in range(0, 50, 10))
    sml.write_text(f"<?xml version='1.0'?><sml><DeviceLog><Header><DateTime>2014-01-05T10:00:00"
                   f"</DateTime></Header><Samples>{samples}</Samples><R-R><Data>600 610 620"
                   f"</Data></R-R></DeviceLog></sml>")
    log = read_hr_log(sml)
    assert log.format == "sml" and log.hr.values.round().tolist() == [100, 110, 120, 130, 140]
    assert log.rr_ms.tolist() == [600, 610, 620]
    mc = tmp_path / "move.xml"
    mc.write_text("<?xml version='1.0'?><MovesCount><Moves><Move><Header><SampleRate>1"
                  "</SampleRate></Header><Samples><HR>90 91 0 93</HR></Samples></Move>"
                  "</Moves></MovesCount>")
    log = read_hr_log(mc)
    assert log.format == "movescount" and log.hr.values.tolist() == [90, 91, 93]
    assert log.hr.times.tolist() == [0, 1, 3]


def test_out_of_order_duplicates_and_gaps_are_reported(tmp_path):
    f = tmp_path / "x.csv"
    f.write_text("Log time,HR\n0,100\n2,102\n1,101\n2,103\n60,110\n61,111\n")
    log = read_hr_log(f)
    assert log.hr.times.tolist() == [0, 1, 2, 60, 61]
    assert log.hr.values.tolist() == [100, 101, 103, 110, 111]
    text = " ".join(log.warnings)
    assert "out of time order" in text and "already taken" in text and "gap" in text


@pytest.mark.parametrize("content,message", [
    ("hello world\n", "not a heart-rate log exertion recognises"),
    ("Log time;Speed\n0;1\n", "not a heart-rate log"),
    ("Log time,HR\n0,100\n1,abc\n", "line 3: column 'HR': expected a number, got 'abc'"),
    ("[HEADER]\nSTARTTIME=07.05.2009 14:16.07\n[POINTS]\n\"T6LOG\",07.05.2009,14:16.07,0\n",
     "line 4: a T6LOG row needs at least 12 columns, got 4"),
    ("[HEADER]\nSTARTTIME=tuesday\n[POINTS]\n", "STARTTIME: expected dd.mm.yyyy hh:mm.ss"),
])
def test_bad_logs_get_one_precise_line(tmp_path, content, message):
    f = tmp_path / "bad.log"
    f.write_text(content)
    with pytest.raises(HRLogError) as e:
        read_hr_log(f)
    assert "bad.log" in str(e.value) and message in str(e.value)
    r = subprocess.run([sys.executable, "-m", "exertion", "hr", str(f)], capture_output=True,
                       text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


def test_hr_command_reads_every_real_file():
    files = sorted((SHARED / "hr").glob("*")) if (SHARED / "hr").is_dir() else []
    if not files:
        pytest.skip("shared data absent")
    for f in files:
        r = subprocess.run([sys.executable, "-m", "exertion", "hr", str(f), "--json"],
                           capture_output=True, text=True)
        if f.name.startswith("corrupt"):
            assert r.returncode == 2 and "truncated" in r.stderr
            continue
        assert r.returncode == 0, (f, r.stderr)
        s = json.loads(r.stdout)
        assert s["samples"] > 10 and 30 < s["hr_mean"] < 220 and "hr" in s["fields"]
