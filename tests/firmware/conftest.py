"""Fixtures: the host-built firmware simulator on a real pseudo-terminal."""

from __future__ import annotations

from pathlib import Path

import pytest
from firmware_support import Simulator, simulator_binary


@pytest.fixture(scope="session")
def sim_binary() -> Path:
    return simulator_binary()


@pytest.fixture
def sim(sim_binary, tmp_path):
    simulator = Simulator(sim_binary, tmp_path / "ttyGAITLAB").start()
    yield simulator
    simulator.stop()
