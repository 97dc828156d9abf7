"""Nothing a user made is ever lost: outputs never land on inputs or a
session's own files, keys stay in range, a damaged journal keeps what it
can, a lock file deleted while held is noticed, and info/check/export see
unsaved journal edits."""

import json
import shutil

import numpy as np
import pytest

from exertion.cli import main
from exertion.io.session_file import load_session
from exertion.io.store import AnnotationStore, current_keys
from conftest import SAMPLES, shared


def cli(capsys, *args):
    """Run the command line in this process: (exit code, stdout, stderr)."""
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture()
def sample(tmp_path):
    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d)
    return d


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# -- outputs ------------------------------------------------------------------

def test_export_never_writes_over_a_keying(capsys, sample):
    target = sample / "annotations" / "keyer.json"
    before = target.read_bytes()
    code, _, err = cli(capsys, "export", sample, "-o", target, "--format", "csv")
    assert code == 2 and "annotations/ folder" in _one_line(err)
    assert target.read_bytes() == before
    code, _, err = cli(capsys, "export", sample, "-o", sample / "annotations" / "new.csv")
    assert code == 2 and not (sample / "annotations" / "new.csv").exists()


def test_sync_plot_never_replaces_the_video(capsys, sample):
    video = sample / "video.mp4"
    before = video.stat().st_size
    code, _, err = cli(capsys, "sync", sample, "--plot", video)
    assert code == 2 and video.stat().st_size == before
    assert "--plot writes .png files" in _one_line(err)
    code, _, err = cli(capsys, "sync", sample, "--plot", sample / "hr.png")
    assert code == 0 and (sample / "hr.png").stat().st_size > 10_000


def test_a_pose_set_is_never_replaced(capsys, sample):
    before = (sample / "poses" / "poses18.json").read_bytes()
    code, _, err = cli(capsys, "poses", sample, "--name", "poses18", "--count", "5")
    assert code == 2 and "exists already" in _one_line(err)
    assert (sample / "poses" / "poses18.json").read_bytes() == before
    assert cli(capsys, "poses", sample, "--name", "fresh", "--count", "5")[0] == 0


def test_a_pose_set_name_cannot_reach_another_file(capsys, sample):
    before = (sample / "annotations" / "keyer.json").read_bytes()
    code, _, err = cli(capsys, "poses", sample, "--name", "../annotations/keyer")
    assert code == 2 and "no folders" in _one_line(err)
    assert (sample / "annotations" / "keyer.json").read_bytes() == before


@pytest.mark.parametrize("args, what", [
    (["export", "{s}", "-o", "{s}/session.toml"], "session's own session.toml"),
    (["export", "{s}", "-o", "{s}/hr.sdf"], "session's own hr.sdf"),
    (["export", "{s}", "-o", "{s}/poses/poses18.json"], "poses/ folder"),
    (["export", "{s}", "-o", "{t}/missing/out.csv"], "does not exist"),
    (["export", "{s}", "-o", "{t}"], "a folder is there"),
    (["agree", "{s}", "-o", "{s}"], "holds the session"),
    (["agree", "{s}", "-o", "{s}/annotations"], "annotations/ folder"),
    (["agree", "{s}", "-o", "{t}/mine"], "a folder of other files (no agreement.json)"),
    (["train", "{s}/work.csv", "-o", "{t}/mine"], "a folder of other files (no manifest.json)"),
    (["train", "{s}/work.csv", "-o", "{s}"], "holds the session"),
    (["predict", "{bvh}", "--age", "30", "--sex", "m", "--height", "1.8", "--weight", "80",
      "--training-level", "5", "-o", "{s}/work.csv"], "session's own work.csv"),
    (["predict", "{bvh}", "--age", "30", "--sex", "m", "--height", "1.8", "--weight", "80",
      "--training-level", "5", "-o", "{s}/hr.sdf"], "writes .csv or .json"),
    (["predict", "{bvh}", "--age", "30", "--sex", "m", "--height", "1.8", "--weight", "80",
      "--training-level", "5", "-o", "{s}/session.json"], None),
    (["onnx", "-o", "{s}/video.mp4"], "writes .onnx"),
    (["head", "-o", "{s}/video.mp4"], "writes .png"),
    (["motion", "{bvh}", "--height", "1.8", "--weight", "80", "--sex", "m", "-o", "{bvhcsv}"],
     "input of this command"),
    (["motion", "{bvh}", "--height", "1.8", "--weight", "80", "--sex", "m", "-o",
      "{s}/work.csv"], "session's own work.csv"),
    (["annotate", "{s}", "--screenshot", "{s}/video.mp4"], "writes .png"),
])
def test_every_output_is_guarded(capsys, sample, tmp_path, args, what):
    bvh = tmp_path / "walk.bvh"
    shutil.copy(shared("motion/cmu-12_01-walk.bvh"), bvh)
    csv_named_like_bvh = tmp_path / "walk.csv"
    shutil.copy(bvh, csv_named_like_bvh)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.docx").write_bytes(b"a user's own file")
    fill = {"s": sample, "t": tmp_path, "bvh": bvh, "bvhcsv": csv_named_like_bvh}
    if "{bvhcsv}" in args:          # an input that is the output: give it as the motion
        args = [a.replace("{bvh}", "{bvhcsv}") for a in args]
    argv = [a.format(**fill) for a in args]
    owned = {p: p.stat().st_mtime_ns for p in sample.rglob("*") if p.is_file()}
    code, out, err = cli(capsys, *argv)
    if what is None:   # a new file beside the session's files is fine
        assert code == 0, err
        return
    assert code == 2, (out, err)
    assert what in _one_line(err)
    assert all(p.stat().st_mtime_ns == t for p, t in owned.items())


