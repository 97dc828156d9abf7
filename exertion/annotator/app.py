"""Starting the annotator: session, lock, store, video, head, window.

Without a screen (no DISPLAY on Linux) the window opens offscreen, a
screenshot is saved and the program ends, so scripts and CI can run it.
"""

from __future__ import annotations

import gc
import getpass
import os
import re
import shutil
import sys
import time
from pathlib import Path

import platformdirs

from exertion.annotator import settings
from exertion.annotator.avatar import remember_avatar, session_head
from exertion.annotator.bindings import load_bindings
from exertion.annotator.platform import check_display
from exertion.annotator.window import AnnotatorWindow
from exertion.devices.manager import Devices
from exertion.errors import InputError
from exertion.io.annotation_file import check_annotator_name
from exertion.io.hr import read_hr_log
from exertion.io.poses import load_pose_set
from exertion.io.session_file import load_session
from exertion.io.store import AnnotationStore
from exertion.io.sync import sync_session
from exertion.io.video import VideoSource
from exertion.viewer.load import open_head


def default_annotator() -> str:
    name = settings.remembered_annotator()
    if name:
        return name
    try:
        user = getpass.getuser()
    except Exception:
        user = "annotator"
    return re.sub(r"[^A-Za-z0-9_.-]", "_", user) or "annotator"


def headless() -> bool:
    if os.environ.get("QT_QPA_PLATFORM"):
        return os.environ["QT_QPA_PLATFORM"] in ("offscreen", "minimal")
    return sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


SWITCH_INTERVAL_S = 0.001


def configure_process() -> None:
    """The process-wide settings the annotator needs, made where it starts
    (never on import): pyqtgraph draws without antialiasing (a software
    renderer pays dearly for it), and the interpreter lock changes hands
    every millisecond, because the decode and render workers run Python too
    and the UI thread must never wait long for it."""
    import pyqtgraph as pg

    pg.setConfigOptions(antialias=False)
    sys.setswitchinterval(SWITCH_INTERVAL_S)


SETTLE_AFTER_MS = 2000
SETTLE_POLL_MS = 250
SETTLE_GIVE_UP_S = 20.0


def settle_when_ready(window) -> None:
    """``settle_memory`` once the window has been up SETTLE_AFTER_MS and its
    workers have set up (the first avatar image and video frame shown): their
    imports and first renders make many objects, and left in the collector's
    sight a full collection over them, on whichever thread, stalled the UI
    60-90 ms while keying. Settles anyway after SETTLE_GIVE_UP_S."""
    import time

    from PySide6.QtCore import QTimer

    start = time.monotonic()

    def check():
        if window.closed:
            return
        if window.workers_ready() or time.monotonic() - start > SETTLE_GIVE_UP_S:
            settle_memory()
        else:
            QTimer.singleShot(SETTLE_POLL_MS, check)
    QTimer.singleShot(SETTLE_AFTER_MS, check)


def settle_memory() -> None:
    """Once the window is up, everything alive then (Qt's, numpy's and
    pyqtgraph's objects, the head: about 200,000) is moved out of the
    garbage collector's sight. A full collection over them took 50-90 ms on
    the UI thread, among the longest stalls while keying; what is made later
    is still collected. Opening another session lets them go again. No
    collection first: it would be that very stall (the few cycles already
    garbage stay, once)."""
    gc.freeze()


def build_window(session_dir, annotator: str, poses_name: str | None = None,
                 avatar_size: int = 384, autosave_s: float = 10.0, devices=None,
                 model: str | None = None, proposals: str | None = None, head=None,
                 fallback_head=None):
    """Open everything a keying session needs; returns (window, messages).
    ``head``: a Head to show; else the session's ``[avatar]``, else
    ``fallback_head``, else the built-in head."""
    configure_process()
    from PySide6.QtWidgets import QApplication

    from exertion.annotator.theme import apply_theme

    if QApplication.instance() is not None:
        apply_theme(QApplication.instance())
    check_annotator_name(annotator)
    keys_path = settings.keys_file()
    bindings = load_bindings(keys_path)       # a bad key file stops us before any lock is taken
    session = load_session(session_dir)
    if session.video is None:
        raise InputError(f"{session_dir}: session.toml has no [media] video to key against")
    video = VideoSource(session.video)
    messages = []
    if head is None:
        head, note = session_head(session, fallback_head)
        if note:
            messages.append(note)
    hr = None
    if session.hr_log is not None:
        try:
            hr = read_hr_log(session.hr_log, session.hr_format)
        except InputError as e:
            messages.append(f"heart-rate log not shown: {e}")
    poses = None
    if poses_name:
        poses = load_pose_set(session, poses_name)
        note = carry_over_ratings(session, poses_name, annotator, video.fps)
        if note:
            messages.append(note)
        if model:
            messages.append("model prediction not shown: blind mode shows nothing that "
                            "could steer a rating")
            model = None
    try:
        store = AnnotationStore.open(session, annotator, frame_rate=video.fps,
                                     autosave_s=autosave_s, pose_set=poses_name)
    except BaseException:
        video.close()
        raise
    messages += store.recovery.messages()
    if poses is not None:
        messages.append(f"Blind ratings of pose set {poses_name!r}: kept apart from your full "
                        f"keying (annotations/poses/{poses_name}/{annotator}.json). "
                        f"{len(poses)} poses; , and . go from pose to pose.")
    window = AnnotatorWindow(session, store, video, head, bindings,
                             keys_path=keys_path, hr_log=hr, avatar_size=avatar_size,
                             poses=poses, devices=devices)
    if model:
        messages.append(_attach_model(window, model))
    if poses is None and proposals != "none":
        note = _attach_proposals(window, session, proposals, annotator)
        if note:
            messages.append(note)
    for m in messages:
        window.show_banner(m)
    return window, messages


