"""SerialRobot against the host-built firmware on a pty: play and stream trials, link faults, errors."""

from __future__ import annotations

import errno
import os
import select
import signal
import threading
import time

import numpy as np
from firmware_support import walking_table
import pytest
import serial

from firmware_support import played_whole
from helpers import run_gaitlab

from gaitlab.checks import check_robot, sample_table
from gaitlab.contracts import JointTable, Protocol
from gaitlab.errors import LinkFaultError, RobotError
from gaitlab.plugins.robots.serial import SerialConfig, SerialRobot
from gaitlab.plugins.robots.serial.link import port_error
from gaitlab.plugins.robots.serial.robot import DEFAULT_MAX_DEG, JOINTS

FAST = Protocol(steps=20, step_period_s=0.02, cycles=2, rest_s=0.0)




def robot_on(sim, **overrides) -> SerialRobot:
    return SerialRobot(SerialConfig(port=str(sim.link), backoff_s=0.1, **overrides))


def test_play_mode_trial(sim):
    with robot_on(sim) as robot:
        assert robot.describe()["firmware"] == "gaitlab-fw"
        tel = robot.run_trial(walking_table(20), FAST, 0)
    table = np.tile(np.rint(walking_table(20).angles), (2, 1))
    played = played_whole(tel, 40)
    if played == 40:
        assert np.allclose(tel.command_deg, table)
    else:  # a stall made the board skip a step: every row played is still the table's
        assert all(any(np.allclose(row, t) for t in table) for row in tel.command_deg)
    # a sample at the start and one a step played (a skipped step sends none)
    assert tel.encoder_counts.dtype.kind == "i" and tel.encoder_counts.shape == (played + 1, 2)
    assert tel.encoder_t[-1] == pytest.approx(FAST.gait_s, abs=0.005)
    assert np.abs(tel.command_t - np.arange(40) * 0.02).max() < 0.02  # the board's clock
    left, right = tel.final_counts
    assert left > 20 and right > 20
    assert tel.faults == [] and tel.info["attempts"] == 1
    assert tel.signals["imu"].values.shape[1] == 6


def test_stream_mode_trial(sim):
    with robot_on(sim, mode="stream") as robot:
        tel = robot.run_trial(walking_table(20), FAST, 0)
    played_whole(tel, 40)
    assert tel.info["clock"] == "host"
    assert len(tel.encoder_t) >= 20
    assert min(tel.final_counts) > 20


@pytest.mark.parametrize("mode", ["play", "stream"])
def test_samples_are_handed_out_as_the_lines_arrive_and_match_the_telemetry(sim, mode):
    """The live view's counts: each sample reaches the sink while the trial plays, not at its end."""
    handed: list[tuple[float, np.ndarray, np.ndarray]] = []
    with robot_on(sim, mode=mode) as robot:
        started = time.monotonic()
        tel = robot.run_trial(walking_table(20), FAST, 0,
                              samples=lambda t, counts: handed.append((time.monotonic() - started, t, counts)))
        ended = time.monotonic() - started
    t = np.concatenate([h[1] for h in handed])
    counts = np.concatenate([h[2] for h in handed])
    assert len(handed) >= 20 and handed[0][0] < ended - FAST.gait_s / 2  # the first long before the end
    kept = np.isin(tel.encoder_t, t)   # every sample the trial kept was handed out, with its counts
    assert kept.all()
    assert np.array_equal(counts[np.searchsorted(t, tel.encoder_t)], tel.encoder_counts)


@pytest.mark.parametrize("mode", ["play", "stream"])
def test_conformance_over_the_pty(sim, mode):
    # Stream mode's steps are timed by this (shared) host: 20 ms, so a scheduling hiccup seldom
    # makes it skip a step (the check allows the steps a trial says it skipped).
    period = 0.02 if mode == "stream" else 0.005
    check_robot(robot_on(sim, mode=mode), sample_table(JOINTS, 20),
                Protocol(steps=20, step_period_s=period, cycles=1, rest_s=0.0))