# -- numbers --------------------------------------------------------------------

@pytest.mark.parametrize("option, value, allowed", [
    ("--height", "nan", "a height in m"), ("--height", "1e9", "a height in m"),
    ("--weight", "inf", "15 to 300 kg"), ("--weight", "-3", "15 to 300 kg"),
    ("--age", "nan", "5 to 110 years"), ("--training-level", "11", "0 to 10"),
    ("--training-level", "-inf", "0 to 10"), ("--rcn0", "nan", "0 to 1"),
    ("--expressivity", "nan,1,1,1", "0 to 5"), ("--load", "left=nan", "0 to 200 kg"),
])
def test_every_number_is_finite_and_in_range(capsys, tmp_path, option, value, allowed):
    args = {"--age": "30", "--sex": "m", "--height": "1.8", "--weight": "80",
            "--training-level": "5"}
    args[option] = value
    argv = ["predict", str(shared("motion/cmu-12_01-walk.bvh")), "-o", str(tmp_path / "c.csv")]
    for k, v in args.items():
        argv += [k, v]
    code, _, err = cli(capsys, *argv)
    line = _one_line(err)
    assert code == 2 and allowed in line and option in line, line
    assert not (tmp_path / "c.csv").exists()


@pytest.mark.parametrize("argv, allowed", [
    (["motion", "{bvh}", "--height", "1.8", "--weight", "80", "--sex", "m", "--step", "nan"],
     "0.01 to 600 s"),
    (["motion", "{bvh}", "--height", "1.8", "--weight", "80", "--sex", "m", "--step", "0"],
     "0.01 to 600 s"),
    (["sync", "{s}", "--beep-hz", "nan"], "100 to 20000 Hz"),
    (["sync", "{s}", "--window", "5", "inf"], "0 to 86400 s"),
    (["export", "{s}", "-o", "{t}/x.csv", "--rate", "nan"], "0.01 to 1000"),
    (["export", "{s}", "-o", "{t}/x.csv", "--rate", "-2"], "0.01 to 1000"),
    (["head", "--turn", "inf", "-o", "{t}/h.png"], "-360 to 360"),
    (["annotate", "{s}", "--quit-after", "nan"], "0 to 86400 s"),
])
def test_numbers_of_other_commands(capsys, sample, tmp_path, argv, allowed):
    fill = {"s": sample, "t": tmp_path, "bvh": shared("motion/cmu-12_01-walk.bvh")}
    code, _, err = cli(capsys, *[a.format(**fill) for a in argv])
    assert code == 2 and allowed in _one_line(err)


# -- errors that are never a traceback --------------------------------------------