def carry_over_ratings(session, pose_set: str, annotator: str, fps) -> str | None:
    """Blind keys of ``pose_set`` made before ratings were kept apart, in a
    keying of their own (``annotations/<annotator>.json``, every key on a
    pose): copied to the ratings file on the first blind open, so rating
    goes on where it stopped. The old file stays as it was."""
    from exertion.io.annotation_file import write_annotation
    from exertion.io.poses import on_poses
    from exertion.io.ratings import rates
    from exertion.io.store import current_keys, keys_path

    target = keys_path(session, annotator, pose_set)
    if target.exists() or annotator not in session.annotators():
        return None
    ann = current_keys(session, annotator, fps).annotation
    times = [t for tr in ann.tracks.values() for t in tr.times]
    poses = load_pose_set(session, pose_set)
    if not times or not on_poses(times, poses).all() or not rates(ann, poses):
        return None
    target.parent.mkdir(parents=True, exist_ok=True)
    write_annotation(target, ann, 0)
    return (f"your earlier blind keys of {pose_set!r} (annotations/{annotator}.json) were "
            f"copied to {target.relative_to(session.folder).as_posix()}, where blind ratings "
            "are kept now")


def _attach_model(window, model: str) -> str:
    """Ghost curves from a model folder or the bundled default; a problem
    becomes a message, never a failure to open the session."""
    from exertion.trainer.modelfile import load_model  # the trainer: only with --model
    from exertion.trainer.predict import load_default_model

    try:
        m = load_default_model() if model == "default" else load_model(model)
        label = "the bundled model (trained on generated samples)" if model == "default" \
            else f"model {Path(model).name}"
        return window.set_model(m, label)
    except InputError as e:
        return f"model prediction not shown: {e}"


def _attach_proposals(window, session, name: str | None, annotator: str) -> str | None:
    """The named proposal layer; else the one calibrated on this annotator's
    keys (``assist-<annotator>``), else the most recently written one not
    calibrated on another's. Blind mode never shows any (they would tell
    the annotator what to key)."""
    from exertion.io.proposal_file import read_layer

    layers = session.proposal_layers()
    if name is None:
        others = {f"assist-{a}" for a in session.annotators() if a != annotator}
        mine = f"assist-{annotator}"
        layers_here = [n for n in layers if n not in others]
        if not layers_here:
            return None
        name = mine if mine in layers_here else max(
            layers_here, key=lambda n: session.annotation_path(n).stat().st_mtime)
    elif name not in layers:
        return (f"proposals not shown: no layer {name!r} in annotations/ "
                f"(layers: {', '.join(layers) or 'none'})")
    path = session.annotation_path(name)
    try:
        layer = read_layer(path, session.channels)
    except InputError as e:
        return f"proposals not shown: {e}"
    return window.set_proposals(layer, path)


