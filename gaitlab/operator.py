"""The person at the robot: the runner asks before each attempt and after it.

:class:`Operator` is the run without a person (the simulator): always ready, never rejects a
trial. :class:`Console` is the operator console of robots that need a person (the serial
robot declares ``needs_operator``), read line by line from a stream, so it works the same in a
terminal, through a pipe and through a pseudo-terminal:

    Enter        the robot is reset and ready: run the next trial (a press of the robot's
                 button too, with console.button=true: a button already down when the prompt
                 appears counts once it has been released, so a held or stuck button never
                 starts trials by itself)
    i [REASON]   in the review window after a trial: mark it invalid (its outcome policy applies)
    n TEXT       attach a note to the trial (``battery swapped``); it is stored in the record
    p / r        pause before the next trial / resume
    q            quit cleanly after the trial in flight; ``gaitlab resume`` continues

End of input is ``q``. Ctrl-C (:func:`interrupts`) once is the same clean quit; twice is
"rest pose and stop now": the trial in flight is abandoned (recorded as an aborted attempt).
Further Ctrl-Cs while it stops are ignored, and one that lands while a trial is being written to
the record waits for that write.
"""

from __future__ import annotations

import contextlib
import queue
import signal
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TextIO

if TYPE_CHECKING:
    from gaitlab.recording import TrialRecord
    from gaitlab.runner import Run

#: how often a waiting console looks at the robot's button and the stop flag (s)
POLL_S = 0.05


@dataclass(frozen=True)
class Verdict:
    """The operator's word on an attempt: ``invalid`` (a reason, '' for none) or None; a note."""

    invalid: str | None = None
    note: str = ""


class Operator:
    """No person at the robot: every attempt runs at once and stands as measured."""

    def __init__(self) -> None:
        self.stop_requested = ""

    def request_stop(self, why: str) -> None:
        """Stop cleanly before the next attempt (the attempt in flight finishes and is recorded)."""
        self.stop_requested = self.stop_requested or why

    def ready(self, run: Run, index: int, attempt: int) -> None:
        """Return once the robot is ready for this attempt (or a stop was requested)."""

    def review(self, run: Run, record: TrialRecord) -> Verdict:
        """The operator's verdict on the attempt just measured."""
        return Verdict()


class Console(Operator):
    """The operator console over a text stream (stdin by default) and an output stream."""

    def __init__(self, review_s: float = 5.0, use_button: bool = False, stream: TextIO | None = None,
                 out: TextIO | None = None):
        super().__init__()
        self.review_s, self.use_button = review_s, use_button
        self.out = out or sys.stdout
        self.paused = False
        self._note = ""
        self._lines: queue.Queue[str | None] = queue.Queue()
        reader = threading.Thread(target=self._read, args=(stream or sys.stdin,), daemon=True, name="gaitlab-console")
        reader.start()

    def _read(self, stream: TextIO) -> None:
        for line in iter(stream.readline, ""):
            self._lines.put(line.strip())
        self._lines.put(None)  # end of input

    def say(self, text: str) -> None:
        print(text, file=self.out, flush=True)

    # ------------------------------------------------------------------ before an attempt

    def ready(self, run: Run, index: int, attempt: int) -> None:
        if self.stop_requested:
            return  # no prompt for an attempt that will not run
        self.say(f"[ready] {self._upcoming(run, index, attempt)}: reset the robot, then press Enter"
                 f"{' or its button' if self.use_button else ''} (p pause, q quit, n NOTE)")
        button = _Button(self) if self.use_button else None
        while not self.stop_requested:
            line = self._next(POLL_S)
            if line is None:
                if not self.paused and button is not None and button.pressed(run):
                    return
                continue
            if self._command(line) and not self.paused:
                return

    def _upcoming(self, run: Run, index: int, attempt: int) -> str:
        from gaitlab.console import clock

        told = [r.record.told for r in run.results if r.record.told is not None]
        what = (f"re-test {index - _retest_base() + 1}" if index >= _retest_base()
                else f"trial {index + 1}/{run.plan.budget}")
        again = f" attempt {attempt}" if attempt > 1 else ""
        best = f"best {max(told):.1f}" if told else "best -"
        return f"{what}{again}, {best}, eta {clock(run.eta_s())}"

    def _command(self, line: str) -> bool:
        """Act on one line; True when it means 'ready'."""
        word, _, rest = line.partition(" ")
        if line == "" or word == "r":
            self.paused = False
            return True
        if word == "p":
            self.paused = True
            self.say("[paused] r or Enter resumes")
        elif word == "q":
            self.request_stop("the operator quit")
        elif word == "n":
            self._note = f"{self._note}; {rest.strip()}" if self._note else rest.strip()
            self.say(f"[note] {self._note}")
        elif word != "i":
            self.say(f"[?] {line!r}: Enter, i [REASON], n TEXT, p, r or q")
        return False

    def _next(self, timeout: float) -> str | None:
        try:
            line = self._lines.get(timeout=timeout)
        except queue.Empty:
            return None
        if line is None:
            self.request_stop("the operator's input ended")
            return None
        return line

    # ------------------------------------------------------------------ after an attempt

    def review(self, run: Run, record: TrialRecord) -> Verdict:
        what = (f"re-test {record.index - _retest_base() + 1}" if record.index >= _retest_base()
                else f"trial {record.index + 1}")
        # After a stop request there is no review window: say so rather than offer one.
        offer = ("stopping, so it stands as recorded" if self.stop_requested
                 else f"i [REASON] within {self.review_s:g} s marks it invalid")
        self.say(f"[review] {what} attempt {record.attempt}: fitness {record.fitness:.1f}, "
                 f"{record.outcome}{' (' + record.reason + ')' if record.reason else ''}; {offer}")
        invalid = self._review_window()
        note, self._note = self._note, ""
        if invalid is not None:
            self.say(f"[invalid] trial {record.index + 1}: {invalid or 'marked invalid'}")
        return Verdict(invalid, note)

    def _review_window(self) -> str | None:
        deadline = time.monotonic() + self.review_s
        while time.monotonic() < deadline and not self.stop_requested:
            line = self._next(min(POLL_S, max(0.0, deadline - time.monotonic())))
            if line is None:
                continue
            word, _, rest = line.partition(" ")
            if word == "i":
                return rest.strip()
            if self._command(line):
                return None  # Enter: the trial stands
        return None


