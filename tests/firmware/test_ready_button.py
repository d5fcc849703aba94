"""The board's ready button as the operator's "ready", end to end: ``gaitlab robot=serial
console.button=true`` against the host-built firmware on a pseudo-terminal, nobody typing. The
test works the simulated button through the simulator's control pipe and reads the simulator's
wire log to see what the board was asked, and when."""

from __future__ import annotations

import time

from gaitlab.plugins.robots.serial.protocol import Cmd
from gaitlab.recording import read_record

GET_BUTTON, BUTTON_RETURN, TABLE_BEGIN, PLAY = Cmd.get_button, Cmd.button_return, Cmd.table_begin, Cmd.play

QUICK = ["optimiser=random", "limits=clip", "protocol.steps=40", "protocol.cycles=1", "protocol.rest_s=0",
         "protocol.step_period_s=0.005", "console.review_s=0", "robot.backoff_s=0.1"]


def polled(board, after: int, answer: str, count: int = 5) -> int:
    """Wait until the host has read the button ``count`` times past wire index ``after`` and the
    board answered ``answer`` each time; the wire index reached. No trial may start meanwhile."""
    seen, index = 0, after
    while seen < count:
        row = board.wait_wire(lambda w: w.command in (GET_BUTTON, BUTTON_RETURN, TABLE_BEGIN, PLAY), after=index)
        index = row.n
        assert row.command not in (TABLE_BEGIN, PLAY), f"a trial started without a press: {row}"
        if row.command == BUTTON_RETURN:
            assert row.text == answer, row
            seen += 1
    return index


def test_the_boards_button_starts_each_trial_and_nothing_else_does(board, tmp_path, scripted):
    run = tmp_path / "run"
    op = scripted(["robot=serial", f"robot.port={board.link}", "budget=2", "console.button=true", *QUICK,
                   f"hydra.run.dir={run}"], tmp_path, use_pty=True)  # a terminal nobody types into
    prompt = op.expect("[ready]")
    assert "trial 1/2" in prompt and "or its button" in prompt
    start = len(board.wire_log())
    index = polled(board, start - 1, "6,0;")         # the console reads the button; nothing runs

    before_press = time.time()
    pressed_at = board.press(0)
    play = board.wait_wire(lambda w: w.way == ">" and w.command == PLAY, after=index)
    assert play.t > pressed_at                       # trial 1 ran on the press
    op.expect("[review] trial 1 attempt 1")

    # Still held when trial 2 is announced: a held (or stuck) button is not a press.
    assert "trial 2/2" in op.expect("[ready]")
    op.expect("[button] the robot's button is down")
    index = polled(board, play.n, "6,1;")
    board.release(0)
    index = polled(board, index, "6,0;")
    before_second = time.time()
    pressed_again = board.press(0)
    second = board.wait_wire(lambda w: w.way == ">" and w.command == PLAY, after=index)
    assert second.t > pressed_again
    op.expect("[review] trial 2 attempt 1")
    board.release(0)
    assert op.finish() == 0

    record = read_record(run / "trials.mcap")
    assert [t.event.number for t in record.trials] == [1, 2] and record.complete and not record.attempts
    assert before_press < record.trials[0].event.started_at < before_second < record.trials[1].event.started_at
    wire = board.wire_log()
    plays = [w for w in wire if w.way == ">" and w.command == PLAY]
    assert [p.t for p in plays] == [play.t, second.t]  # two trials, each on its press
    assert not [line for line in op.seen if line.startswith("[button] cannot")]
