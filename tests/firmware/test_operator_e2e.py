"""The operator console end to end: ``gaitlab robot=serial`` against the host-built firmware on a
pseudo-terminal, driven by a scripted operator through a pseudo-terminal (the run) and a pipe (the
resume). The operator marks a trial invalid, pauses and resumes, adds a note, quits mid-run, and
``gaitlab resume`` finishes the run with nothing lost or repeated."""

from __future__ import annotations

import re
import time

from gaitlab.plugins.robots.serial.protocol import Cmd
from gaitlab.recording import read_record
from helpers import run_gaitlab

QUICK = ["optimiser=random", "limits=clip", "protocol.steps=40", "protocol.cycles=1", "protocol.rest_s=0",
         "protocol.step_period_s=0.005", "console.review_s=2", "robot.backoff_s=0.1"]


def test_scripted_operator_marks_pauses_quits_and_resume_finishes(sim, tmp_path, scripted):
    run = tmp_path / "run"
    op = scripted(["robot=serial", f"robot.port={sim.link}", "budget=4", *QUICK, f"hydra.run.dir={run}"],
                  tmp_path, use_pty=True)
    assert "trial 1/4, best -," in op.expect("[ready]")   # nothing told yet: no best, not "nan"
    op.send("")                                   # trial 1: ready
    op.expect("[review] trial 1 attempt 1")
    op.send("")                                   # it stands
    assert re.search(r"trial 2/4, best -?\d", op.expect("[ready]"))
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
    assert [t.event.number for t in cut.trials] == [1, 2, 3] and cut.recommendation is None and cut.complete
    assert [(a.event.number, a.event.outcome.value, a.event.reason) for a in cut.attempts] == \
        [(2, "invalid", "operator: toppled")]
    assert cut.trials[1].event.attempt == 2 and cut.trials[1].event.note == "battery swapped"

    again = scripted(["resume", str(run)], tmp_path, use_pty=False)  # the operator's input is a pipe
    assert "trial 4/4" in again.expect("[ready]")
    again.send("")
    again.expect("[review] trial 4 attempt 1")
    again.send("")
    assert again.finish() == 0
    done = read_record(run / "trials.mcap")
    assert [t.event.number for t in done.trials] == [1, 2, 3, 4]  # nothing lost, nothing repeated
    assert [(t.event.policy, t.event.fitness) for t in done.trials[:3]] == \
        [(t.event.policy, t.event.fitness) for t in cut.trials]
    assert len(done.attempts) == 1 and done.recommendation is not None and done.complete
    assert done.metadata["resume"]["count"] == "1"


def test_after_a_link_fault_while_moving_the_operator_resets_the_robot_before_the_retry(sim, tmp_path, scripted):
    """The board dies while the robot plays a trial: that attempt is a recorded link_fault, and the
    console asks for a reset (the robot may be anywhere) before the gait runs again."""
    run = tmp_path / "run"
    slow = [a for a in QUICK if not a.startswith("protocol.step_period_s")] + ["protocol.step_period_s=0.03",
                                                                               "console.review_s=0"]
    op = scripted(["robot=serial", f"robot.port={sim.link}", "budget=1", *slow, "robot.reconnect_attempts=20",
                   "robot.backoff_max_s=0.5", f"hydra.run.dir={run}"], tmp_path, use_pty=True)
    assert "trial 1/1" in op.expect("[ready]")
    op.send("")
    time.sleep(0.6)  # inside the 1.2 s trial
    sim.kill()
    sim.start()
    retry = op.expect("[ready]", timeout=60)
    assert "trial 1/1 attempt 2" in retry and "after link_fault" in retry and "the robot may be anywhere" in retry
    op.send("")
    assert op.finish() == 0
    record = read_record(run / "trials.mcap")
    assert [(a.event.number, a.event.outcome.value) for a in record.attempts] == [(1, "link_fault")]
    assert record.trials[0].event.attempt == 2 and record.trials[0].event.outcome.value == "ok"