class _Button:
    """The robot's ready button during one wait: a press counts once the button has been seen up.

    A button held from the last trial, or stuck down, would otherwise start attempt after attempt
    with nobody resetting the robot. A button that cannot be read (the link dropped while the
    robot was being reset) is left alone for this wait: Enter still works, and the attempt
    reconnects as after any link fault.
    """

    def __init__(self, console: Console):
        self.console = console
        self.seen_up = False
        self.told_held = False
        self.broken = False

    def pressed(self, run: Run) -> bool:
        from gaitlab.errors import RobotError

        if self.broken:
            return False
        try:
            down = run.robot.button()
        except RobotError as exc:
            self.broken = True
            self.console.say(f"[button] cannot read the robot's button ({exc}); press Enter when it is ready")
            return False
        if down is None:  # this robot has no button
            self.broken = True
            return False
        if down and self.seen_up:
            return True
        if down and not self.told_held:
            self.told_held = True
            self.console.say("[button] the robot's button is down: release it, then press it (or press Enter)")
        self.seen_up = self.seen_up or not down
        return False


def _retest_base() -> int:
    from gaitlab.runner import RETEST_BASE

    return RETEST_BASE


def operator_for(run_settings: Any, robot_cls: type, stream: TextIO | None = None,
                 out: TextIO | None = None) -> Operator:
    """The console when ``operator=on`` (or ``auto`` and the robot needs a person), else no operator."""
    wanted = run_settings.operator
    if wanted == "off" or (wanted == "auto" and not getattr(robot_cls, "needs_operator", False)):
        return Operator()
    console = run_settings.console
    return Console(console.review_s, console.button, stream, out)


@contextlib.contextmanager
def interrupts(operator: Operator, out: TextIO | None = None) -> Iterator[None]:
    """Ctrl-C once: a clean stop after the attempt in flight; twice: KeyboardInterrupt now.

    The KeyboardInterrupt is raised once: later Ctrl-Cs only say that the run is stopping, so
    the robot's rest and the record's summary, written on the way out, are not cut short. A
    second Ctrl-C that lands while the record is being written waits for the write: the run
    then stops cleanly, since the first Ctrl-C asked for that.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    raised = False

    def say(text: str) -> None:
        print(f"gaitlab: {text}", file=out or sys.stderr, flush=True)

    def on_sigint(signum: int, frame: Any) -> None:
        nonlocal raised
        if raised:
            say("already stopping: the robot goes to rest and the record is closed")
            return
        if not operator.stop_requested:
            operator.request_stop("Ctrl-C")
            say("stopping after the trial in flight (Ctrl-C again: rest pose and stop now)")
            return
        if _writing_record(frame):
            say("writing the record; stopping as soon as it is written")
            return
        raised = True
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _writing_record(frame: Any) -> bool:
    """Whether the interrupted code is the record's writer (a :class:`TrialRecorder` method, or the
    mcap code it called): a trial cut off between its messages would be lost from the record."""
    from gaitlab.recording import TrialRecorder

    while frame is not None:
        if isinstance(frame.f_locals.get("self"), TrialRecorder):
            return True
        frame = frame.f_back
    return False
