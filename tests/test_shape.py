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


def _lint(cwd, extra_path=None):
    import os
    from pathlib import Path

    env = dict(os.environ)
    if extra_path:
        env["PYTHONPATH"] = str(extra_path)
    exe = Path(sys.executable).with_name("lint-imports")
    return subprocess.run([str(exe), "--config", str(cwd / "pyproject.toml"), "--no-cache"],
                          capture_output=True, text=True, env=env, cwd=cwd)


def test_the_layering_contracts_hold():
    """pyproject.toml's import-linter contracts, on every import statement
    (those inside functions too, which the import-time test above cannot see)."""
    from conftest import ROOT

    r = _lint(ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 broken" in r.stdout


def test_a_lazy_upward_import_breaks_a_contract(tmp_path):
    """The contracts can fail: a core module that imports the annotator inside
    a function is caught."""
    import shutil

    from conftest import ROOT

    shutil.copytree(ROOT / "exertion", tmp_path / "exertion",
                    ignore=shutil.ignore_patterns("__pycache__", "default_model"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    with open(tmp_path / "exertion" / "editor.py", "a") as f:
        f.write("\n\ndef _sneaky():\n    from exertion.annotator import window  # noqa\n")
    r = _lint(tmp_path, tmp_path)
    assert r.returncode != 0
    assert "The core imports none of the parts built on it BROKEN" in r.stdout
    assert "exertion.editor -> exertion.annotator.window" in r.stdout
