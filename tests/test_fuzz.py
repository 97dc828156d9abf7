"""Property-based fuzzing of every reader (hypothesis): mutated real and
generated files -> a result or one of the project's own errors, never
another exception. Bounded by examples (derandomized: CI runs the same
cases every time), not by time.
"""

import io
import json
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exertion.errors import ExertionError
from exertion.io.annotation_file import read_annotation
from exertion.io.bvh import read_bvh
from exertion.io.hr import read_hr_log
from exertion.io.journal import read_journal
from exertion.io.session_file import load_session
from exertion.io.store import AnnotationStore, current_keys
from exertion.io.worklog import read_work_log
from exertion.trainer.biomech import energies
from exertion.trainer.modelfile import load_model
from exertion.trainer.predict import default_model_path
from conftest import SAMPLES, SHARED
from fitfile import write_fit
from helpers import VALID, make_session

EXAMPLES = 300
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=list(HealthCheck))

WEIRD = [b"nan", b"NaN", b"inf", b"-inf", b"1e300", b"-1e300", b"-1", b"0", b"", b"1e-300",
         b"99999999999999999999999", b"\x00", b"\xff\xfe", b'"', b"{", b"}", b"[", b"]", b"=",
         b";", b",", b"\r\n", b"\n\n", b"End Site", b"CHANNELS 3", b"JOINT x", b"MOTION",
         b"Frames: -5", b"Frame Time: 0", b"[HEADER]", b"[POINTS]", b"T6LOG", b"<HR>",
         b"</Sample>", b"true", b"null", b"\"a\"" * 3, b"x" * 200_000]
NUMBER = re.compile(rb"-?\d+(\.\d+)?(e-?\d+)?")


