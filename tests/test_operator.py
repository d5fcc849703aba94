"""The operator console's ready button and Ctrl-C handling, in process, with real signals.

The end-to-end versions (a real ``gaitlab`` process, the host-built firmware, the board's button
worked through the simulator) are tests/firmware/test_ready_button.py and test_ctrl_c.py."""

from __future__ import annotations

import io
import queue
import signal

import pytest
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra

from gaitlab import composition, runner
from gaitlab.errors import RobotError
from gaitlab.operator import Console, Operator, Upcoming, interrupts
from gaitlab.recording import Recorder, read_record
from gaitlab.registry import Registry

REGISTRY = Registry.load()
FAST = ("gait=interp3", "protocol.steps=40", "protocol.cycles=1", "protocol.rest_s=0", "live=false",
        "exploits.enabled=false", "optimiser=random", "budget=4")


class Keys:
    """The operator's keyboard: lines put by the test, read by the console's reader thread."""

    def __init__(self) -> None:
        self.lines: queue.Queue[str] = queue.Queue()

    def readline(self) -> str:
        return self.lines.get()

    def type(self, line: str) -> None:
        self.lines.put(line + "\n")


def upcoming(button, label="trial 2/4"):  # type: ignore[no-untyped-def]
    return Upcoming(label, None, 0.0, button=button)


def console(keys: Keys) -> tuple[Console, io.StringIO]:
    out = io.StringIO()
    return Console(review_s=0.0, use_button=True, stream=keys, out=out), out


def test_a_button_held_when_the_prompt_appears_counts_only_once_released_and_pressed_again():
    readings = iter([True, True, True, False, False, True])
    calls = []

    def button():
        calls.append(1)
        return next(readings)

    keys = Keys()
    ops, out = console(keys)
    ops.ready(upcoming(button))
    assert len(calls) == 6  # returned on the press after the release, not on the held button
    said = out.getvalue().splitlines()
    assert said[0].startswith("[ready] trial 2/4") and "or its button" in said[0]
    assert said[1:] == ["[button] the robot's button is down: release it, then press it (or press Enter)"]


def test_a_button_that_cannot_be_read_leaves_enter():
    keys = Keys()
    calls = []

    def button():
        calls.append(1)
        keys.type("")  # the operator presses Enter after the button failed
        raise RobotError("the board at /dev/rfcomm0 did not answer get_button within 2.0 s")

    ops, out = console(keys)
    ops.ready(upcoming(button, "trial 1/4"))
    assert len(calls) == 1  # not asked again in this wait
    assert "[button] cannot read the robot's button (the board at /dev/rfcomm0 did not answer get_button" \
        in out.getvalue()
    assert not ops.stop_requested


def test_a_robot_without_a_button_is_asked_once_per_wait():
    keys = Keys()
    calls = []
    ops, out = console(keys)

    def button():
        calls.append(1)
        if len(calls) == 1:
            keys.type("")
        return None

    ops.ready(upcoming(button, "trial 1/4"))
    assert len(calls) == 1 and "[button]" not in out.getvalue()


def test_no_prompt_once_a_stop_is_requested():
    keys = Keys()
    ops, out = console(keys)
    ops.request_stop("Ctrl-C")
    ops.ready(upcoming(lambda: pytest.fail("the button is not read"), "trial 4/4"))
    assert out.getvalue() == ""


def test_ctrl_c_once_stops_cleanly_twice_raises_and_later_ones_do_not_cut_the_way_out():
    op, out = Operator(), io.StringIO()
    before = signal.getsignal(signal.SIGINT)
    with interrupts(op, out):
        signal.raise_signal(signal.SIGINT)
        assert op.stop_requested == "Ctrl-C"
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGINT)  # the robot is being rested, the record closed: no new exception
        signal.raise_signal(signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is before
    assert out.getvalue().splitlines() == [
        "gaitlab: stopping after the trial in flight (Ctrl-C again: rest pose and stop now)",
        "gaitlab: already stopping: the robot goes to rest and the record is closed",
        "gaitlab: already stopping: the robot goes to rest and the record is closed"]


@pytest.mark.parametrize("sig, name, code", [(signal.SIGTERM, "SIGTERM", 143), (signal.SIGHUP, "SIGHUP", 129)])
def test_sigterm_and_sighup_stop_as_ctrl_c_does(sig, name, code):
    op, out = Operator(), io.StringIO()
    with interrupts(op, out):
        signal.raise_signal(sig)
        assert op.stop_requested == name and op.stop.exit_code == code
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
    assert out.getvalue().splitlines()[0] == f"gaitlab: {name}: stopping after the trial in flight ({name} again: " \
                                             f"rest pose and stop now)"


def compose_run(*overrides: str):  # type: ignore[no-untyped-def]
    composition.store_schemas(REGISTRY)
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module=composition.CONFIG_MODULE, version_base=None):
        return compose(config_name=composition.CONFIG_NAME, overrides=list(overrides))


