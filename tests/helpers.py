"""Test helpers: run the real ``gaitlab`` command, install real plugin distributions."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "tests" / "plugin_examples"


@dataclass
class Completed:
    code: int
    stdout: str
    stderr: str


def run_gaitlab(*args: str, cwd: Path, extra_path: list[Path] = (), timeout: float = 300,
                env: dict[str, str] | None = None, python: str = sys.executable) -> Completed:
    """Run ``python -m gaitlab ARGS`` as a user would, from ``cwd``."""
    full_env = {k: v for k, v in os.environ.items() if k != "GAITLAB_TRACEBACK"}
    full_env.update(env or {})
    if extra_path:
        full_env["PYTHONPATH"] = os.pathsep.join(str(p) for p in extra_path)
    proc = subprocess.run([python, "-m", "gaitlab", *args], cwd=cwd, env=full_env, capture_output=True,
                          text=True, timeout=timeout)
    return Completed(proc.returncode, proc.stdout, proc.stderr)


def ask_and_tell(opt, count: int, f) -> list:
    """Ask an optimiser ``count`` times, telling it ``f`` of each policy; the policies asked."""
    asked = []
    for _ in range(count):
        x = opt.ask()
        asked.append(x)
        opt.tell(x, f(x))
    return asked


def refusal(result: Completed) -> str:
    """The one line of a refused command (exit code 2, no traceback), after checking it is one."""
    assert result.code == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("gaitlab: error: ") and "Traceback" not in result.stderr, result.stderr
    return lines[0]


def start_gaitlab(*args: str, cwd: Path, stderr: int = subprocess.PIPE) -> subprocess.Popen:
    """Start ``python -m gaitlab ARGS`` from ``cwd``, its progress lines unbuffered on ``stdout``."""
    return subprocess.Popen([sys.executable, "-m", "gaitlab", *args], cwd=cwd,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"}, stdout=subprocess.PIPE, stderr=stderr,
                            text=True)


def wait_for_trials(proc: subprocess.Popen, count: int, timeout: float = 120.0) -> int:
    """Read ``proc``'s progress lines until ``count`` trials have finished, its output ends or
    ``timeout`` s pass; how many finished."""
    finished, deadline = 0, time.monotonic() + timeout
    while finished < count and time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break  # the process ended
        finished += line.startswith("trial ")
    return finished


def pip_install_target(source: Path, target: Path) -> Path:
    """``pip install --target`` a plugin distribution: a real install, with its entry points.

    The build runs on a copy, so the source tree gets no build folders.
    """
    copy = target.with_name(target.name + "-src")
    shutil.copytree(source, copy)
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(copy)], check=True, capture_output=True, timeout=300)
    return target


def check_rest_simulates_nothing(rested, fresh, world: str, table, protocol) -> None:
    """A simulator puts the robot down afresh for every trial, so a rest's physics would never be
    seen: ``rested`` (a connected simulator robot) builds and steps no world in a rest (its
    attribute ``world`` stays as it was), and its trials around rests are ``fresh``'s, which
    never rested."""
    rested.rest(3.0)
    assert getattr(rested, world) is None  # nothing was put down, let alone simulated
    first = rested.run_trial(table, protocol, 0)
    stepped = getattr(rested, world)
    rested.rest(3.0)
    assert getattr(rested, world) is stepped  # the trial's world, left as the trial ended
    second = rested.run_trial(table, protocol, 1)
    for telemetry, index in ((first, 0), (second, 1)):
        alone = fresh.run_trial(table, protocol, index)
        np.testing.assert_array_equal(telemetry.encoder_counts, alone.encoder_counts)
        np.testing.assert_array_equal(telemetry.signals["pose"].values, alone.signals["pose"].values)