@st.composite
def mutated(draw, seed: bytes):
    """A seed file with a few damages: bits flipped, cut short, bytes cut out,
    weird tokens put in, numbers replaced, lines doubled."""
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, 5))):
        op = draw(st.sampled_from(["flip", "cut", "insert", "delete", "number", "dup", "swap"]))
        n = len(data)
        i = draw(st.integers(0, max(n - 1, 0)))
        if op == "flip" and n:
            data[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "cut":
            del data[i:]
        elif op == "insert":
            data[i:i] = draw(st.sampled_from(WEIRD))
        elif op == "delete":
            del data[i:i + draw(st.integers(1, 64))]
        elif op == "number":
            nums = list(NUMBER.finditer(bytes(data)))
            if nums:
                m = nums[draw(st.integers(0, len(nums) - 1))]
                data[m.start():m.end()] = draw(st.sampled_from(WEIRD[:12]))
        elif op == "dup":
            lines = bytes(data).split(b"\n")
            k = draw(st.integers(0, len(lines) - 1))
            lines.insert(k, lines[k])
            data = bytearray(b"\n".join(lines))
        elif op == "swap":
            lines = bytes(data).split(b"\n")
            if len(lines) > 2:
                a, b = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
                lines[a], lines[b] = lines[b], lines[a]
                data = bytearray(b"\n".join(lines))
    return bytes(data)


def _only_ours(fn, *args):
    """Run a reader; only the project's own errors may come out."""
    try:
        return fn(*args)
    except ExertionError as e:
        assert str(e).strip(), "an error needs a message"
        return None


def _file(data: bytes, name: str) -> Path:
    d = Path(tempfile.mkdtemp(prefix="fuzz-"))
    p = d / name
    p.write_bytes(data)
    return p


# -- seeds ----------------------------------------------------------------

def _shared(rel, limit=None):
    """A shared file's first ``limit`` bytes (None when the shared data are absent)."""
    p = SHARED / rel
    return p.read_bytes()[:limit] if p.exists() else None


def _table_seed():
    rows = "Heure;Temps;FC;Ventilation;Fréquence respiratoire\n" + "".join(
        f"16-12-09 15:15;00:00:{i:02d},0;{100 + i};{20 + i},5;{18 + i % 3}\n" for i in range(40))
    return rows.encode("cp1252")


def _sml_seed():
    samples = "".join(f"<Sample><Time>{i}</Time><HR>{1.5 + i / 100:.3f}</HR></Sample>"
                      for i in range(40))
    return (f"<sml><DeviceLog><Header><DateTime>2020-01-01T10:00:00</DateTime></Header>"
            f"<Samples>{samples}</Samples><R-R><Data>800 810 790 805</Data></R-R>"
            f"</DeviceLog></sml>").encode()


def _movescount_seed():
    return ("<MovesCount><Moves><Move><Header><SampleInterval>2</SampleInterval>"
            "<StartTime>2020-01-01T10:00:00</StartTime></Header><Samples><HR>"
            + " ".join(str(90 + i % 20) for i in range(60)) + "</HR></Samples></Move></Moves>"
            "</MovesCount>").encode()


def _fit_seed():
    p = Path(tempfile.mkdtemp()) / "s.fit"
    return write_fit(p, [100 + i % 9 for i in range(60)], rr_s=np.full(50, 0.6))


HR_SEEDS = {
    "sdf": lambda: _shared("hr/suunto-t6-rr-stops.sdf", 20000),
    "hrm": lambda: _shared("hr/polar-rs800-rr.hrm", 8000),
    "tcx": lambda: _shared("hr/garmin-run.tcx", 30000),
    "fit": _fit_seed,
    "garmin.fit": lambda: _shared("hr/garmin-fenix-5-run.fit"),
    "csv": _table_seed,
    "sml": _sml_seed,
    "xml": _movescount_seed,
}


@pytest.mark.parametrize("kind", sorted(HR_SEEDS))
def test_heart_rate_readers_raise_only_their_own_errors(kind):
    seed = HR_SEEDS[kind]()
    if seed is None:
        pytest.skip("shared data not present")
    name = "log." + kind.split(".")[-1]

    @FUZZ
    @given(mutated(seed))
    def run(data):
        p = _file(data, name)
        log = _only_ours(read_hr_log, p)
        if log is not None:
            v = log.hr.values
            assert len(v) and np.all(np.isfinite(v)) and v.min() >= 20 and v.max() <= 260
            json.dumps(log.summary(), allow_nan=False, default=str)
        shutil.rmtree(p.parent)
    run()


def _bvh_seed():
    import test_motion

    d = Path(tempfile.mkdtemp())
    root = np.zeros((40, 3))
    root[:, 2] = np.arange(40) * 0.1
    return test_motion.write_bvh(d / "seed.bvh", root).read_bytes()


def _motion_checked(data: bytes, must_read: bool) -> None:
    """Read a BVH and compute its energies: only our errors, finite values."""
    p = _file(data, "m.bvh")
    m = read_bvh(p) if must_read else _only_ours(read_bvh, p)
    e = _only_ours(energies, m, 1.75, 70, "male") if m is not None else None
    if e is not None:
        assert all(np.all(np.isfinite(v)) for v in e.pe.values())
        assert np.all(np.isfinite(e.com))
    shutil.rmtree(p.parent)


@st.composite
def finite_frames(draw, seed: bytes):
    """The seed BVH with frame values replaced by finite numbers of any size
    (the hierarchy kept): exercises the mapping and the kinematics."""
    head, _, rest = seed.partition(b"Frame Time:")
    t_line, _, rows = rest.partition(b"\n")
    lines = rows.split(b"\n")
    for _ in range(draw(st.integers(1, 8))):
        k = draw(st.integers(0, max(len(lines) - 2, 0)))
        vals = lines[k].split()
        if vals:
            j = draw(st.integers(0, len(vals) - 1))
            vals[j] = repr(draw(st.floats(-1e5, 1e5, allow_nan=False))).encode()
            lines[k] = b" ".join(vals)
    return head + b"Frame Time:" + t_line + b"\n" + b"\n".join(lines)


@pytest.mark.parametrize("damage, must_read", [
    (mutated, False),          # any damage: the reader and the mapping raise only ours
    (finite_frames, True),     # any finite motion: it reads, and the kinematics stay finite
], ids=["mutated", "finite-frames"])
def test_bvh_reader_mapping_and_kinematics(damage, must_read):
    @FUZZ
    @given(damage(_bvh_seed()))
    def run(data):
        _motion_checked(data, must_read)
    run()


def _corpus():
    files = sorted(p for p in SHARED.rglob("*") if p.is_file() and p.suffix.lower() in (
        ".bvh", ".sdf", ".hrm", ".fit", ".tcx", ".glb", ".gltf")) if SHARED.exists() else []
    return files


@pytest.mark.parametrize("path", _corpus(), ids=lambda p: p.name)
def test_every_shared_file_cut_short_reads_or_says_why(path):
    """Each real file truncated at 40 points: its reader gives a result or
    one clear error, never another exception."""
    from exertion.viewer.load import open_head

    reader = {".bvh": read_bvh, ".glb": open_head, ".gltf": open_head}.get(path.suffix.lower(),
                                                                        read_hr_log)
    data = path.read_bytes()
    d = Path(tempfile.mkdtemp())
    try:
        if path.suffix.lower() == ".gltf":   # its buffers and images come along
            for other in path.parent.iterdir():
                shutil.copy(other, d / other.name)
        for cut in np.unique(np.linspace(0, len(data) - 1, 40).astype(int)):
            p = d / path.name
            p.write_bytes(data[:cut])
            _only_ours(reader, p)
    finally:
        shutil.rmtree(d)


def test_session_toml_reader_raises_only_its_own_errors():
    seed = VALID.encode()

    @FUZZ
    @given(mutated(seed))
    def run(data):
        d = Path(tempfile.mkdtemp())
        folder = make_session(d / "s")
        (folder / "session.toml").write_bytes(data)
        _only_ours(load_session, folder)
        shutil.rmtree(d)
    run()


def _keyed_session(d: Path):
    folder = make_session(d / "s")
    s = load_session(folder)
    store = AnnotationStore.open(s, "zoe", frame_rate=30, autosave_s=1e9)
    for i in range(8):
        store.editor.set_key("brows", i / 3, 0.1 * i)
        store.editor.set_key("mouth_open", i / 5, 0.05 * i)
    store.save()
    store.editor.move_keys("brows", [1.0], 0.5, 0.1)
    store.editor.delete_key_at("mouth_open", 0.2)
    store.editor.undo()
    store.journal.close()
    store.lock._file.close()    # as a killed process leaves them
    return folder


def test_annotation_reader_raises_only_its_own_errors():
    d = Path(tempfile.mkdtemp())
    folder = _keyed_session(d)
    seed = (folder / "annotations" / "zoe.json").read_bytes()

    @FUZZ
    @given(mutated(seed))
    def run(data):
        p = _file(data, "zoe.json")
        _only_ours(read_annotation, p)
        shutil.rmtree(p.parent)
    run()


def test_journal_replay_raises_only_its_own_errors_and_keeps_what_it_can():
    d = Path(tempfile.mkdtemp())
    folder = _keyed_session(d)
    seed = (folder / "annotations" / "zoe.journal").read_bytes()
    assert seed.count(b"\n") == 4     # header + 3 entries

    @FUZZ
    @given(mutated(seed))
    def run(data):
        work = Path(tempfile.mkdtemp())
        f = shutil.copytree(folder, work / "s")
        (f / "annotations" / "zoe.journal").write_bytes(data)
        (f / "annotations" / ".zoe.lock").unlink(missing_ok=True)
        read_journal(f / "annotations" / "zoe.journal")      # never raises
        s = load_session(f)
        keys = _only_ours(current_keys, s, "zoe", 30)
        store = _only_ours(AnnotationStore.open, s, "zoe")
        if store is not None:
            a = store.annotation
            for tr in a.tracks.values():
                assert np.all(tr.times >= 0) and np.all((tr.values >= 0) & (tr.values <= 1))
            assert keys is None or keys.annotation.key_counts() == a.key_counts()
            store.close()
        shutil.rmtree(work)
    run()


def test_work_log_reader_raises_only_its_own_errors():
    seed = (SAMPLES / "cardio" / "work.csv").read_bytes()[:4000]

    @FUZZ
    @given(mutated(seed))
    def run(data):
        p = _file(data, "work.csv")
        wl = _only_ours(read_work_log, p)
        if wl is not None:
            assert np.all(np.isfinite(wl.power_at(np.array([0.5, 10.0]))) |
                          np.isnan(wl.power_at(np.array([0.5, 10.0]))))
        shutil.rmtree(p.parent)
    run()


# -- model folders: the manifest and the arrays, checksums kept right --------

def _model_folder(d: Path, manifest: dict, arrays: dict) -> Path:
    import hashlib

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    data = buf.getvalue()
    d.mkdir(parents=True, exist_ok=True)
    (d / "arrays.npz").write_bytes(data)
    if isinstance(manifest, dict) and isinstance(manifest.get("arrays"), dict):
        manifest["arrays"]["sha256"] = hashlib.sha256(data).hexdigest()
    (d / "manifest.json").write_text(json.dumps(manifest))
    return d


def _default():
    src = default_model_path()
    manifest = json.loads((src / "manifest.json").read_text())
    with np.load(src / "arrays.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return manifest, arrays


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                max_size=4), max_leaves=8)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:3]):
            yield from _paths(v, prefix + (i,))


