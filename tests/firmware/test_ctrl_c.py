"""Ctrl-C through real signals: ``gaitlab robot=serial`` with the operator console against the
host-built firmware on a pseudo-terminal, SIGINT sent to its process group as a terminal does.

Once: the trial in flight finishes and is recorded, the run stops (exit 130) and ``gaitlab
resume`` runs the rest. Twice: the trial in flight is abandoned, the board is told to rest at
once, the record is finished and readable by the mcap reader, and ``gaitlab resume`` runs the
abandoned trial again. The simulator's wire log shows what the board was told, and when; its
servo trace shows what the servos did.
"""

from __future__ import annotations

import time

import pytest
from mcap.reader import make_reader

from gaitlab.events import Outcome
from gaitlab.plugins.robots.serial.protocol import Cmd
from gaitlab.plugins.robots.serial.robot import SerialConfig
from gaitlab.recording import read_record
from helpers import run_gaitlab

# Trials of 2 s (50 steps x 40 ms), so a Ctrl-C sent when one starts lands inside it even on a
# loaded machine; no review window, so the operator only answers [ready].
SLOW = ["optimiser=random", "limits=clip", "protocol.steps=50", "protocol.cycles=1", "protocol.rest_s=0",
        "protocol.step_period_s=0.04", "console.review_s=0", "robot.backoff_s=0.1"]
FIRST = "gaitlab: stopping after the trial in flight (Ctrl-C again: rest pose and stop now)"
REST_POSE = {SerialConfig().servo_map[joint]: angle for joint, angle in SerialConfig().rest_pose_deg.items()}
MASK = 0xFFFFFFFF


def trial_started(board, after: int):  # type: ignore[no-untyped-def]
    """The first message of a trial's motion on the wire: play (play mode) or set_servo (stream)."""
    return board.wait_wire(lambda w: w.way == ">" and w.command in (Cmd.play, Cmd.set_servo), after=after)


def ctrl_c_in_the_trial(op, board) -> tuple:  # type: ignore[no-untyped-def]
    """Start the waiting attempt (Enter), send one Ctrl-C once its motion is on the wire, and check
    the first stop line; (the wire message the motion began with, when the Ctrl-C was sent)."""
    mark = len(board.wire_log()) - 1
    op.send("")
    started = trial_started(board, mark)
    interrupted = time.monotonic()
    op.interrupt()
    assert op.expect_error("gaitlab: stopping") == FIRST
    return started, interrupted


def servo_writes(board, start: float, end: float) -> list[tuple[int, int]]:
    """(servo, degrees) of every servo write between two time.monotonic() times, from the trace
    (whose clock is the same monotonic clock in microseconds, kept to 32 bits)."""
    def since(us: int, t: float) -> int:
        return ((us - (int(t * 1e6) & MASK) + 2**31) & MASK) - 2**31

    writes = []
    for line in board.trace.read_text().splitlines():
        us, servo, degrees = (int(v) for v in line.split())
        if since(us, start) > 0 and since(us, end) < 0:
            writes.append((servo, degrees))
    return writes


def official(path) -> dict[str, list[bytes]]:  # type: ignore[no-untyped-def]
    """The record through the mcap reader alone: messages by topic; it must have its summary."""
    with path.open("rb") as handle:
        reader = make_reader(handle)
        assert reader.get_summary() is not None  # finished: summary and footer written
        topics: dict[str, list[bytes]] = {}
        for _schema, channel, message in reader.iter_messages():
            topics.setdefault(channel.topic, []).append(message.data)
    return topics


def resume_to_the_end(scripted, run, tmp_path, announced: str) -> None:  # type: ignore[no-untyped-def]
    again = scripted(["resume", str(run)], tmp_path, use_pty=False)  # the operator's input is a pipe
    assert announced in again.expect("[ready]")
    again.send("")
    answer_link_fault_retries(again, deadline=time.monotonic() + 90)
    assert again.finish(timeout=60) == 0, again.drain_errors()


def answer_link_fault_retries(op, deadline: float) -> None:  # type: ignore[no-untyped-def]
    """Until the process ends, press Enter at any further [ready] prompt, which must be a retry
    after a link fault (a loaded 2-core machine can stall the host-built board past the serial
    robot's read timeout; the retry is then the documented path, and it asks the operator)."""
    while op.proc.poll() is None and time.monotonic() < deadline:
        try:
            prompt = op.expect("[ready]", timeout=2)
        except AssertionError:
            continue
        assert any("link_fault" in line for line in op.seen), (prompt, op.seen[-8:])
        op.send("")