def run(session_dir, annotator: str | None = None, poses_name: str | None = None,
        screenshot: str | None = None, quit_after: float | None = None,
        model: str | None = None, proposals: str | None = None,
        head_path: str | None = None) -> int:
    """Open the keying window on a session; ``head_path``: the avatar (a
    glTF/GLB head), else the built-in head."""
    offscreen = headless()
    if not offscreen:
        check_display()
    if offscreen:
        os.environ["QT_QPA_PLATFORM"] = "offscreen"
        os.environ.setdefault("QT_LOGGING_RULES", "qt.qpa.*=false")
        screenshot = screenshot or str(Path(session_dir) / "annotator-screenshot.png")
        quit_after = 3.0 if quit_after is None else quit_after
    from PySide6.QtCore import QTimer, qInstallMessageHandler
    from PySide6.QtWidgets import QApplication

    if offscreen:
        def quiet(mode, context, message):  # the offscreen plugin's notes are noise here
            if "propagateSizeHints" not in message:
                sys.stderr.write(message + "\n")
        qInstallMessageHandler(quiet)
    app = QApplication.instance() or QApplication(sys.argv[:1])
    app.setApplicationName("exertion")
    if annotator is None and settings.remembered_annotator() is None and not offscreen:
        from exertion.annotator.theme import apply_theme

        apply_theme(app)                     # the question looks like the window it opens
        annotator = ask_annotator()
        if annotator is None:
            sys.stderr.write("no name given: the session was not opened (exertion annotate "
                             "--annotator NAME names you)\n")
            return 1
    annotator = annotator or default_annotator()

    devices = Devices()
    devices.start()
    try:
        if head_path == "default":
            from exertion.viewer.load import default_head

            head = default_head()
        else:
            head = open_head(head_path) if head_path else None     # a bad file: one line
        window, messages = build_window(session_dir, annotator, poses_name, devices=devices,
                                        model=model, proposals=proposals, head=head)
    except BaseException:
        devices.stop()
        raise
    if head_path == "default":
        from exertion.annotator.avatar import forget_avatar

        messages.append(forget_avatar(window.session) or
                        "avatar: the built-in head, remembered for this session")
    elif head_path:
        messages.append(remember_avatar(window.session, head_path) or
                        f"avatar {Path(head_path).name}: remembered for this session")
    settings.remember_annotator(annotator)
    settings.remember_session(session_dir)
    current = {"window": window}

    def open_other(folder: str):
        """File > Open: this window closes (its edits saved), the other opens;
        a session that cannot open leaves this one open and says why."""
        old = current["window"]
        try:
            load_session(folder)
        except InputError as e:
            old.show_banner(f"cannot open {folder}: {e}")
            return
        app.setQuitOnLastWindowClosed(False)
        old_folder = old.session.folder
        old.close()
        gc.unfreeze()               # the old window's objects may go now
        for target in (folder, old_folder):
            devs = Devices()
            devs.start()
            try:
                # the other session's own avatar, else the one shown now
                new, msgs = build_window(target, annotator, devices=devs,
                                         fallback_head=old.head)
            except InputError as e:
                devs.stop()
                err = f"cannot open {folder}: {e}"
                continue
            new.open_session.connect(open_other)
            new.show()
            settle_when_ready(new)
            for m in msgs:
                new.show_banner(m)
            if target != folder:
                new.show_banner(err)
            else:
                settings.remember_session(folder)
            current["window"] = new
            break
        app.setQuitOnLastWindowClosed(True)

    window.open_session.connect(open_other)
    window.show()
    settle_when_ready(window)
    for m in messages:
        print(m)
    if quit_after is not None:
        def finish():
            if screenshot:
                save_png(window.grab(), screenshot)
                print(f"{'no screen: ' if offscreen else ''}saved a screenshot of the "
                      f"annotator to {screenshot}")
            window.close()
        deadline = time.monotonic() + quit_after

        def wait_for_pictures():
            if window.workers_ready() or time.monotonic() > deadline + 10:
                QTimer.singleShot(int(max(0.0, deadline - time.monotonic()) * 1000), finish)
            else:
                QTimer.singleShot(100, wait_for_pictures)
        QTimer.singleShot(100, wait_for_pictures)
    code = app.exec()
    current["window"].shutdown()
    return code


def ask_annotator(default: str = "") -> str | None:
    """On the first open, the annotator's name (remembered afterwards): asked,
    empty, never taken from the login. None if the user cancels (Cancel says
    it quits)."""
    from PySide6.QtWidgets import QInputDialog, QMessageBox

    while True:
        name, ok = QInputDialog.getText(
            None, "exertion: who is keying?",
            "Your name, as your keys will be stored (annotations/NAME.json).\n"
            "Cancel quits without opening the session.", text=default)
        if not ok:
            return None
        try:
            return check_annotator_name(name.strip())
        except InputError as e:
            default = name
            QMessageBox.warning(None, "exertion", str(e))


def save_png(pixmap, path) -> None:
    """A screenshot, written beside ``path`` and renamed over it when whole."""
    from exertion.io.atomic import atomic_output

    with atomic_output(path) as tmp:
        if not pixmap.save(str(tmp), "PNG"):
            raise InputError(f"{path}: the screenshot could not be written")


def demo_folder() -> Path:
    return Path(platformdirs.user_data_dir(settings.APP)) / "demo"


def bundled_samples() -> Path | None:
    here = Path(__file__).resolve().parents[2] / "sample_sessions"
    return here if here.is_dir() else None


def prepare_demo(name: str = "cardio") -> Path:
    """Copy a bundled sample session to the user's data folder (once), never
    writing into the installed package."""
    target = demo_folder() / name
    if (target / "session.toml").is_file():
        return target
    src = bundled_samples()
    target.parent.mkdir(parents=True, exist_ok=True)
    if src is not None and (src / name / "session.toml").is_file():
        tmp = target.with_name(f".{name}.copying")
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(src / name, tmp, ignore=shutil.ignore_patterns("annotations"))
        tmp.replace(target)
    else:
        from exertion.samples import SCENARIOS, generate  # renders a video: only if missing

        print(f"making the {name} sample session (a few minutes, once)…")
        generate(SCENARIOS[name], target.parent)
    _sync_demo(target)
    return target


def _sync_demo(folder: Path) -> None:
    """The demo shows the heart-rate curve: find its beep once, as
    ``exertion sync`` does."""
    sync_session(load_session(folder))
