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

End of input is ``q``. The live page (:mod:`gaitlab.web`) sends the same lines through
:meth:`Console.submit`, each naming the trial it is for: a line for a trial that is no longer
the one waiting or in review (a stale page) is refused and changes nothing. Ctrl-C (:func:`interrupts`) once is the same clean quit; twice is
"rest pose and stop now": the trial in flight is abandoned (recorded as an aborted attempt).
Further Ctrl-Cs while it stops are ignored, and one that lands while a trial is being written to
the record waits for that write.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol, TextIO

from gaitlab.errors import RobotError
from gaitlab.events import Outcome, TrialEvent

#: how often a waiting console looks at the robot's button and the stop flag (s)
POLL_S = 0.05
#: exit codes of a run stopped by a signal: 128 + the signal's number, as shells report them
SIGNAL_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
SIGNAL_NAMES = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM", signal.SIGHUP: "SIGHUP"}
#: why the console stops once its input has ended (or a process has none: stdin closed)
INPUT_ENDED = "the operator's input ended"


@dataclass(frozen=True)
class Stop:
    """Why a run stops before its budget, and the exit code that says so (0: the operator quit)."""

    why: str
    exit_code: int = 0


@dataclass(frozen=True)
class Verdict:
    """The operator's word on an attempt: ``invalid`` (a reason, '' for none) or None; a note."""

    invalid: str | None = None
    note: str = ""


@dataclass(frozen=True)
class Upcoming:
    """What the operator is told before an attempt: which one, how the run stands, why it is a retry."""

    label: str                      # ``trial 7/100``, ``trial 7/100 attempt 2``, ``re-test 3``
    best: float | None
    eta_s: float
    retry_after: str = ""           # the previous attempt's outcome and reason, for a retry
    button: Callable[[], bool | None] = lambda: None


