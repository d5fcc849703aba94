"""A non-editable ``pip install .`` into a fresh virtual environment, used from outside the tree."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from mcap.reader import make_reader

from helpers import EXAMPLES, ROOT, run_gaitlab


@pytest.fixture(scope="module")
def fresh_venv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    venv = tmp_path_factory.mktemp("fresh") / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    # --no-compile: byte-compiling SciPy and scikit-learn on install is most of the set-up's time, and
    # Python compiles what the tests import anyway.
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
           "--no-compile"]
    source = source_copy(venv.parent / "source")
    subprocess.run([*pip, str(source)], check=True, timeout=900, cwd=tmp_path_factory.getbasetemp())
    example = shutil.copytree(EXAMPLES / "gaitlab-wave", venv.parent / "gaitlab-wave")
    subprocess.run([*pip, str(example)], check=True, timeout=300, cwd=tmp_path_factory.getbasetemp())
    return venv


def source_copy(target: Path) -> Path:
    """A copy of the source tree to build from: setuptools leaves a build/ folder behind, whose
    stale files a later build of the tree itself would install."""
    return shutil.copytree(ROOT, target, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "*.egg-info", "__pycache__", ".mypy_cache", "outputs", "multirun"))


def venv_python(venv: Path) -> str:
    return str(venv / "bin" / "python")


def site_packages(venv: Path) -> Path:
    out = subprocess.run([venv_python(venv), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                         check=True, capture_output=True, text=True)
    return Path(out.stdout.strip())


def test_installed_package_does_not_read_the_source_tree(fresh_venv, outside):
    out = subprocess.run([venv_python(fresh_venv), "-c",
                          "import gaitlab, gaitlab.conf, gaitlab.plugins; print(gaitlab.__file__); "
                          "print(gaitlab.conf.__file__); print(gaitlab.plugins.__file__)"],
                         cwd=outside, check=True, capture_output=True, text=True)
    for line in out.stdout.split():
        assert Path(line).is_relative_to(site_packages(fresh_venv)), line


def test_no_generic_top_level_names_are_installed(fresh_venv):
    site = site_packages(fresh_venv)
    assert not (site / "plugins").exists()
    assert not (site / "conf").exists()
    assert (site / "gaitlab" / "conf" / "config.yaml").is_file()
    assert (site / "gaitlab" / "conf" / "experiment" / "crawler.yaml").is_file()


def test_the_live_page_and_its_charting_library_are_installed(fresh_venv):
    """The page works on a lab network without internet: its files and uPlot (with its licence) ship."""
    static = site_packages(fresh_venv) / "gaitlab" / "web" / "static"
    for name in ("index.html", "app.js", "app.css", "uPlot.iife.min.js", "uPlot.min.css", "LICENSE-uPlot.txt"):
        assert (static / name).is_file(), name
    assert "cdn" not in (static / "index.html").read_text().lower()


def test_the_installed_package_is_typed(fresh_venv):
    """PEP 561: the marker that lets a type checker read gaitlab's annotations, for every subpackage."""
    assert (site_packages(fresh_venv) / "gaitlab" / "py.typed").is_file()


def test_the_example_plugin_passes_mypy_strict_against_the_installed_gaitlab(fresh_venv, outside):
    """A plugin author's check: mypy --strict (the example's own settings) finds gaitlab installed,
    reads its annotations, and sees each plugin's ``self.config`` as its settings class."""
    example = EXAMPLES / "gaitlab-wave"
    reveal = outside / "reveal.py"
    reveal.write_text("from gaitlab_wave import WaveGait\nreveal_type(WaveGait().config)\n")
    mypy = [sys.executable, "-m", "mypy", "--python-executable", venv_python(fresh_venv),
            "--config-file", str(example / "pyproject.toml"), "--cache-dir", str(outside / ".mypy_cache")]
    checked = subprocess.run([*mypy, str(example / "src" / "gaitlab_wave")], cwd=outside, capture_output=True,
                             text=True, timeout=900)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    revealed = subprocess.run([*mypy, "--follow-imports=silent", str(reveal)], cwd=outside, capture_output=True,
                              text=True, timeout=900, env={**os.environ, "MYPYPATH": str(example / "src")})
    assert 'Revealed type is "gaitlab_wave.WaveConfig"' in revealed.stdout, revealed.stdout + revealed.stderr