def test_one_ctrl_c_finishes_the_trial_in_flight_and_resume_runs_the_rest(board, tmp_path, scripted):
    run = tmp_path / "run"
    op = scripted(["robot=serial", f"robot.port={board.link}", "budget=3", *SLOW, f"hydra.run.dir={run}"],
                  tmp_path, use_pty=True)
    assert "trial 1/3" in op.expect("[ready]")
    op.send("")
    assert "trial 2/3" in op.expect("[ready]")
    started, interrupted = ctrl_c_in_the_trial(op, board)
    assert op.finish(timeout=30) == 130
    errors = op.drain_errors()
    assert errors[-1] == (f"gaitlab: stopped by Ctrl-C after 2 trials; every finished trial is in {run}/trials.mcap; "
                          f"`gaitlab resume {run}` continues")
    assert not [line for line in errors if "Traceback" in line]
    output = op.drain_output()
    assert not [line for line in output if "trial 3/3" in line]  # the next trial was never offered
    review = [line for line in output if line.startswith("[review] trial 2 attempt 1")]
    assert len(review) == 1 and review[0].endswith("stopping, so it stands as recorded")  # no window offered
    done = board.wait_wire(lambda w: w.way == "<" and w.command == Cmd.play_done, after=started.n)
    assert done.t > interrupted                      # the trial in flight played to its end

    cut = read_record(run / "trials.mcap")
    assert [t.event.number for t in cut.trials] == [1, 2] and not cut.attempts
    assert cut.complete and cut.recommendation is None
    info = cut.trials[1].event.info
    assert info["steps_played"] + info["skipped_steps"] == 50 and info["skipped_steps"] <= 5
    assert len(official(run / "trials.mcap")["/trial"]) == 2

    resume_to_the_end(scripted, run, tmp_path, "trial 3/3")
    whole = read_record(run / "trials.mcap")
    assert [t.event.number for t in whole.trials] == [1, 2, 3] and not whole.attempts  # none lost, none repeated
    assert [(t.event.policy, t.event.fitness) for t in whole.trials[:2]] == \
        [(t.event.policy, t.event.fitness) for t in cut.trials]
    assert whole.complete and whole.recommendation is not None and whole.metadata["resume"]["count"] == "1"


@pytest.mark.parametrize("mode", ["stream", "play"])
def test_two_ctrl_c_rest_the_robot_now_keep_the_record_and_resume_runs_the_trial_again(board, tmp_path, scripted,
                                                                                         mode):
    run = tmp_path / "run"
    op = scripted(["robot=serial", f"robot.port={board.link}", "budget=2", f"robot.mode={mode}", *SLOW,
                   f"hydra.run.dir={run}"], tmp_path, use_pty=True)
    assert "trial 1/2" in op.expect("[ready]")
    op.send("")
    review = op.expect("[review] trial 1 attempt 1")
    assert "trial 2/2" in op.expect("[ready]")
    started, _ = ctrl_c_in_the_trial(op, board)
    second = time.monotonic()
    op.interrupt()                                   # while trial 2 is still in flight
    assert op.finish(timeout=30) == 130
    stopped = time.monotonic()
    errors = op.drain_errors()
    assert errors[-1] == (f"gaitlab: stopped by Ctrl-C; every finished trial is in the run's record, and "
                          f"`gaitlab resume {run}` runs the one in flight again")
    assert not [line for line in errors if "Traceback" in line]
    assert stopped - second < 10                     # promptly: not after the 2 s trial, nor a hang
    wire = board.wire_log()
    assert not [w for w in wire[started.n:] if w.way == "<" and w.command == Cmd.play_done]  # it was cut short

    # The record: finished, trial 1 whole, trial 2 kept as an aborted attempt.
    topics = official(run / "trials.mcap")
    assert len(topics["/trial"]) == 1 and len(topics["/attempt"]) == 1
    cut = read_record(run / "trials.mcap")
    assert cut.complete and cut.recommendation is None
    assert [t.event.number for t in cut.trials] == [1]
    assert f"fitness {cut.trials[0].event.fitness:.1f}," in review
    assert len(cut.trials[0].telemetry.encoder_counts) > 0
    # Every step played, or skipped after a stall of this shared machine (in stream mode the host
    # is the clock, and a loaded 2-core machine stalls it for a few steps now and then).
    info = cut.trials[0].event.info
    assert len(cut.trials[0].telemetry.command_t) == info["steps_played"] and \
        info["steps_played"] + info["skipped_steps"] == 50 and info["skipped_steps"] <= 12
    assert [(a.event.number, a.event.outcome.value, a.event.action.value, a.event.reason) for a in cut.attempts] == \
        [(2, "aborted", "stop", "abandoned by a second Ctrl-C")]

    resumed_at = time.monotonic()
    resume_to_the_end(scripted, run, tmp_path, "trial 2/2 attempt 2")
    done = read_record(run / "trials.mcap")
    assert [t.event.number for t in done.trials] == [1, 2]                # none lost, none repeated
    assert (done.trials[0].event.policy, done.trials[0].event.fitness) == \
        (cut.trials[0].event.policy, cut.trials[0].event.fitness)
    assert done.trials[1].event.policy == cut.attempts[0].event.policy  # the abandoned trial, run again
    assert done.trials[1].event.attempt == 2 and len(done.attempts) == 1
    assert done.complete and done.recommendation is not None and done.metadata["resume"]["count"] == "1"

    # The board: told to rest as the run stopped, and it did, with no step of the table after it.
    rested = next((w for w in wire[started.n:] if w.way == "<" and w.t > second
                   and w.text in (f"{Cmd.ack},{Cmd.stop};", f"{Cmd.ack},{Cmd.rest};")), None)
    refused = [w.text for w in wire[started.n:] if w.way == "<" and w.command == Cmd.error]
    assert rested is not None, f"the board was not put to rest; it answered {refused}"
    assert rested.t - second < 5
    after = servo_writes(board, rested.t, resumed_at)
    assert all(REST_POSE.get(servo, degrees) == degrees for servo, degrees in after), after
    last = dict(servo_writes(board, second, resumed_at))
    assert {servo: last.get(servo) for servo in REST_POSE} == REST_POSE


