"""Fixtures: the host-built firmware simulator on a real pseudo-terminal, and scripted gaitlab runs."""

from __future__ import annotations

from pathlib import Path

import pytest
from firmware_support import Scripted, Simulator, simulator_binary


@pytest.fixture(autouse=True)
def own_config_home(tmp_path, monkeypatch):
    """Each test (and the gaitlab processes it starts) keeps calibrated limits in its own folder,
    never in the user's ~/.config/gaitlab."""
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))


@pytest.fixture(scope="session")
def sim_binary() -> Path:
    return simulator_binary()


@pytest.fixture
def sim(sim_binary, tmp_path):
    simulator = Simulator(sim_binary, tmp_path / "ttyGAITLAB").start()
    yield simulator
    simulator.stop()


@pytest.fixture
def board(sim_binary, tmp_path):
    """The simulator with its buttons worked through a control pipe, its wire log and servo trace."""
    simulator = Simulator(sim_binary, tmp_path / "ttyGAITLAB", control=tmp_path / "buttons",
                          wire=tmp_path / "wire.log", trace=tmp_path / "servos.trace").start()
    yield simulator
    simulator.stop()


@pytest.fixture
def scripted():
    """Makes :class:`Scripted` gaitlab processes; a failed test leaves none running."""
    made: list[Scripted] = []
    yield lambda *args, **kwargs: made.append(Scripted(*args, **kwargs)) or made[-1]
    for process in made:
        process.kill()