def test_console_script_lists_builtin_and_example_plugins(fresh_venv, outside):
    out = subprocess.run([str(fresh_venv / "bin" / "gaitlab"), "plugins"], cwd=outside,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    rows = [line.split() for line in out.stdout.splitlines()]
    assert ["gait", "interp4", "gaitlab", "0.1.0"] == rows[[r[1] for r in rows].index("interp4")][:4]
    assert ["gait", "wave", "gaitlab-wave", "1.2.0"] == rows[[r[1] for r in rows].index("wave")][:4]
    assert ["fitness", "straight", "gaitlab-wave", "1.2.0"] == rows[[r[1] for r in rows].index("straight")][:4]


def test_installed_gaitlab_runs_a_short_job_and_records_it(fresh_venv, outside):
    result = run_gaitlab("budget=3", "protocol.cycles=1", "hydra.run.dir=run", cwd=outside,
                         python=venv_python(fresh_venv))
    assert result.code == 0, result.stderr
    assert "record:" in result.stdout
    with open(outside / "run" / "trials.mcap", "rb") as f:
        trials = list(make_reader(f).iter_messages(topics=["/trial"]))
    assert len(trials) == 3


def test_out_of_tree_plugins_are_used_by_name(fresh_venv, outside):
    result = run_gaitlab("gait=wave", "fitness=straight", "gait.lag=0.4", "budget=2", "protocol.cycles=1",
                         "hydra.run.dir=wave", cwd=outside, python=venv_python(fresh_venv))
    assert result.code == 0, result.stderr
    assert "gait wave" in result.stdout
    with open(outside / "wave" / "trials.mcap", "rb") as f:
        metadata = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert metadata["plugins"]["gait"] == "wave (gaitlab-wave 1.2.0)"
    assert metadata["plugins"]["fitness"] == "straight (gaitlab-wave 1.2.0)"
    assert "lag: 0.4" in metadata["config"]["yaml"]


def test_out_of_tree_plugin_settings_are_checked(fresh_venv, outside):
    result = run_gaitlab("gait=wave", "gait.lag=3", cwd=outside, python=venv_python(fresh_venv))
    assert result.code == 2
    assert result.stderr.strip() == "gaitlab: error: gait.lag=3.0 is out of range; set gait.lag to a value in [0.0, 1.0]"


def test_building_the_project_prints_no_deprecation_warning(tmp_path):
    """A wheel and an editable install of the project, built as pip builds them for a user (in an
    isolated build environment with the newest setuptools), say nothing is deprecated."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    pip = [venv_python(venv), "-m", "pip", "--disable-pip-version-check"]
    source = str(source_copy(tmp_path / "source"))
    builds = [[*pip, "wheel", "-v", "--no-deps", "-w", str(tmp_path / "wheels"), source],
              [*pip, "install", "-v", "--no-deps", "-e", source]]
    for build in builds:
        out = subprocess.run(build, cwd=tmp_path, capture_output=True, text=True, timeout=900)
        assert out.returncode == 0, out.stdout + out.stderr
        deprecated = [line.strip() for line in (out.stdout + out.stderr).splitlines() if "deprecat" in line.lower()]
        assert not deprecated, f"{' '.join(build[3:5])}: " + "\n".join(deprecated)
    (wheel,) = (tmp_path / "wheels").glob("gaitlab-*.whl")
    assert "gaitlab/py.typed" in zipfile.ZipFile(wheel).namelist()