def test_full_size_table_fits_and_plays(sim):
    protocol = Protocol(steps=200, step_period_s=0.005, cycles=1, rest_s=0.0)
    with robot_on(sim) as robot:
        tel = robot.run_trial(walking_table(200), protocol, 0)
    # A stall of this shared machine may make the board skip a step (5 ms each): never play it late.
    assert tel.info["steps_played"] + tel.info["skipped_steps"] == 200 and tel.info["skipped_steps"] <= 10
    assert tel.command_deg.shape == (tel.info["steps_played"], 6)
    assert np.all(np.diff(tel.command_t) > 0)


def test_firmware_killed_while_the_robot_moves_is_a_link_fault_and_the_link_is_back_for_the_next(sim):
    protocol = Protocol(steps=20, step_period_s=0.02, cycles=3, rest_s=0.0)
    with robot_on(sim, reconnect_attempts=12, backoff_max_s=1.0) as robot:
        first = robot.run_trial(walking_table(20), protocol, 0)

        def crash_and_restart():
            time.sleep(0.4)
            sim.kill()
            time.sleep(0.6)
            sim.start()

        thread = threading.Thread(target=crash_and_restart)
        thread.start()
        try:
            with pytest.raises(LinkFaultError) as fault:  # not retried here: the robot may be anywhere
                robot.run_trial(walking_table(20), protocol, 1)
        finally:
            thread.join()  # so the fixture stops the restarted simulator
        message = str(fault.value)
        assert "\n" not in message and "failed while the robot was moving" in message and "reset it" in message
        assert "lost the link" in message or "silent" in message
        assert "(reconnect after" in message  # recovered for the next attempt
        again = robot.run_trial(walking_table(20), protocol, 1)  # the runner's retry, after the operator's reset
    played_whole(first, 60)
    played_whole(again, 60)
    assert again.faults == []


def test_silent_board_while_moving_is_a_link_fault(sim):
    protocol = Protocol(steps=20, step_period_s=0.02, cycles=2, rest_s=0.0)
    with robot_on(sim, silence_s=0.3) as robot:
        def freeze():
            time.sleep(0.3)
            sim.proc.send_signal(signal.SIGSTOP)  # out of radio range: the port stays open, nothing comes
            time.sleep(1.0)
            sim.proc.send_signal(signal.SIGCONT)

        thread = threading.Thread(target=freeze)
        thread.start()
        try:
            with pytest.raises(LinkFaultError, match="failed while the robot was moving.*(silent|watchdog)"):
                robot.run_trial(walking_table(20), protocol, 0)
        finally:
            thread.join()
        played_whole(robot.run_trial(walking_table(20), protocol, 1), 40)


def test_a_link_that_stays_down_past_the_reconnect_budget_is_a_link_fault(sim):
    with robot_on(sim, reconnect_attempts=2, connect_timeout_s=0.3) as robot:
        sim.kill()
        # gone as an unplugged USB board's port is: the dead board's /dev/pts number may be handed
        # to another test's board meanwhile, which a reconnect through the link would then find
        sim.link.unlink()
        with pytest.raises(LinkFaultError, match=r"2 reconnects over .* failed"):
            robot.run_trial(walking_table(20), FAST, 0)
        with pytest.raises(LinkFaultError, match=r"2 reconnects over .* failed"):
            robot.rest(0.0)


def test_garbage_on_the_line_garbles_a_command_and_the_trial_is_retried(sim):
    with robot_on(sim) as robot:
        with serial.Serial(str(sim.link), timeout=0) as noise:  # a second writer on the line
            noise.write(b"\x00\xffgarbage\x7f")  # left half-received in the board
            time.sleep(0.05)
        tel = robot.run_trial(walking_table(20), FAST, 0)
    assert len(tel.faults) == 1  # before the robot moved (upload): retried inside the trial
    assert "malformed" in tel.faults[0]["fault"] and not tel.faults[0]["moving"]
    played_whole(tel, 40)


def test_host_refuses_angles_outside_its_limits(sim):
    limits = [170] + DEFAULT_MAX_DEG[1:]
    with robot_on(sim, servo_max_deg=limits) as robot:
        table = JointTable(np.tile([175.0, 90, 90, 90, 90, 90], (4, 1)), JOINTS)
        with pytest.raises(RobotError, match=r"left\.1 \(servo 0\) at 175 deg is outside its limits \[49, 170\]"):
            robot.run_trial(table, FAST, 0)


