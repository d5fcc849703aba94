"""Helpers for talking to the host-built firmware through a real pseudo-terminal.

The simulator binary comes from ``GAITLAB_FIRMWARE_SIM`` or ``firmware/build/gaitlab-sim``; when
neither exists it is built with cmake here (never skipped). :class:`Simulator` starts it (with its
button control pipe and wire log when asked); :class:`Scripted` is a ``gaitlab`` process whose
operator console a test answers line by line.
"""

from __future__ import annotations

import os
import pty
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitlab.contracts import JointTable

JOINTS = ("left.1", "left.2", "left.3", "right.1", "right.2", "right.3")

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware"
VECTORS = FIRMWARE / "test" / "vectors.txt"
HEADER = FIRMWARE / "lib" / "gaitlab_core" / "src" / "gaitlab" / "protocol.h"


def simulator_binary() -> Path:
    env = os.environ.get("GAITLAB_FIRMWARE_SIM")
    if env:
        return Path(env)
    binary = FIRMWARE / "build" / "gaitlab-sim"
    if not binary.exists():
        generator = ["-G", "Ninja"] if shutil.which("ninja") else []
        subprocess.run(["cmake", *generator, "-S", str(FIRMWARE), "-B", str(FIRMWARE / "build")], check=True,
                       capture_output=True, timeout=300)
        subprocess.run(["cmake", "--build", str(FIRMWARE / "build"), "--target", "gaitlab-sim"], check=True,
                       capture_output=True, timeout=600)
    return binary


@dataclass(frozen=True)
class Wire:
    """One line of the simulator's ``--wire`` log: its index in the log, when (time.monotonic()
    seconds), which way (``>`` to the board, ``<`` from it, ``*`` a control command) and the message."""

    n: int
    t: float
    way: str
    text: str

    @property
    def command(self) -> int | None:
        """The message's command id (None for a control command or an unnumbered message)."""
        head = self.text.split(",", 1)[0].rstrip(";")
        return int(head) if self.way != "*" and head.isdigit() else None