class Operator:
    """No person at the robot: every attempt runs at once and stands as measured."""

    def __init__(self) -> None:
        self.stop: Stop | None = None
        #: called with each line the operator is told, and with None when what it waits for changes
        self.listeners: list[Callable[[str | None], None]] = []

    @property
    def stop_requested(self) -> str:
        """Why a stop was requested ('' when none was)."""
        return self.stop.why if self.stop else ""

    def request_stop(self, why: str, exit_code: int = 0) -> None:
        """Stop cleanly before the next attempt (the attempt in flight finishes and is recorded)."""
        self.stop = self.stop or Stop(why, exit_code)
        self.changed()

    def changed(self, text: str | None = None) -> None:
        for listener in self.listeners:
            try:
                listener(text)
            except Exception:  # a listener (the live page) never stops the run
                logging.getLogger("gaitlab").exception("an operator listener failed")

    def submit(self, line: str, for_label: str) -> str:
        """A console line from another place than the terminal, for the trial ``for_label``;
        '' when taken, else why not. Without a console only ``q`` (quit resumably) means anything."""
        if line.strip() != "q":
            return "this run has no operator console (operator=on gives it one)"
        self.changed(f"[page] q (at {for_label or 'the start'})")
        self.request_stop("the operator quit")
        return ""

    def ready(self, upcoming: Upcoming) -> None:
        """Return once the robot is ready for this attempt (or a stop was requested)."""

    def review(self, event: TrialEvent) -> Verdict:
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
        self.waiting = ""      # the label of the attempt ready() waits for ('' when not waiting)
        self.reviewing = ""    # the label of the attempt in its review window ('' when none is)
        self.review_ends = 0.0  # time.monotonic() at which the review window closes
        self._note = ""
        self._lines: queue.Queue[tuple[str, str | None] | None] = queue.Queue()
        reader = threading.Thread(target=self._read, args=(stream or sys.stdin,), daemon=True, name="gaitlab-console")
        reader.start()

    def _read(self, stream: TextIO | None) -> None:
        """Queue each line as it is typed, then the end of input (``q``). A process started with
        its input closed (no terminal at all: sys.stdin is None), or whose input is closed under
        the reader, has reached the end of its input too, rather than wait for a line forever."""
        try:
            for line in iter(stream.readline, "") if stream is not None else ():
                self._lines.put((line.strip(), None))
        except (OSError, ValueError):
            pass
        finally:
            self._lines.put(None)  # end of input

    def say(self, text: str) -> None:
        with contextlib.suppress(OSError, ValueError):  # a closed terminal does not stop the run
            print(text, file=self.out, flush=True)
        self.changed(text)

    def submit(self, line: str, for_label: str) -> str:
        """Queue ``line`` as if typed, for the attempt ``for_label`` (refused at once when that is
        plainly not the one waiting or in review; checked again when the line is read)."""
        line = line.strip()
        word = line.partition(" ")[0]
        if word not in ("", "i", "n", "p", "r", "q"):
            return f"unknown action {line!r}"
        # a note goes to the attempt in review, else to the one waiting (as the page addresses it)
        current = {"i": self.reviewing, "": self.waiting, "n": self.reviewing or self.waiting}.get(word, "")
        if word in ("", "i", "n") and for_label != current:
            return _stale_reason(line, for_label, current, bool(current) and current == self.reviewing)
        self.say(f"[page] {line or 'Enter'} (for {for_label or '-'})")
        self._lines.put((line, for_label))
        return ""

    # ------------------------------------------------------------------ before an attempt

    def ready(self, upcoming: Upcoming) -> None:
        if self.stop_requested:
            return  # no prompt for an attempt that will not run
        again = f" after {upcoming.retry_after}: the robot may be anywhere," if upcoming.retry_after else ""
        self.say(f"[ready] {_status(upcoming)}:{again} reset the robot, then press Enter"
                 f"{' or its button' if self.use_button else ''} (p pause, q quit, n NOTE)")
        button = _Button(self, upcoming.button) if self.use_button else None
        self.waiting = upcoming.label
        self.changed()
        try:
            while not self.stop_requested:
                item = self._next(POLL_S)
                if item is None:
                    if not self.paused and button is not None and button.pressed():
                        return
                    continue
                line, target = item
                if self._stale(line, target, upcoming.label, "i"):
                    continue
                if self._command(line) and not self.paused:
                    return
        finally:
            self.waiting = ""
            self.changed()

    def _stale(self, line: str, target: str | None, current: str, closed: str) -> bool:
        """Whether a page's line is for another attempt than ``current`` (so it is refused);
        ``closed`` is the word whose window is not open now. Terminal lines are never stale."""
        word = line.partition(" ")[0]
        if target is None or word not in ("", "i", "n"):
            return False
        if word == closed or target != current:
            self.say(f"[stale] {_stale_reason(line, target, current if word != closed else '')}")
            return True
        return False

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
        elif word == "i":   # read while waiting: no attempt is in its review window to mark
            self.say(f"[?] {line!r}: no attempt is in review now; i [REASON] marks one in its review window")
        else:
            self.say(f"[?] {line!r}: Enter, i [REASON], n TEXT, p, r or q")
        return False

    def _next(self, timeout: float) -> tuple[str, str | None] | None:
        try:
            line = self._lines.get(timeout=timeout)
        except queue.Empty:
            return None
        if line is None:
            self.request_stop(INPUT_ENDED)
            return None
        return line

    # ------------------------------------------------------------------ after an attempt

    def review(self, event: TrialEvent) -> Verdict:
        # After a stop request there is no review window: say so rather than offer one. Nor for an
        # attempt that did not end ok (refused, lost on the link, flagged): its outcome rule decides
        # it, and marking it invalid would change nothing, so it is not offered.
        markable = event.outcome is Outcome.OK and not self.stop_requested
        offer = ("stopping, so it stands as recorded" if self.stop_requested
                 else f"i [REASON] within {self.review_s:g} s marks it invalid" if markable
                 else f"it stands as recorded (only an {Outcome.OK.value} attempt can be marked invalid)")
        fitness = f"fitness {event.fitness:.1f}" if event.measured else "not measured"
        what = f"{event.label.removesuffix(f' attempt {event.attempt}')} attempt {event.attempt}"
        self.say(f"[review] {what}: {fitness}, {event.outcome.value}"
                 f"{' (' + event.reason + ')' if event.reason else ''}; {offer}")
        if not markable:
            note, self._note = self._note, ""
            return Verdict(None, note)
        self.reviewing, self.review_ends = event.label, time.monotonic() + self.review_s
        self.changed()
        try:
            invalid = self._review_window(event.label)
        finally:
            self.reviewing = ""
            self.changed()
        note, self._note = self._note, ""
        if invalid is not None:
            self.say(f"[invalid] {event.label}: {invalid or 'marked invalid'}")
        return Verdict(invalid, note)

    def _review_window(self, label: str) -> str | None:
        deadline = self.review_ends
        while time.monotonic() < deadline and not self.stop_requested:
            item = self._next(min(POLL_S, max(0.0, deadline - time.monotonic())))
            if item is None:
                continue
            line, target = item
            if self._stale(line, target, label, ""):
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

    def __init__(self, console: Console, read: Callable[[], bool | None]):
        self.console, self.read = console, read
        self.seen_up = False
        self.told_held = False
        self.broken = False

    def pressed(self) -> bool:
        if self.broken:
            return False
        try:
            down = self.read()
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