def test_an_internal_error_is_one_line_and_a_crash_report(capsys, sample, monkeypatch, tmp_path):
    import exertion.cli.session as commands

    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))

    def broken(folder):
        return {}["participant"]        # a bug: KeyError
    monkeypatch.setattr(commands, "session_info", broken)
    code, _, err = cli(capsys, "info", sample)
    line = _one_line(err)
    assert code == 1 and line.startswith("internal error: KeyError: 'participant' (details in ")
    report = next((tmp_path / "state" / "exertion" / "crashes").glob("crash-*.txt"))
    text = report.read_text()
    assert "exertion 0.1.0" in text and "command: exertion info" in text
    assert "Traceback" in text and "broken" in text
    with pytest.raises(KeyError):
        main(["--debug", "info", str(sample)])


def test_qt_that_cannot_open_a_window_is_one_line(tmp_path):
    import os
    import subprocess
    import sys

    env = {**os.environ, "DISPLAY": ":987"}
    env.pop("QT_QPA_PLATFORM", None)
    d = tmp_path / "s"
    shutil.copytree(SAMPLES / "strength", d)
    r = subprocess.run([sys.executable, "-m", "exertion", "annotate", str(d), "--quit-after",
                        "1"], capture_output=True, text=True, env=env, timeout=120)
    line = _one_line(r.stderr)
    assert r.returncode == 1 and line.startswith("error: Qt cannot open a window on display "
                                                 ":987: ")
    assert "apt-get install" in line or "no X server answers" in line


def test_a_real_session_named_like_a_sample_is_not_called_generated(capsys, tmp_path):
    d = tmp_path / "cardio"
    shutil.copytree(SAMPLES / "cardio", d)
    toml = (d / "session.toml").read_text().replace("generated = true\n", "")
    (d / "session.toml").write_text(toml)
    assert cli(capsys, "export", d, "-o", tmp_path / "t.parquet", "--rate", "1")[0] == 0
    code, _, err = cli(capsys, "train", tmp_path / "t.parquet", "-o", tmp_path / "m",
                       "--max-rows", "150", "--channels", "brows")
    assert code == 0, err
    man = json.loads((tmp_path / "m" / "manifest.json").read_text())
    assert man["provenance"]["sessions"] == ["cardio"]
    assert man["provenance"]["generated_data"] is False


# -- keys and the journal ------------------------------------------------------------

@pytest.fixture()
def keyed(sample):
    s = load_session(sample)
    return s


def _kill(store):
    """What a killed process leaves: the journal and the lock file open."""
    store.journal.close()
    store.lock._file.close()


def test_keys_never_move_before_zero_or_out_of_range(keyed):
    store = AnnotationStore.open(keyed, "mia", frame_rate=30)
    ed = store.editor
    ed.set_key("brows", 0.5, 0.4)
    ed.set_key("brows", 1.0, 0.6)
    ed.move_keys("brows", [0.5, 1.0], dt=-2.0, dv=0.7)
    tr = store.annotation.tracks["brows"]
    assert tr.times.tolist() == [0.0, 0.5] and tr.values.tolist() == [1.0, 1.0]
    ed.set_key("mouth_open", -3.0, 2.0)
    assert store.annotation.tracks["mouth_open"].times.tolist() == [0.0]
    assert store.annotation.tracks["mouth_open"].values.tolist() == [1.0]
    store.close()


def _journal_with_edits(keyed, n=6):
    store = AnnotationStore.open(keyed, "mia", frame_rate=30, autosave_s=1e9)
    for i in range(n):
        store.editor.set_key("brows", 1 + i, 0.1 * (i + 1))
    _kill(store)
    return store.journal_path


def test_a_bad_journal_header_keeps_every_unsaved_edit(keyed):
    path = _journal_with_edits(keyed)
    lines = path.read_bytes().split(b"\n")
    path.write_bytes(b"\n".join([b"garbage header"] + lines[1:]))
    again = AnnotationStore.open(keyed, "mia", frame_rate=30)
    assert again.annotation.tracks["brows"].times.tolist() == [1, 2, 3, 4, 5, 6]
    msgs = " ".join(again.recovery.messages())
    assert "recovered 6 unsaved edits" in msgs and "line 1 is not an exertion journal" in msgs
    kept = list(path.parent.glob("mia.journal.damaged-*"))
    assert len(kept) == 1 and kept[0].read_bytes().startswith(b"garbage header")
    again.close()


