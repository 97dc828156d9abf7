"""The core, io (and later devices, trainer) import with Qt made unimportable."""

import subprocess
import sys

BLOCK = """
import importlib.abc, sys
class NoQt(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('PySide6', 'PyQt5', 'PyQt6', 'pyqtgraph', 'shiboken6'):
            raise ImportError(f'{name} is blocked: Qt belongs in exertion.annotator only')
sys.meta_path.insert(0, NoQt())
"""

QT_FREE = ["exertion", "exertion.channels", "exertion.track", "exertion.interpolation",
           "exertion.annotation", "exertion.edits", "exertion.editor", "exertion.history",
           "exertion.thinning", "exertion.session", "exertion.cli",
           "exertion.io.session_file", "exertion.io.annotation_file", "exertion.io.store",
           "exertion.io.journal", "exertion.io.lock", "exertion.io.inspect",
           "exertion.io.video", "exertion.io.hr", "exertion.viewer.head",
           "exertion.viewer.procedural", "exertion.viewer.render", "exertion.viewer.gltf",
           "exertion.viewer.load", "exertion.samples", "exertion.trainer.metabolic",
           "exertion.transport", "exertion.keying", "exertion.io.poses", "exertion.io.sync",
           "exertion.io.audio", "exertion.io.tables", "exertion.trainer.tables",
           "exertion.analysis.poses", "exertion.analysis.agreement",
           "exertion.analysis.report", "exertion.samples.annotators",
           "exertion.devices.midi", "exertion.devices.spacemouse", "exertion.devices.manager",
           "exertion.devices.fake", "exertion.devices.profile", "exertion.devices.takeover",
           "exertion.io.bvh", "exertion.trainer.skeleton", "exertion.trainer.biomech",
           "exertion.samples.mocap"]


def test_qt_free_parts_import_without_qt():
    code = BLOCK + "\nimport importlib\nfor m in %r:\n    importlib.import_module(m)\n" % QT_FREE
    code += "import PySide6\n"  # the block itself must work
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert "PySide6 is blocked" in r.stderr, r.stderr
    assert r.stderr.count("Traceback") == 1


def test_core_imports_only_numpy():
    code = ("import sys, exertion, exertion.editor, exertion.session\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in "
            "('scipy', 'av', 'click', 'tomlkit', 'portalocker', 'PySide6')]\n"
            "print(bad)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.strip() == "[]", r.stdout + r.stderr
