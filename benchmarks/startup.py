"""How long the ``gaitlab`` command takes to start: the median wall time of short commands.

Each command is run N times as a user runs it (the ``gaitlab`` console script beside the given
Python, from an empty folder outside the source tree), and the table shows the median wall time
of those runs, the fastest, and the median CPU time (user + system: on a machine shared with
other work the wall time grows with the load, the CPU time much less). The commands:

- ``gaitlab plugins``: loads every installed plugin and lists them;
- ``gaitlab gait=intrp4``: a typo in a plugin name, refused with one line and exit code 2;
- ``gaitlab gait.steps=0``: a value out of range, refused after the config is composed;
- ``gaitlab --cfg job``: Hydra composes and prints the config;
- ``gaitlab budget=2 ...``: a run of two short trials (0.5 s of gait each) on the simulator with
  the default optimiser (``bayes``), recorded to a new folder each time: everything a run does
  but its trials.

Compare two checkouts by giving each one's virtual environment; their runs are interleaved,
so a busy machine slows both alike:

    python benchmarks/startup.py [--runs 15] [--python OLD/.venv/bin/python --python .venv/bin/python]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COMMANDS = [
    ("plugins",),
    ("gait=intrp4",),
    ("gait.steps=0",),
    ("--cfg", "job"),
    ("budget=2", "protocol.cycles=1", "protocol.steps=20", "protocol.rest_s=0", "live=false",
     "hydra.run.dir=runs/${now:%H-%M-%S-%f}"),
]


def command_line(python: str, args: tuple[str, ...]) -> list[str]:
    """The console script installed beside ``python`` (``python -m gaitlab`` where there is none)."""
    python = str(Path(python).absolute())  # the runs are made from another folder
    script = Path(python).parent / "gaitlab"
    return [str(script), *args] if script.is_file() else [python, "-m", "gaitlab", *args]


class Timing:
    """Every run of one command under one Python: wall and CPU seconds, and the last exit code."""

    def __init__(self) -> None:
        self.wall: list[float] = []
        self.cpu: list[float] = []
        self.code = 0


def time_once(line: list[str], cwd: str, timing: Timing) -> None:
    """Run once; add its wall and CPU seconds to ``timing``."""
    env = {k: v for k, v in os.environ.items() if k != "GAITLAB_TRACEBACK"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(line, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    timing.wall.append(time.perf_counter() - start)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    timing.cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    timing.code = proc.returncode


def measure(pythons: list[str], runs: int) -> dict[tuple[str, tuple[str, ...]], Timing]:
    """Every run of every command under every Python, runs interleaved."""
    timings = {(python, args): Timing() for python in pythons for args in COMMANDS}
    with tempfile.TemporaryDirectory() as cwd:
        for python in pythons:  # one unmeasured run each: the byte-code caches are written
            for args in COMMANDS:
                time_once(command_line(python, args), cwd, Timing())
        for _ in range(runs):
            for args in COMMANDS:
                for python in pythons:
                    time_once(command_line(python, args), cwd, timings[(python, args)])
    return timings


def table(timings: dict[tuple[str, tuple[str, ...]], Timing], pythons: list[str]) -> str:
    """A Markdown table: a row per command; per Python the median wall s (fastest), median CPU s
    and exit code; with two Pythons, the first's median over the second's (wall, CPU)."""
    head = ["command"]
    for label in _labels(pythons):
        head += [f"{label}wall s median (fastest)", f"{label}CPU s", f"{label}exit"]
    if len(pythons) == 2:
        head.append("speed-up wall / CPU")
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for args in COMMANDS:
        cells = [f"`gaitlab {' '.join(args)}`"]
        for python in pythons:
            t = timings[(python, args)]
            cells += [f"{statistics.median(t.wall):.3f} ({min(t.wall):.3f})", f"{statistics.median(t.cpu):.3f}",
                      str(t.code)]
        if len(pythons) == 2:
            old, new = (timings[(python, args)] for python in pythons)
            cells.append(f"{statistics.median(old.wall) / statistics.median(new.wall):.2f}x / "
                         f"{statistics.median(old.cpu) / statistics.median(new.cpu):.2f}x")
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _labels(pythons: list[str]) -> list[str]:
    """Each checkout's folder name (the venv's grandparent), or nothing for one Python."""
    if len(pythons) == 1:
        return [""]
    return [f"{Path(p).absolute().parents[2].name or p} " for p in pythons]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15, help="runs of each command (default 15)")
    parser.add_argument("--python", action="append", default=[],
                        help="a checkout's virtual-environment Python (repeat to compare; default this one)")
    args = parser.parse_args()
    pythons = args.python or [sys.executable]
    timings = measure(pythons, args.runs)
    load = os.getloadavg()[0]
    print(f"gaitlab start-up, {args.runs} runs of each command, {os.cpu_count()} cores (load {load:.1f}), "
          f"Python {sys.version.split()[0]}\n")
    print(table(timings, pythons))


if __name__ == "__main__":
    main()