def test_a_trial_marked_invalid_replays_invalid_though_the_board_skipped_steps_in_it(board, tmp_path, scripted):
    """The replay robot knows a logged attempt by its commands: a board that stalled skipped steps
    (its rows after the stall are later steps), and the replay still finds the attempt, so the
    operator's verdict on it is given again and the replay tells what the run told."""
    run = tmp_path / "run"
    op = scripted(["robot=serial", f"robot.port={board.link}", "budget=2", "optimiser=random", "limits=clip",
                   "protocol.steps=50", "protocol.cycles=1", "protocol.rest_s=0", "protocol.step_period_s=0.02",
                   "console.review_s=10", "robot.max_skipped_steps=40", "exploits.enabled=false",
                   "outcomes.invalid.retries=0", "outcomes.invalid.penalty=-500", f"hydra.run.dir={run}"],
                  tmp_path, use_pty=True)
    op.expect("[ready] trial 1/2")
    mark = len(board.wire_log()) - 1
    op.send("")
    board.wait_wire(lambda w: w.way == ">" and w.command == Cmd.play, after=mark)
    time.sleep(0.2)
    board.hang(200)                               # the board's loop stalls mid-trial: it skips the steps it missed
    op.expect("[review] trial 1 attempt 1")
    op.send("i slipped")
    op.expect("[ready] trial 2/2")
    op.send("")
    op.expect("[review] trial 2 attempt 1")
    op.send("")
    assert op.finish() == 0, op.drain_errors()
    logged = read_record(run / "trials.mcap")
    assert logged.trials[0].event.info["skipped_steps"] >= 5, logged.trials[0].event.info

    replayed = run_gaitlab("robot=replay", f"robot.log={run / 'trials.mcap'}", "hydra.run.dir=replayed", cwd=tmp_path)
    assert replayed.code == 0, replayed.stderr
    again = read_record(tmp_path / "replayed" / "trials.mcap")
    decisions = [(t.event.outcome.value, t.event.action.value, t.event.told) for t in logged.trials]
    assert decisions[0] == ("invalid", "penalise", -500.0)
    assert [(t.event.outcome.value, t.event.action.value, t.event.told) for t in again.trials] == decisions
    assert [t.event.info["replay"]["answer"] for t in again.trials] == ["logged", "logged"]
    assert "replay: answers 2 logged, 0 repeat, 0 nearest" in replayed.stdout
    # the replayed attempt played the steps the board played, at the board's times
    assert again.trials[0].telemetry.command_deg.tolist() == logged.trials[0].telemetry.command_deg.tolist()
    assert again.trials[0].telemetry.command_t.tolist() == logged.trials[0].telemetry.command_t.tolist()


def test_an_attempt_that_did_not_end_ok_is_not_offered_to_be_marked_invalid(sim, tmp_path, scripted):
    """Only an ok attempt can be marked invalid (the outcome rule decides the others): the console
    neither offers it for a refused one nor says it marked one it did not."""
    run = tmp_path / "run"
    op = scripted(["robot=serial", f"robot.port={sim.link}", "budget=1", *QUICK, "limits=refuse", "gait.low_deg=0",
                   "gait.high_deg=30", f"hydra.run.dir={run}"], tmp_path, use_pty=True)
    op.expect("[ready] trial 1/1")
    op.send("")
    review = op.expect("[review] trial 1 attempt 1")
    assert "not measured, refused (" in review
    assert review.endswith("; it stands as recorded (only an ok attempt can be marked invalid)")
    op.send("i it fell")                          # typed anyway: said to mark nothing
    assert op.finish() == 0, op.drain_errors()
    output = op.drain_output()
    assert not [line for line in output if line.startswith("[invalid]")]
    trial = read_record(run / "trials.mcap").trials[0].event
    assert (trial.outcome.value, trial.stage.value, trial.action.value) == ("refused", "limits", "penalise")


def test_no_input_at_all_stops_a_run_and_a_calibration_as_the_end_of_input_does(sim, tmp_path):
    """Started with its stdin closed (a service, a script run with <&-), the console has no input:
    the run stops cleanly before its first trial and says so, the calibration ends in one line."""
    import os
    import subprocess
    import sys

    def without_stdin(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "gaitlab", *args], cwd=tmp_path,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=60,
                              preexec_fn=lambda: os.close(0))

    run = tmp_path / "run"
    ran = without_stdin("robot=serial", f"robot.port={sim.link}", "budget=2", *QUICK, f"hydra.run.dir={run}")
    assert ran.returncode == 0 and "Traceback" not in ran.stderr, ran.stderr
    assert ran.stderr.strip().splitlines()[-1] == (f"gaitlab: stopped (the operator's input ended) after 0 trials; every "
                                                   f"finished trial is in {run}/trials.mcap; `gaitlab resume {run}` "
                                                   f"continues")
    assert read_record(run / "trials.mcap").complete
    calibrated = without_stdin("calibrate", "robot=serial", f"robot.port={sim.link}", "robot.backoff_s=0.1",
                               "--joint", "left.2")
    assert calibrated.returncode == 2 and "Traceback" not in calibrated.stderr, calibrated.stderr
    assert calibrated.stderr.strip() == ("gaitlab: error: gaitlab calibrate: the operator's input ended before the "
                                         "calibration did; nothing was saved and the robot is at rest")