def test_a_bad_line_in_the_middle_drops_only_itself(keyed):
    path = _journal_with_edits(keyed)
    lines = path.read_bytes().split(b"\n")
    lines[3] = lines[3][:20] + b"X" + lines[3][21:]      # entry 3's checksum fails
    path.write_bytes(b"\n".join(lines))
    again = AnnotationStore.open(keyed, "mia", frame_rate=30)
    assert again.annotation.tracks["brows"].times.tolist() == [1, 2, 4, 5, 6]
    assert any("line 4 is damaged" in m for m in again.recovery.messages())
    again.close()


def test_journal_entries_that_do_not_fit_are_skipped_and_named(keyed):
    path = _journal_with_edits(keyed, n=2)
    lines = path.read_bytes().rstrip(b"\n").split(b"\n")
    import zlib

    def entry(seq, changes):
        body = json.dumps({"seq": seq, "op": "do", "changes": changes},
                          separators=(",", ":")).encode()
        return b"%08x " % zlib.crc32(body) + body
    bad = [
        entry(3, [{"kind": "keys", "channel": "nose", "removed": [[], []], "added": [[9], [1]]}]),
        entry(4, [{"kind": "keys", "channel": "brows", "removed": [[], []],
                   "added": [[1.0], [0.3]]}]),                     # a key already there
        entry(5, [{"kind": "keys", "channel": "brows", "removed": [[], []],
                   "added": [[-0.5], [0.3]]}]),                    # before 0 s
        entry(6, [{"kind": "keys", "channel": "brows", "removed": [[], []],
                   "added": [[7.0], [1.5]]}]),                     # out of range
        entry(7, [{"kind": "keys", "channel": "brows", "removed": [[], []],
                   "added": [[8.0], [0.25]]}]),                    # fine
    ]
    path.write_bytes(b"\n".join(lines + bad) + b"\n")
    again = AnnotationStore.open(keyed, "mia", frame_rate=30)
    tr = again.annotation.tracks["brows"]
    assert tr.times.tolist() == [1.0, 2.0, 8.0]
    assert len(again.recovery.skipped) == 4
    reasons = " ".join(again.recovery.skipped)
    for why in ("unknown channel 'nose'", "already exists", "before the video's start",
                "outside 0-1"):
        assert why in reasons
    again.close()


def _open_elsewhere(session_folder):
    """Try to open the keying from another process: its one line, or 'opened'."""
    import subprocess
    import sys

    code = ("import sys\nfrom exertion.io.session_file import load_session\n"
            "from exertion.io.store import AnnotationStore\nfrom exertion.errors import "
            "LockedError\ntry:\n    AnnotationStore.open(load_session(sys.argv[1]), 'mia')"
            ".close()\n    print('opened')\nexcept LockedError as e:\n    print(e)\n")
    return subprocess.run([sys.executable, "-c", code, str(session_folder)],
                          capture_output=True, text=True, timeout=120).stdout.strip()


def test_a_lock_file_deleted_while_held_is_taken_again(keyed):
    store = AnnotationStore.open(keyed, "mia", frame_rate=30)
    store.lock.path.unlink()
    assert "whose lock file was deleted" in _open_elsewhere(keyed.folder)
    store.lock._checked = 0.0
    store.editor.set_key("brows", 1.0, 0.5)       # the next edit notices and re-takes it
    assert store.lock.path.exists()
    assert "was deleted while held; it was re-created" in store.lock_note
    assert "is open in another exertion" in _open_elsewhere(keyed.folder)
    store.close()
    assert _open_elsewhere(keyed.folder) == "opened"
    assert AnnotationStore.open(keyed, "mia", frame_rate=30).annotation.tracks[
        "brows"].times.tolist() == [1.0]


