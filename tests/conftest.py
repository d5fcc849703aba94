"""Shared fixtures (the helpers they use are in helpers.py)."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from helpers import EXAMPLES, pip_install_target

# A shell's background job (`scripts/test ... &`, `nohup`) starts with Ctrl-C ignored, and the
# gaitlab processes the tests start would inherit that: the Ctrl-C tests would see a run that
# cannot be interrupted. A handler of our own is reset to the default in each child it starts.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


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