def test_missing_port_lists_the_ports_that_exist(tmp_path):
    with pytest.raises(RobotError, match=r"serial port .*nope does not exist; (ports present|no serial ports)"):
        SerialRobot(SerialConfig(port=str(tmp_path / "nope"), reconnect_attempts=0)).connect()


def test_permission_denied_says_how_to_fix_it():
    message = str(port_error("/dev/ttyUSB0", serial.SerialException(errno.EACCES, "Permission denied")))
    assert "permission denied opening /dev/ttyUSB0" in message and "dialout" in message


class FakeBoard:
    """A pty whose 'board' answers identify with ``answer`` (None: never answers; HANG_UP: the
    board dies on it, its end of the pty closed)."""

    HANG_UP = b"hang up"

    def __init__(self, answer: bytes | None):
        self.answer = answer
        self.hung_up = False
        self.master, self.slave = os.openpty()
        self.path = os.ttyname(self.slave)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._serve)
        self.thread.start()

    def _serve(self) -> None:
        buffer = b""
        while not self.stop.is_set():
            if not select.select([self.master], [], [], 0.02)[0]:
                continue
            buffer += os.read(self.master, 256)
            if b"11;" in buffer and self.answer == self.HANG_UP:
                os.close(self.master)
                self.hung_up = True
                return
            if b"11;" in buffer and self.answer is not None:
                os.write(self.master, self.answer)
                buffer = b""

    def close(self) -> None:
        self.stop.set()
        self.thread.join()  # before closing, so its fd number cannot be reused under it
        if not self.hung_up:
            os.close(self.master)
        os.close(self.slave)


@pytest.mark.parametrize("answer, match", [
    (None, "no gaitlab firmware answered on .* within 0.5 s; check that the board is powered and flashed"),
    (b"12,other-fw,1,10,6000,0;\r\n", "runs firmware 'other-fw', not 'gaitlab-fw'; flash the gaitlab firmware"),
    (b"12,gaitlab-fw,7,10,6000,0,abc;\r\n", "speaks protocol version 7, this gaitlab speaks 3"),
    (b"12,gaitlab-fw,2,10,6000,0;\r\n", "speaks protocol version 2, this gaitlab speaks 3; flash the firmware"),
])
def test_wrong_or_no_firmware_is_refused_clearly(answer, match):
    board = FakeBoard(answer)
    try:
        with pytest.raises(RobotError, match=match):
            SerialRobot(SerialConfig(port=board.path, connect_timeout_s=0.5)).connect()
    finally:
        board.close()


def test_a_board_that_dies_while_connecting_is_one_line_with_a_fix():
    board = FakeBoard(FakeBoard.HANG_UP)
    try:
        with pytest.raises(RobotError, match=r"lost the link to .*, while connecting; check that the board is powered"):
            SerialRobot(SerialConfig(port=board.path, connect_timeout_s=0.5, reconnect_attempts=0)).connect()
    finally:
        board.close()


def test_a_second_process_is_refused_the_port_a_robot_holds_and_takes_none_of_its_replies(sim, outside):
    with robot_on(sim) as robot:
        intruder = run_gaitlab("robot=serial", f"robot.port={sim.link}", "budget=1", "operator=off",
                               "hydra.run.dir=intruder", cwd=outside)
        assert intruder.code == 2, intruder.stdout + intruder.stderr
        line = intruder.stderr.strip().splitlines()[-1]
        assert f"serial port {sim.link} is in use by process {os.getpid()}" in line and "then run again" in line
        assert f"process {sim.proc.pid} " not in line   # the board's own end of the line holds no lock
        assert "Traceback" not in intruder.stderr
        tel = robot.run_trial(walking_table(20), FAST, 0)   # the holder's link is untouched
    assert tel.faults == [] and min(tel.final_counts) > 20


def test_gaitlab_check_runs_the_serial_robot_s_checks_over_the_pty(sim, outside):
    result = run_gaitlab("check", "robot", "serial", cwd=outside, env={"GAITLAB_SERIAL_PORT": str(sim.link)})
    assert result.code == 0, result.stdout + result.stderr
    assert result.stdout.splitlines() == ["ok: robot 'serial' (gaitlab 0.1.0)",
                                          "checked 1 plugin: 1 passed, 0 failed, 0 skipped; 0 warnings"]
