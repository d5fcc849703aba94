"""Shared fixtures (the helpers they use are in helpers.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from helpers import EXAMPLES, pip_install_target


@pytest.fixture(scope="session")
def installed_examples(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Each example plugin distribution installed into a folder of its own."""
    base = tmp_path_factory.mktemp("plugin-sites")
    return {name: pip_install_target(EXAMPLES / name, base / name)
            for name in ("gaitlab-wave", "gaitlab-broken", "gaitlab-clash", "gaitlab-faulty")}


@pytest.fixture
def outside(tmp_path: Path) -> Path:
    """A working folder outside the source tree."""
    folder = tmp_path / "work"
    folder.mkdir()
    return folder