class Simulator:
    """The firmware simulator on a pty, reachable at a stable symlink that survives restarts.

    With ``control`` the test works the board's buttons (:meth:`press`, :meth:`release`); with
    ``wire`` every message on the link is logged with its time (:meth:`wire_log`, :meth:`wait_wire`);
    with ``trace`` every servo write (board clock in us, servo id, degrees).
    """

    def __init__(self, binary: Path, link: Path, extra: tuple[str, ...] = (), control: Path | None = None,
                 wire: Path | None = None, trace: Path | None = None):
        self.binary, self.link, self.extra = binary, link, extra
        self.control, self.wire, self.trace = control, wire, trace
        self.proc: subprocess.Popen | None = None
        self.pty = ""

    def start(self) -> Simulator:
        options = [*(["--control", str(self.control)] if self.control else []),
                   *(["--wire", str(self.wire)] if self.wire else []),
                   *(["--trace", str(self.trace)] if self.trace else [])]
        self.proc = subprocess.Popen([str(self.binary), "--link", str(self.link), *options, *self.extra],
                                     stdout=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()  # "pty /dev/pts/N" once it is listening
        assert line.startswith("pty "), f"simulator did not start: {line!r}"
        self.pty = line.split()[1]
        return self

    # ------------------------------------------------------------------ the buttons

    def press(self, button: int = 0, timeout: float = 10.0) -> float:
        """Hold a button down; the time (time.monotonic()) the board saw it, with a wire log."""
        return self._control(f"press {button}", timeout)

    def release(self, button: int = 0, timeout: float = 10.0) -> float:
        return self._control(f"release {button}", timeout)

    def hang(self, ms: int, timeout: float = 10.0) -> float:
        """Stop the board's loop for ``ms`` (past the loop watchdog's 3 s it restarts); when it began."""
        return self._control(f"hang {ms}", timeout)

    def _control(self, line: str, timeout: float) -> float:
        assert self.control is not None, "start the simulator with control=PATH"
        seen = len(self.wire_log()) if self.wire else 0
        fd = os.open(self.control, os.O_WRONLY | os.O_NONBLOCK)  # ENXIO, not a hang, if it is gone
        try:
            os.write(fd, f"{line}\n".encode())
        finally:
            os.close(fd)
        if self.wire is None:
            return time.monotonic()
        return self.wait_wire(lambda w: w.way == "*" and w.text == line, timeout, after=seen - 1).t

    # ------------------------------------------------------------------ the wire log

    def wire_log(self) -> list[Wire]:
        assert self.wire is not None, "start the simulator with wire=PATH"
        if not self.wire.exists():
            return []
        rows: list[Wire] = []
        text = self.wire.read_text(errors="replace")
        for line in text[:text.rfind("\n") + 1].splitlines():  # a line being written is left for later
            t, way, text = (line.split(" ", 2) + [""])[:3]
            rows.append(Wire(len(rows), float(t), way, text))
        return rows

    def wait_wire(self, match: Callable[[Wire], bool], timeout: float = 30.0, after: int = -1) -> Wire:
        """The first logged message past index ``after`` that matches, waiting up to ``timeout``."""
        deadline = time.monotonic() + timeout
        while True:
            rows = self.wire_log()
            for row in rows[after + 1:]:
                if match(row):
                    return row
            if time.monotonic() > deadline:
                raise AssertionError(f"no matching message on the wire within {timeout:g} s; last: {rows[-6:]}")
            time.sleep(0.01)

    def kill(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(timeout=5)

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.kill()


MASK = 0xFFFFFFFF


def servo_writes(trace: Path, start: float, end: float) -> list[tuple[float, int, int]]:
    """(time.monotonic() seconds, servo, degrees) of every servo write in a ``--trace`` file
    between two time.monotonic() times (the trace's clock is the same, in microseconds kept to 32 bits)."""
    def since(us: int, t: float) -> int:
        return ((us - (int(t * 1e6) & MASK) + 2**31) & MASK) - 2**31

    writes = []
    for line in trace.read_text().splitlines():
        us, servo, degrees = (int(v) for v in line.split())
        if since(us, start) > 0 and since(us, end) < 0:
            writes.append((start + since(us, start) * 1e-6, servo, degrees))
    return writes


def load_vectors(kind: str) -> list[list[bytes]]:
    """Rows of the shared wire vectors of one kind, C escapes decoded to bytes."""
    rows = []
    for line in VECTORS.read_text().splitlines():
        if not line or line.startswith("#"):
            continue
        cols = [unescape(c) for c in line.split("\t")]
        if cols[0] == kind.encode():
            rows.append(cols[1:])
    return rows


def unescape(text: str) -> bytes:
    out, i = bytearray(), 0
    while i < len(text):
        c = text[i]
        if c == "\\" and i + 1 < len(text):
            n = text[i + 1]
            if n == "x":
                out.append(int(text[i + 2:i + 4], 16))
                i += 4
                continue
            out += {"r": b"\r", "n": b"\n", "t": b"\t"}.get(n, n.encode())
            i += 2
            continue
        out += c.encode()
        i += 1
    return bytes(out)


class Scripted:
    """A ``gaitlab`` process whose prompts are read line by line and answered by the test.

    The operator's input is a pseudo-terminal (``use_pty``) or a pipe. The process runs in its
    own session and process group, so :meth:`interrupt` is a terminal's Ctrl-C (SIGINT to the
    group) and :meth:`kill` leaves nothing behind.
    """

    def __init__(self, args: list[str], cwd: Path, use_pty: bool):
        env = {k: v for k, v in os.environ.items() if k != "GAITLAB_TRACEBACK"}
        env["PYTHONUNBUFFERED"] = "1"
        command = [sys.executable, "-m", "gaitlab", *args]
        if use_pty:
            master, slave = pty.openpty()
            self.proc = subprocess.Popen(command, cwd=cwd, env=env, stdin=slave, stdout=subprocess.PIPE,
                                         stderr=subprocess.PIPE, text=True, start_new_session=True)
            os.close(slave)
            self._write = lambda text: os.write(master, text.encode())
            self._close = lambda: os.close(master)
        else:
            self.proc = subprocess.Popen(command, cwd=cwd, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=subprocess.PIPE, text=True, start_new_session=True)
            self._write = lambda text: (self.proc.stdin.write(text), self.proc.stdin.flush())
            self._close = lambda: self.proc.stdin.close()  # end of the operator's input
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.errors: queue.Queue[str | None] = queue.Queue()
        self.seen: list[str] = []
        self.seen_errors: list[str] = []
        self._closed = False
        threading.Thread(target=self._pump, args=(self.proc.stdout, self.lines), daemon=True).start()
        threading.Thread(target=self._pump, args=(self.proc.stderr, self.errors), daemon=True).start()

    @staticmethod
    def _pump(stream, into: queue.Queue) -> None:  # type: ignore[no-untyped-def]
        for line in stream:
            into.put(line.rstrip("\n"))
        into.put(None)  # end of file: the process has closed it (it ended)

    def expect(self, prefix: str, timeout: float = 30.0) -> str:
        """The next stdout line starting with ``prefix`` (earlier lines are kept in ``seen``)."""
        return self._expect(self.lines, self.seen, prefix, timeout)

    def expect_error(self, prefix: str, timeout: float = 30.0) -> str:
        """The next stderr line starting with ``prefix``."""
        return self._expect(self.errors, self.seen_errors, prefix, timeout)

    def _expect(self, lines: queue.Queue, seen: list[str], prefix: str, timeout: float) -> str:
        for line in _arriving(lines, seen, timeout):
            if line.startswith(prefix):
                return line
        if self.proc.poll() is not None and lines is not self.errors:
            self.drain_errors()
        raise AssertionError(f"no line starting {prefix!r}; stdout {self.seen[-8:]}; stderr {self.seen_errors[-8:]}; "
                             f"{'running' if self.proc.poll() is None else f'exit code {self.proc.returncode}'}")

    def send(self, text: str) -> None:
        self._write(text + "\n")

    def interrupt(self) -> None:
        """Ctrl-C at the terminal: SIGINT to the process group."""
        os.killpg(self.proc.pid, signal.SIGINT)

    def finish(self, timeout: float = 60.0) -> int:
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()  # say what it was doing: the last lines it printed
            self.drain_output(timeout=2)
            self.drain_errors(timeout=2)
            raise AssertionError(f"still running after {timeout} s; stdout {self.seen[-8:]}; "
                                 f"stderr {self.seen_errors[-8:]}") from None
        self.close_input()
        return code

    def drain_errors(self, timeout: float = 10.0) -> list[str]:
        """Every stderr line up to its end of file (call once the process has ended)."""
        return self._drain(self.errors, self.seen_errors, timeout)

    def drain_output(self, timeout: float = 10.0) -> list[str]:
        """Every stdout line up to its end of file (call once the process has ended)."""
        return self._drain(self.lines, self.seen, timeout)

    @staticmethod
    def _drain(lines: queue.Queue, seen: list[str], timeout: float) -> list[str]:
        for _ in _arriving(lines, seen, timeout):
            pass
        return seen

    def close_input(self) -> None:
        if not self._closed:
            self._closed = True
            self._close()

    def kill(self) -> None:
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait(timeout=10)
        self.close_input()


def _arriving(lines: queue.Queue, seen: list[str], timeout: float) -> Iterator[str]:
    """Each line as it arrives (also appended to ``seen``), until end of file or ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=max(0.01, deadline - time.monotonic()))
        except queue.Empty:
            return
        if line is None:
            lines.put(None)  # stays at end of file
            return
        seen.append(line)
        yield line


def played_whole(telemetry, steps: int, most_skipped: int = 5) -> int:  # type: ignore[no-untyped-def]
    """Check a trial ran all its ``steps``: each played, or skipped by the board after a stall of
    this shared machine (never played late), a few at most; the number played."""
    info = telemetry.info
    played, skipped = int(info.get("steps_played", len(telemetry.command_deg))), int(info.get("skipped_steps", 0))
    assert played + skipped == steps, info
    assert skipped <= most_skipped, f"{skipped} steps skipped: the machine stalled for long"
    assert len(telemetry.command_deg) == played
    return played


def walking_table(steps: int) -> JointTable:
    """Hips swing back while the knees are down, forward while lifted: the simulated wheels turn.

    In the joints' frame (both legs the same angles); the serial robot mirrors the right leg's for
    its mirror-mounted servos (robot.mirror_right)."""
    u = np.arange(steps) / steps
    hip = 90 + 30 * np.cos(2 * np.pi * u)
    knee = np.where(np.sin(2 * np.pi * u) > 0, 70.0, 110.0)
    return JointTable(np.column_stack([hip, knee, np.full(steps, 90.0), hip, knee, np.full(steps, 90.0)]), JOINTS)