def test_model_manifest_fields_are_checked():
    manifest, arrays = _default()
    paths = [p for p in _paths(manifest) if p and p[0] not in ("evaluation", "provenance")]

    @FUZZ
    @given(st.lists(st.tuples(st.sampled_from(paths), json_values), min_size=1, max_size=3))
    def run(changes):
        m = json.loads(json.dumps(manifest))
        for path, value in changes:
            node = m
            try:
                for k in path[:-1]:
                    node = node[k]
                node[path[-1]] = value
            except (KeyError, IndexError, TypeError):
                continue
        d = Path(tempfile.mkdtemp())
        model = _only_ours(load_model, _model_folder(d / "m", json.loads(json.dumps(
            m, allow_nan=True)), arrays))
        if model is not None:
            X = np.array([[10.0, 10.0, 0.3, 5.0], [50.0, 50.0, 0.8, 40.0]])[:, :len(model.inputs)]
            if X.shape[1] == len(model.inputs):
                out = model.predict(X)
                assert all(np.all(np.isfinite(v)) for v in out.values())
        shutil.rmtree(d)
    run()


def test_model_arrays_are_checked():
    manifest, arrays = _default()
    names = sorted(arrays)
    damage = st.sampled_from(["nan", "inf", "zero", "transpose", "shorter", "strings", "drop",
                              "empty", "3d", "int"])

    @FUZZ
    @given(st.lists(st.tuples(st.sampled_from(names), damage), min_size=1, max_size=3))
    def run(changes):
        a = {k: v.copy() for k, v in arrays.items()}
        for name, how in changes:
            v = a.get(name)
            if v is None or (v.size == 0 and how in ("nan", "inf")) or \
                    (v.dtype.kind == "U" and how in ("nan", "inf", "int")):
                continue
            if how == "nan":
                v = v.astype(float)
                v.flat[0] = np.nan
            elif how == "inf":
                v = v.astype(float)
                v.flat[-1] = np.inf
            elif how == "zero":
                v = np.zeros_like(v)
            elif how == "transpose":
                v = v.T.copy()
            elif how == "shorter":
                v = v[:-1]
            elif how == "strings":
                v = np.array(["x"] * v.size)
            elif how == "drop":
                del a[name]
                continue
            elif how == "empty":
                v = v[:0]
            elif how == "3d":
                v = v.reshape((1,) + v.shape)
            elif how == "int":
                v = v.astype(np.int64)
            a[name] = v
        d = Path(tempfile.mkdtemp())
        model = _only_ours(load_model, _model_folder(d / "m", json.loads(json.dumps(manifest)),
                                                     a))
        if model is not None:
            out = model.predict(np.array([[10.0, 10.0, 0.3, 5.0]]))
            assert all(np.all(np.isfinite(v)) for v in out.values())
        shutil.rmtree(d)
    run()