def test_a_second_ctrl_c_while_a_trial_is_written_waits_for_the_write_and_the_run_stops_cleanly(tmp_path,
                                                                                                 monkeypatch):
    run = runner.Run(runner.plan(compose_run(*FAST), REGISTRY), tmp_path, operator=Operator())
    real_trial, real_write = run.robot.run_trial, Recorder._message
    state = {"first": False, "second": False}

    def trial(table, protocol, index):  # type: ignore[no-untyped-def]
        if index == 1:
            signal.raise_signal(signal.SIGINT)  # Ctrl-C while trial 1 is in flight
            state["first"] = True
        return real_trial(table, protocol, index)

    def write(self, topic, *args):  # type: ignore[no-untyped-def]
        real_write(self, topic, *args)
        if state["first"] and not state["second"] and topic == "/command":
            state["second"] = True
            signal.raise_signal(signal.SIGINT)  # again, between the trial's first and last message

    run.robot.run_trial = trial
    monkeypatch.setattr(Recorder, "_message", write)
    out = io.StringIO()
    with interrupts(run.operator, out):
        summary = run.execute()
    assert state["second"] and summary.stopped == "Ctrl-C"
    assert out.getvalue().splitlines()[1] == "gaitlab: writing the record; stopping as soon as it is written"
    record = read_record(tmp_path / "trials.mcap")
    assert record.complete and [t.event.number for t in record.trials] == [1, 2] and not record.attempts
    assert len(record.trials[1].telemetry.encoder_counts) > 0


def test_a_page_line_for_another_attempt_is_refused_and_changes_nothing():
    """The live page's lines go through the console's own code, each for one attempt: a page that
    shows an attempt no longer waiting or in review cannot act on the one that is."""
    from gaitlab.events import Kind, TrialEvent

    keys = Keys()
    out = io.StringIO()
    ops = Console(review_s=5.0, stream=keys, out=out)
    heard: list[str | None] = []
    ops.listeners.append(heard.append)
    assert "refused" in ops.submit("", "trial 1/4")            # nothing is waiting yet
    ops.waiting = "trial 2/4"
    assert ops.submit("", "trial 1/4").startswith("ready for trial 1/4 refused")
    # a note is refused at once too, not queued and dropped when read (the page would clear its text)
    assert ops.submit("n stale note", "trial 1").startswith("'n stale note' for trial 1 refused: trial 2/4 is")
    assert ops.submit("n", "") != ""
    ops.waiting = ""
    ops._lines.put(("", "trial 1/4"))                        # stale by the time it is read
    ops._lines.put(("n cable caught", "trial 2/4"))
    ops._lines.put(("", "trial 2/4"))
    ops.ready(upcoming(lambda: None))
    assert "[stale] ready for trial 1/4 refused" in out.getvalue()
    assert ops.submit("i slipped", "trial 1") != ""          # trial 2 is not in review yet
    ops.reviewing = "trial 3"
    assert ops.submit("n late note", "trial 2").endswith("trial 3 is in review now (the page was stale)")
    ops.reviewing = ""
    ops._lines.put(("i slipped", "trial 1"))
    ops._lines.put(("i wheel caught", "trial 2"))
    verdict = ops.review(TrialEvent(Kind.TRIAL, 2, [0.5], fitness=10.0))
    assert verdict.invalid == "wheel caught" and verdict.note == "cable caught"
    assert "[stale] mark invalid for trial 1 refused: trial 2 is in review now" in out.getvalue()
    assert any(text and text.startswith("[invalid] trial 2") for text in heard)  # the page hears what the terminal shows
    assert ops.submit("q", "trial 3/4") == ""                  # queued: the console acts on it as on a typed q
    ops.ready(upcoming(lambda: None, "trial 3/4"))
    assert ops.stop_requested == "the operator quit"
    assert not Operator().submit("p", "trial 1/4") == ""     # without a console only quit means anything
