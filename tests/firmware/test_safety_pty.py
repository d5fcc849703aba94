"""What the board does when things go wrong, through a real pseudo-terminal against the host-built
firmware: its loop stalls (late steps are skipped, never played back to back, and the host
judges the trial), its loop hangs (the loop watchdog restarts it into the rest pose), and a
flood of bytes (dropped past the receive buffer, as a UART or the Bluetooth stack does)."""

from __future__ import annotations


import threading
import time

import numpy as np
from firmware_support import walking_table
import pytest
import serial
from firmware_support import servo_writes

from gaitlab.checks import check_telemetry
from gaitlab.contracts import JointTable, Protocol
from gaitlab.errors import LinkFaultError
from gaitlab.plugins.robots.serial import SerialConfig, SerialRobot
from gaitlab.plugins.robots.serial.robot import JOINTS

STEPS = Protocol(steps=20, step_period_s=0.02, cycles=2, rest_s=0.0)  # 40 steps, 0.8 s




def robot_on(sim, **overrides) -> SerialRobot:
    return SerialRobot(SerialConfig(port=str(sim.link), backoff_s=0.1, **overrides))


def trial_with_hang(robot: SerialRobot, board, ms: int, after_s: float = 0.25):  # type: ignore[no-untyped-def]
    """Run a trial; ``after_s`` into it the board's loop hangs for ``ms``. (telemetry or the
    LinkFaultError raised, when the hang began)"""
    began: list[float] = []

    def hang() -> None:
        time.sleep(after_s)
        began.append(board.hang(ms))

    thread = threading.Thread(target=hang)
    thread.start()
    try:
        result = robot.run_trial(walking_table(20), STEPS, 0)
    except LinkFaultError as fault:
        result = fault
    finally:
        thread.join()
    return result, began[0]


def test_a_trial_that_skipped_steps_after_a_stall_passes_the_telemetry_check(board):
    """The conformance rule allows exactly the steps the robot says it skipped (rows played +
    skipped = steps x cycles), each row played being its step's row of the table."""
    with robot_on(board) as robot:
        tel, _ = trial_with_hang(robot, board, 100)
        assert tel.info["skipped_steps"] > 0, tel.info
        check_telemetry(robot, tel, walking_table(20), STEPS)


def test_a_stalled_loop_skips_to_the_step_the_clock_says_and_the_host_judges_the_trial(board):
    with robot_on(board, max_skipped_steps=5) as robot:
        tel, began = trial_with_hang(robot, board, 300)
        # The board never replays the missed steps at loop speed: right after the stall one row
        # of writes goes out (the step due now), the next a period later.
        after = [w for w in servo_writes(board.trace, began + 0.3, began + 0.32) if w[1] == 0]
        assert 1 <= len(after) <= 2, after
        skipped = tel.info["skipped_steps"]
        assert 10 <= skipped <= 20, tel.info  # a 300 ms stall at 20 ms steps
        assert tel.info["steps_played"] + skipped == 40 and len(tel.command_deg) == tel.info["steps_played"]
        assert np.all(np.diff(tel.command_t) > 0) and np.diff(tel.command_t).max() > 0.25  # the gap, not a burst
        assert tel.outcome == "suspect"
        assert tel.reason.startswith(f"{skipped} of 40 steps were skipped") and "max_skipped_steps=5" in \
            tel.reason
    with robot_on(board, max_skipped_steps=5, skipped_outcome="link_fault") as robot:
        tel, _ = trial_with_hang(robot, board, 300)
        assert tel.outcome == "link_fault"
    with robot_on(board) as robot:  # 10 by default: a short stall is recorded, not judged
        tel, _ = trial_with_hang(robot, board, 100)
        assert 3 <= tel.info["skipped_steps"] <= 10 and "outcome" not in tel.info


def test_a_hung_loop_restarts_the_board_into_the_rest_pose(board):
    rest = {SerialConfig().servo_map[j]: a for j, a in SerialConfig().rest_pose_deg.items()}
    with robot_on(board, reconnect_attempts=8) as robot:
        fault, began = trial_with_hang(robot, board, 3500)
        assert isinstance(fault, LinkFaultError), fault  # silent while it moved: a link fault, recovered
        assert "failed while the robot was moving" in str(fault) and "(reconnect after" in str(fault)
        reset = board.wait_wire(lambda w: w.way == "*" and w.text == "reset: loop watchdog", timeout=1)
        assert began + 3.4 < reset.t < began + 4.5
        booted = servo_writes(board.trace, reset.t - 0.01, reset.t + 0.05)
        assert {servo: degrees for _, servo, degrees in booted if servo in rest} == rest  # the rest pose at boot
        again = robot.run_trial(walking_table(20), STEPS, 1)
        assert again.info["steps_played"] + again.info["skipped_steps"] == 40


