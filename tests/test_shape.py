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

def _qt_free_modules():
    """Every module but the Qt application (and the ``__main__`` entry points)."""
    import pkgutil

    import exertion

    names = ["exertion"]
    for info in pkgutil.walk_packages(exertion.__path__, "exertion."):
        if info.name.startswith("exertion.annotator") or info.name.endswith("__main__"):
            continue
        names.append(info.name)
    return names


QT_FREE = _qt_free_modules()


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
