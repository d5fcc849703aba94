"""The operator console end to end: ``gaitlab robot=serial`` against the host-built firmware on a
pseudo-terminal, driven by a scripted operator through a pseudo-terminal (the run) and a pipe (the
resume). The operator marks a trial invalid, pauses and resumes, adds a note, quits mid-run, and
``gaitlab resume`` finishes the run with nothing lost or repeated."""

from __future__ import annotations

import os
import pty
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from gaitlab.recording import read_record

QUICK = ["optimiser=random", "protocol.steps=40", "protocol.cycles=1", "protocol.rest_s=0",
         "protocol.step_period_s=0.005", "console.review_s=2", "robot.backoff_s=0.1"]


class Scripted:
    """A gaitlab process whose prompts are read line by line and answered by the test."""

    def __init__(self, args: list[str], cwd: Path, use_pty: bool):
        env = {k: v for k, v in os.environ.items() if k != "GAITLAB_TRACEBACK"}
        env["PYTHONUNBUFFERED"] = "1"
        if use_pty:
            master, slave = pty.openpty()
            self.proc = subprocess.Popen([sys.executable, "-m", "gaitlab", *args], cwd=cwd, env=env, stdin=slave,
                                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            os.close(slave)
            self._write = lambda text: os.write(master, text.encode())
            self._close = lambda: os.close(master)
        else:
            self.proc = subprocess.Popen([sys.executable, "-m", "gaitlab", *args], cwd=cwd, env=env,
                                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                         text=True)
            self._write = lambda text: (self.proc.stdin.write(text), self.proc.stdin.flush())
            self._close = lambda: None
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def expect(self, prefix: str, timeout: float = 30.0) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=max(0.01, deadline - time.monotonic()))
            except queue.Empty:
                break
            self.seen.append(line)
            if line.startswith(prefix):
                return line
        raise AssertionError(f"no line starting {prefix!r}; saw {self.seen[-8:]}; stderr {self._stderr()}")

    def send(self, text: str) -> None:
        self._write(text + "\n")

    def finish(self, timeout: float = 60.0) -> int:
        code = self.proc.wait(timeout=timeout)
        self._close()
        return code

    def _stderr(self) -> str:
        return self.proc.stderr.read()[-2000:] if self.proc.poll() is not None else "(running)"


@pytest.fixture
def scripted():
    made: list[Scripted] = []
    yield lambda *args, **kwargs: made.append(Scripted(*args, **kwargs)) or made[-1]
    for process in made:  # a failed test leaves no gaitlab waiting for its operator
        if process.proc.poll() is None:
            process.proc.kill()
            process.proc.wait(timeout=10)


def test_scripted_operator_marks_pauses_quits_and_resume_finishes(sim, tmp_path, scripted):
    run = tmp_path / "run"
    op = scripted(["robot=serial", f"robot.port={sim.link}", "budget=4", *QUICK, f"hydra.run.dir={run}"],
                  tmp_path, use_pty=True)
    assert "trial 1/4" in op.expect("[ready]")
    op.send("")                                   # trial 1: ready
    op.expect("[review] trial 1 attempt 1")
    op.send("")                                   # it stands
    op.expect("[ready]")
    op.send("")
    op.expect("[review] trial 2 attempt 1")
    op.send("i toppled")                          # trial 2 toppled: retried once (outcomes.invalid)
    assert "trial 2/4 attempt 2" in op.expect("[ready]")
    op.send("p")                                  # pause ...
    op.expect("[paused]")
    op.send("n battery swapped")
    op.expect("[note] battery swapped")
    time.sleep(0.3)
    assert op.lines.empty()                       # ... nothing runs while paused
    op.send("r")                                  # resume
    op.expect("[review] trial 2 attempt 2")
    op.send("")
    op.expect("[ready]")
    op.send("")
    op.expect("[review] trial 3 attempt 1")
    op.send("q")                                  # quit after this trial
    assert op.finish() == 0
    cut = read_record(run / "trials.mcap")
    assert [t.record.index for t in cut.trials] == [0, 1, 2] and cut.recommendation is None and cut.complete
    assert [(a.record.index, a.record.outcome, a.record.reason) for a in cut.attempts] == \
        [(1, "invalid", "operator: toppled")]
    assert cut.trials[1].record.attempt == 2 and cut.trials[1].record.note == "battery swapped"

    again = scripted(["resume", str(run)], tmp_path, use_pty=False)  # the operator's input is a pipe
    assert "trial 4/4" in again.expect("[ready]")
    again.send("")
    again.expect("[review] trial 4 attempt 1")
    again.send("")
    assert again.finish() == 0
    done = read_record(run / "trials.mcap")
    assert [t.record.index for t in done.trials] == [0, 1, 2, 3]  # nothing lost, nothing repeated
    assert [(t.record.policy, t.record.fitness) for t in done.trials[:3]] == \
        [(t.record.policy, t.record.fitness) for t in cut.trials]
    assert len(done.attempts) == 1 and done.recommendation is not None and done.complete
    assert done.metadata["resume"]["count"] == "1"