def _stale_reason(line: str, for_label: str, current: str, in_review: bool | None = None) -> str:
    """Why a page's line is refused; ``in_review``: whether ``current`` is in review (else waiting),
    by default as the line's word has it (``i`` acts in review, Enter while waiting)."""
    what = "mark invalid" if line.startswith("i") else ("ready" if line == "" else repr(line))
    now = f"{current} is" if current else "no attempt is"
    review = line.startswith("i") if in_review is None else in_review
    return f"{what} for {for_label or '-'} refused: {now} {'in review' if review else 'waiting'} now (the page was stale)"


def _status(upcoming: Upcoming) -> str:
    best = f"best {upcoming.best:.1f}" if upcoming.best is not None else "best -"
    return f"{upcoming.label}, {best}, eta {clock(upcoming.eta_s)}"


def clock(seconds: float) -> str:
    """Seconds as H:MM:SS."""
    seconds = max(0, int(round(seconds)))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def operator_for(run_settings: Any, robot_cls: Any, stream: TextIO | None = None,
                 out: TextIO | None = None) -> Operator:
    """The console when ``operator=on`` (or ``auto`` and the robot needs a person), else no operator."""
    wanted = run_settings.operator
    if wanted == "off" or (wanted == "auto" and not robot_cls.needs_operator):
        return Operator()
    console = run_settings.console
    return Console(console.review_s, console.button, stream, out)


class Stoppable(Protocol):
    """What :func:`interrupts` asks of the run's operator: whether a stop was asked, and to ask one."""

    @property
    def stop_requested(self) -> str: ...

    def request_stop(self, why: str, exit_code: int = 0) -> None: ...


@contextlib.contextmanager
def interrupts(operator: Stoppable, out: TextIO | None = None) -> Iterator[None]:
    """Ctrl-C (or SIGTERM, SIGHUP) once: a clean stop after the attempt in flight; twice:
    KeyboardInterrupt now.

    SLURM sends SIGTERM at a job's time limit and a closed terminal sends SIGHUP: each stops the
    run as Ctrl-C does, and the exit code says which (143, 129; 130 for Ctrl-C). The
    KeyboardInterrupt is raised once: later signals only say that the run is stopping, so the
    robot's rest and the record's summary, written on the way out, are not cut short. A second
    signal that lands while the record is being written waits for the write: the run then stops
    cleanly, since the first signal asked for that.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    raised = False

    def say(text: str) -> None:
        with contextlib.suppress(OSError, ValueError):
            print(f"gaitlab: {text}", file=out or sys.stderr, flush=True)

    def on_signal(signum: int, frame: Any) -> None:
        nonlocal raised
        if raised:
            say("already stopping: the robot goes to rest and the record is closed")
            return
        name = SIGNAL_NAMES[signal.Signals(signum)]
        if not operator.stop_requested:
            operator.request_stop(name, SIGNAL_EXIT[signal.Signals(signum)])
            again = "Ctrl-C again" if signum == signal.SIGINT else f"{name} again"
            prefix = "" if signum == signal.SIGINT else f"{name}: "
            say(f"{prefix}stopping after the trial in flight ({again}: rest pose and stop now)")
            return
        if _writing_record(frame):
            say("writing the record; stopping as soon as it is written")
            return
        raised = True
        raise KeyboardInterrupt

    previous = {sig: signal.signal(sig, on_signal) for sig in SIGNAL_EXIT}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextlib.contextmanager
def signals_interrupt() -> Iterator[list[signal.Signals]]:
    """SIGTERM and SIGHUP raise KeyboardInterrupt as Ctrl-C does, for work that has no attempt to
    finish first (a map records each batch whole or not at all). The list it yields gets the
    signal that stopped it, for the exit code (:data:`SIGNAL_EXIT`); empty: Ctrl-C, or none."""
    caught: list[signal.Signals] = []
    if threading.current_thread() is not threading.main_thread():
        yield caught
        return

    def on_signal(signum: int, frame: Any) -> None:
        if not caught:
            caught.append(signal.Signals(signum))
            raise KeyboardInterrupt

    stopping = (signal.SIGTERM, signal.SIGHUP)
    previous = {sig: signal.signal(sig, on_signal) for sig in stopping}
    try:
        yield caught
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _writing_record(frame: Any) -> bool:
    """Whether the interrupted code is the record's writer (a :class:`Recorder` method, or the
    mcap code it called): an event cut off between its messages would be lost from the record."""
    from gaitlab.recording.writer import Recorder

    while frame is not None:
        if isinstance(frame.f_locals.get("self"), Recorder):
            return True
        frame = frame.f_back
    return False