def test_malformed_model_folders_are_refused_by_name(tmp_path):
    manifest, arrays = _default()
    cases = {
        "a list": ([manifest], arrays, "not a JSON object"),
        "no channels": ({**manifest, "channels": {}}, arrays, "channels: expected at least one"),
        "negative version": ({**manifest, "version": -1}, arrays, "version -1"),
        "zero scale": (manifest, {**arrays, "mouth_open.scale": np.zeros(4)},
                       "mouth_open.scale has a zero"),
        "NaN support": (manifest, {**arrays, "brows.support": arrays["brows.support"] * np.nan},
                        "brows.support holds NaN"),
        "wrong shape": (manifest, {**arrays, "brows.dual": arrays["brows.dual"][:-1]},
                        "brows.dual has shape"),
        "strings": (manifest, {**arrays, "brows.mean": np.array(["a", "b", "c", "d"])},
                    "brows.mean holds <U1 values"),
    }
    from exertion.trainer.modelfile import ModelError

    for name, (m, a, message) in cases.items():
        folder = _model_folder(tmp_path / name.replace(" ", "_"), json.loads(json.dumps(m)), a)
        with pytest.raises(ModelError, match=re.escape(message)):
            load_model(folder)
    folder = _model_folder(tmp_path / "dir", json.loads(json.dumps(manifest)), arrays)
    (folder / "arrays.npz").unlink()
    (folder / "arrays.npz").mkdir()
    with pytest.raises(ModelError, match="arrays.npz: cannot read"):
        load_model(folder)


