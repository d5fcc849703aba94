"""gaitlab passes ``mypy --strict`` as it is installed: core, ``gaitlab.plugins`` and ``gaitlab.conf``.

The source tree is not the installed layout (``plugins/`` installs as ``gaitlab.plugins``), and
mypy cannot follow an editable install's import hook, so the check runs on the layout pip
installs, made of links to the source files. The example plugin is checked against a real
installed gaitlab in ``test_packaging.py``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT

tomllib = pytest.importorskip("tomllib")

#: mypy's cache, kept between runs: a cold check takes half a minute, a warm one a second or two
MYPY_CACHE = ROOT / ".mypy_cache"


def installed_layout(target: Path) -> Path:
    """The packages as pip installs them (``package-dir`` of pyproject.toml), linked to the source."""
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    package_dirs: dict[str, str] = setuptools["package-dir"]
    for package, source in sorted(package_dirs.items(), key=lambda item: item[0].count(".")):
        folder = target.joinpath(*package.split("."))
        if package.count(".") == 0:  # the top package: a real folder, so subpackages can sit in it
            folder.mkdir(parents=True)
            for entry in (ROOT / source).iterdir():
                if entry.name != "__pycache__":
                    (folder / entry.name).symlink_to(entry)
        else:
            folder.symlink_to(ROOT / source, target_is_directory=True)
    return target


def mypy(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "mypy", "--cache-dir", str(MYPY_CACHE), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=900)


def test_the_layout_is_the_installed_one(tmp_path):
    layout = installed_layout(tmp_path)
    for module in ("gaitlab/contracts.py", "gaitlab/plugins/gaits/oscillatory.py", "gaitlab/conf/__init__.py",
                   "gaitlab/plugins/robots/serial/protocol.py", "gaitlab/py.typed"):
        assert (layout / module).is_file(), module


def test_gaitlab_passes_mypy_strict(tmp_path):
    layout = installed_layout(tmp_path)
    result = mypy("--config-file", str(ROOT / "pyproject.toml"), "-p", "gaitlab", cwd=layout)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.startswith("Success: no issues found"), result.stdout


def test_the_mypy_settings_are_strict():
    settings = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]
    assert settings["strict"] is True
    for override in settings.get("overrides", []):  # only imports of untyped libraries are relaxed
        assert set(override) == {"module", "ignore_missing_imports"}, override