def test_info_check_and_export_see_unsaved_journal_edits(capsys, keyed, tmp_path):
    store = AnnotationStore.open(keyed, "keyer", frame_rate=30, autosave_s=1e9)
    n0 = store.annotation.tracks["brows"].times.size
    for i in range(3):
        store.editor.set_key("brows", 170.0 + i, 0.9)
    _kill(store)
    keys = current_keys(keyed, "keyer", 30)
    assert keys.journal_edits == 3 and len(keys.annotation.tracks["brows"]) >= n0
    assert keys.annotation.tracks["brows"].sample(np.array([170.0, 171, 172])).tolist() == \
        [0.9] * 3
    code, out, err = cli(capsys, "info", keyed.folder)
    assert code == 0 and "3 edits in the journal not yet saved (included)" in out
    code, out, err = cli(capsys, "check", keyed.folder)
    assert code == 0 and "keyer.json: 3 edits in the journal not yet saved" in err
    code, out, err = cli(capsys, "export", keyed.folder, "-o", tmp_path / "t.csv",
                         "--rate", "video", "--annotator", "keyer")
    assert code == 0 and "3 edits in the journal not yet saved: included" in err
    import pandas as pd

    t = pd.read_csv(tmp_path / "t.csv")
    late = t[t.video_time_s >= 170.0]
    assert np.allclose(late.brows.iloc[:3 * 30:30], 0.9)


def _with_camera_and_avatar(d):
    """A session with a second camera and a remembered .gltf avatar."""
    shutil.copy(d / "video.mp4", d / "side.mp4")
    (d / "avatars").mkdir()
    (d / "avatars" / "me.gltf").write_text(json.dumps({
        "asset": {"version": "2.0"}, "images": [{"uri": "skin%20tex.png"}],
        "buffers": [{"uri": "me.bin", "byteLength": 4}]}))
    text = (d / "session.toml").read_text()
    text = text.replace("[media]", '[media]\n', 1)
    text += '\n[[media.cameras]]\nname = "side"\nfile = "side.mp4"\n' \
            '\n[avatar]\nhead = "avatars/me.gltf"\n'
    (d / "session.toml").write_text(text)
    assert load_session(d).cameras[0].file == d / "side.mp4"
    return d


@pytest.mark.parametrize("target", ["side.mp4", "avatars/me.gltf", "avatars/skin tex.png",
                                    "avatars/me.bin"])
def test_outputs_never_land_on_cameras_avatars_or_their_textures(capsys, sample, target):
    from exertion.io.guard import check_output

    d = _with_camera_and_avatar(sample)
    with pytest.raises(Exception) as e:
        check_output(d / target)
    assert "the session's own" in str(e.value), e.value


def test_preview_render_onto_a_camera_is_refused_and_anim_onto_the_avatar(capsys, sample):
    d = _with_camera_and_avatar(sample)
    bvh = shared("motion/cmu-01_01-jumps.bvh")
    before = (d / "side.mp4").read_bytes()
    code, _, err = cli(capsys, "preview", bvh, "--age", "30", "--sex", "f", "--height", "1.7",
                       "--weight", "60", "--training-level", "5", "--render", d / "side.mp4")
    assert code == 2 and "the session's own side.mp4" in _one_line(err)
    assert (d / "side.mp4").read_bytes() == before
    code, _, err = cli(capsys, "anim", d, "--annotator", "keyer", "-o", d / "avatars" / "me.gltf")
    assert code == 2 and "the session's own me.gltf" in _one_line(err)


def test_a_studys_own_file_is_never_an_output(capsys, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "study"
    r = subprocess.run([sys.executable, "-m", "exertion.samples.study", str(out),
                        "--participants", "1"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    before = (out / "study.toml").read_bytes()
    code, _, err = cli(capsys, "export", "--study", out, "-o", out / "study.toml")
    assert code == 2 and "the study's own study.toml" in _one_line(err)
    assert (out / "study.toml").read_bytes() == before
    code, _, err = cli(capsys, "agree", "--study", out, "-o", out)
    assert code == 2 and "holds the study" in _one_line(err)


def test_a_killed_preview_render_leaves_the_old_video_whole(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    import av

    bvh = shared("motion/cmu-01_01-jumps.bvh")
    target = tmp_path / "take.mp4"
    shutil.copy(SAMPLES / "cardio" / "video.mp4", target)
    before = target.read_bytes()
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    p = subprocess.Popen([sys.executable, "-m", "exertion", "preview", str(bvh), "--age", "30",
                          "--sex", "f", "--height", "1.7", "--weight", "60",
                          "--training-level", "5", "--render", str(target)], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + 120
    while time.monotonic() < end and not list(tmp_path.glob(".take.mp4.*.tmp")):
        time.sleep(0.1)                              # rendering has begun
    time.sleep(1.0)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert target.read_bytes() == before             # the old video, whole
    with av.open(str(target)) as c:
        assert c.streams.video[0].frames > 0