STUDY = b"""title = "t"
[[sessions]]
folder = "s"
[[annotators]]
name = "a"
[[assignments]]
session = "s"
annotator = "a"
kind = "keys"
"""


def test_study_reader_raises_only_its_own_errors():
    from exertion.io.study_file import load_study

    d = Path(tempfile.mkdtemp())
    make_session(d / "s")

    @FUZZ
    @given(mutated(STUDY))
    def run(data):
        (d / "study.toml").write_bytes(data)
        _only_ours(load_study, d)
    run()
    shutil.rmtree(d)


CURVES = b"""time_s,frame,mouth_stretch,mouth_open,eye_squint,brows,hr
0.0,0,0.1,0.2,0.3,0.4,80
0.008333333333333333,1,0.11,0.2,0.3,0.4,80
0.016666666666666666,2,0.12,0.21,0.3,0.41,81
0.025,3,0.13,0.22,0.31,0.42,81
"""


def test_curves_reader_raises_only_its_own_errors_and_returns_only_weights():
    import numpy as np

    from exertion.io.anim import read_curve_file

    d = Path(tempfile.mkdtemp())

    @FUZZ
    @given(mutated(CURVES), st.sampled_from([".csv", ".json"]))
    def run(data, suffix):
        p = d / f"c{suffix}"
        if suffix == ".json":
            rows = data.decode("utf-8", "replace").splitlines()
            names = rows[0].split(",") if rows else []
            cols = {n: [r.split(",")[i] if i < len(r.split(",")) else "" for r in rows[1:]]
                    for i, n in enumerate(names)}
            data = ('{"frames": {' + ",".join(
                f'"{n}": [{",".join(v or "null" for v in vs)}]' for n, vs in cols.items())
                + "}}").encode()
        p.write_bytes(data)
        got = _only_ours(read_curve_file, p)
        if got is not None:
            t, channels = got
            assert np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)
            for v in channels.values():
                assert np.all((v >= 0) & (v <= 1))
    run()
    shutil.rmtree(d)


def test_mapping_reader_raises_only_its_own_errors():
    from exertion.viewer.head import load_mapping
    from exertion.viewer.procedural import build_head

    head = build_head()
    seed = b"[channels]\nmouth_open = { " + head.target_names[0].encode() + b" = 1.0 }\n"
    d = Path(tempfile.mkdtemp())

    @FUZZ
    @given(mutated(seed))
    def run(data):
        (d / "m.toml").write_bytes(data)
        got = _only_ours(load_mapping, d / "m.toml", head)
        if got is not None:
            import math

            assert all(math.isfinite(w) for e in got.values() for _, w in e)
    run()
    shutil.rmtree(d)