def test_a_flood_is_dropped_past_the_receive_buffer_and_the_board_answers_at_once(board):
    with serial.Serial(str(board.link), 115200, timeout=0, write_timeout=0) as port:
        flood_until, sent = time.monotonic() + 1.5, 0
        while time.monotonic() < flood_until:  # as fast as the pty takes it, no ';' (one over-long message)
            try:
                sent += port.write(b"1" * 4096)
            except serial.SerialTimeoutException:
                time.sleep(0.001)
        asked = time.monotonic()
        got = b""
        while b"too long" not in got and time.monotonic() < asked + 10:  # the flood's end, once the board reads it
            port.write(b";")
            got += port.read(4096)
            time.sleep(0.005)
        answered = time.monotonic() - asked
        port.write(b"11;")
        deadline = time.monotonic() + 2
        while b"12,gaitlab-fw" not in got and time.monotonic() < deadline:
            got += port.read(4096)
    assert sent > 1_000_000, sent  # a real flood
    assert answered < 0.3, f"the board read the flood's end {answered:.2f} s after it"
    assert b"12,gaitlab-fw" in got, got[-200:]
    assert any(w.way == "*" and w.text.startswith("dropped ") for w in board.wire_log())
    rss_kb = int(next(line.split()[1] for line in open(f"/proc/{board.proc.pid}/status") if line.startswith("VmRSS")))
    assert rss_kb < 50_000, f"the simulator holds {rss_kb} kB after the flood"


@pytest.mark.parametrize("bad", ["--board-id=x", "--rx-buffer=10"])
def test_the_simulators_new_options_refuse_bad_values(sim_binary, tmp_path, bad):
    import subprocess

    option, value = bad.split("=")
    proc = subprocess.run([str(sim_binary), "--link", str(tmp_path / "tty"), option, value if value != "x" else "a b"],
                          capture_output=True, text=True, timeout=10)
    assert proc.returncode == 2 and option in proc.stderr


def test_the_board_reports_its_id(sim_binary, tmp_path):
    from firmware_support import Simulator

    sim = Simulator(sim_binary, tmp_path / "tty", extra=("--board-id", "bench-7")).start()
    try:
        with robot_on(sim) as robot:
            assert robot.describe()["board_id"] == "bench-7"
    finally:
        sim.stop()



def test_a_board_that_restarted_between_trials_gets_this_runs_limits_again_before_it_moves(board):
    """A restart keeps the link (a brown-out, the loop watchdog) but drops the limits pushed at
    connect back to the compiled ones: the next attempt notices, and sets them again first."""
    from gaitlab.plugins.robots.serial.protocol import Cmd

    low, high = list(SerialConfig().servo_min_deg), list(SerialConfig().servo_max_deg)
    low[1], high[1] = 60, 170                      # left.2 narrower than the board's compiled [59, 180]
    with robot_on(board, servo_min_deg=low, servo_max_deg=high) as robot:
        assert robot.run_trial(walking_table(20), STEPS, 0).faults == []
        board.hang(3500)                           # between trials: past 3 s the loop watchdog restarts the board
        board.wait_wire(lambda w: w.way == "*" and w.text == "reset: loop watchdog", timeout=10)
        mark = len(board.wire_log()) - 1
        again = robot.run_trial(walking_table(20), STEPS, 1)
        assert [f["recovery"] for f in again.faults] == ["configured again"], again.faults
        assert "had restarted: it held [59, 180] for left.2 (servo 1), not the [60, 170]" in again.faults[0]["fault"]
        wire = board.wire_log()[mark + 1:]
        pushed = next(w for w in wire if w.way == ">" and w.text.startswith("29,1,"))
        played = next(w for w in wire if w.way == ">" and w.command == Cmd.play)
        assert pushed.text.rstrip(";") == "29,1,60,170" and pushed.n < played.n   # before the robot moved
        assert robot.run_trial(walking_table(20), STEPS, 2).faults == []         # and once only