# A run learnt on the simulator, whose trials take 2 s on the board as SLOW's do.
LEARNT = ["budget=2", "optimiser=random", "protocol.steps=50", "protocol.cycles=1", "protocol.rest_s=0",
          "protocol.step_period_s=0.04"]


@pytest.mark.parametrize("signals", [1, 2])
def test_ctrl_c_in_a_play_on_the_robot_stops_as_in_a_run_and_says_where_the_repetitions_are(board, tmp_path,
                                                                                             scripted, signals):
    learnt = run_gaitlab(*LEARNT, "hydra.run.dir=learnt", cwd=tmp_path)
    assert learnt.code == 0, learnt.stderr
    op = scripted(["play", "learnt", "--repeat", "3", "robot=serial", f"robot.port={board.link}", "console.review_s=0",
                   "robot.backoff_s=0.1", "--out", "played"], tmp_path, use_pty=True)
    assert "repeat 1/3" in op.expect("[ready]")
    started, _ = ctrl_c_in_the_trial(op, board)
    if signals == 2:
        op.interrupt()                               # while repetition 1 is still in flight
    assert op.finish(timeout=30) == 130
    errors, output = op.drain_errors(), op.drain_output()
    assert not [line for line in errors if "Traceback" in line or "resume" in line]  # a play has no resume
    record = read_record(tmp_path / "played" / "trials.mcap")
    assert record.complete
    if signals == 1:   # the repetition in flight played to its end and is recorded; the next was never offered
        board.wait_wire(lambda w: w.way == "<" and w.command == Cmd.play_done, after=started.n)
        assert [(p.event.number, p.event.outcome) for p in record.plays] == [(1, Outcome.OK)]
        assert not [line for line in output if "repeat 2/3" in line]
        assert any("the recommendation played 1 times on robot serial" in line for line in output), output
        assert errors[-1] == (f"gaitlab: stopped by Ctrl-C after 1 of 3 repetitions; they are in "
                              "played/trials.mcap")
    else:              # abandoned, recorded as such, and the board told to stop and rest
        assert [(p.event.number, p.event.outcome) for p in record.plays] == [(1, Outcome.ABORTED)]
        assert any(w.way == ">" and w.command == Cmd.stop for w in board.wire_log()[started.n:])
        assert errors[-1] == ("gaitlab: stopped by Ctrl-C; the repetition in flight was abandoned and the robot "
                              "told to rest; every repetition played is in played/trials.mcap")
