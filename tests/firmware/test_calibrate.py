"""``gaitlab calibrate`` end to end: the real command against the host-built firmware on a pty,
answered by a scripted operator, then a ``gaitlab robot=serial`` run that uses the saved limits
(seen on the wire log and in the run's record); and which limits win when several apply."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from firmware_support import servo_writes

from gaitlab.contracts import JointTable, Protocol
from gaitlab.errors import ConfigError, RobotError
from gaitlab.plugins.robots.serial import SerialConfig, SerialRobot
from gaitlab.plugins.robots.serial import limits as saved_limits
from gaitlab.plugins.robots.serial.protocol import Cmd
from gaitlab.plugins.robots.serial.robot import DEFAULT_MIN_DEG, JOINTS
from gaitlab.recording import read_record

SIM_BOARD = "sim000000001"  # the id gaitlab-sim reports by default
CALIBRATE = ["robot.backoff_s=0.1", "robot.calibrate_step_deg=10", "robot.calibrate_speed_deg_s=200",
             "--joint", "left.2"]


def limits_file() -> str:
    return os.path.join(os.environ["XDG_CONFIG_HOME"], "gaitlab", "limits", f"{SIM_BOARD}.json")


def test_calibrate_finds_and_saves_a_servos_limits_and_the_next_run_uses_them(board, tmp_path, scripted):
    op = scripted(["calibrate", "robot=serial", f"robot.port={board.link}", *CALIBRATE], tmp_path, use_pty=False)
    assert "left.2 (servo 1) moves from its rest angle 160 deg" in op.expect("[calibrate] left.2")
    start = board.wire_log()[-1].t
    assert "at 150 deg" in op.expect("[ask]")
    op.send("")                                   # further
    assert "at 140 deg" in op.expect("[ask]")
    op.send("")
    assert "at 130 deg" in op.expect("[ask]")
    op.send("b")                                  # too far: back one, 140 is the limit
    op.expect("[calibrate] towards higher")
    assert "at 170 deg" in op.expect("[ask]")
    op.send("s")                                  # 170 is the limit
    assert op.expect("[calibrate] left.2: limits") == "[calibrate] left.2: limits [140, 170] deg"
    op.expect("[ask] save [140, 170] for left.2? y/n")
    op.send("y")
    saved = op.expect("[calibrate] saved")
    assert limits_file() in saved
    assert op.finish() == 0
    end = board.wire_log()[-1].t

    moves = [degrees for _, servo, degrees in servo_writes(board.trace, start, end) if servo == 1]
    assert min(moves) == 130 and max(moves) == 170   # never past what the operator allowed
    assert max(abs(b - a) for a, b in zip(moves, moves[1:])) <= 4  # slowly: 200 deg/s in 20 ms ramps
    assert moves[-1] == 160                          # back at rest
    data = json.loads(open(limits_file()).read())
    assert data["board"] == SIM_BOARD
    assert (data["servos"]["1"]["min_deg"], data["servos"]["1"]["max_deg"]) == (140, 170)

    seen = len(board.wire_log())
    run = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "robot=serial", f"robot.port={board.link}", "budget=1",
                           "optimiser=random", "limits=clip", "protocol.steps=20", "protocol.cycles=1",
                           "protocol.rest_s=0", "protocol.step_period_s=0.005", "operator=off",
                           f"hydra.run.dir={run}"], capture_output=True, text=True, timeout=90, env=dict(os.environ))
    assert proc.returncode == 0, proc.stderr[-2000:]
    pushed = [w.text for w in board.wire_log()[seen:] if w.way == ">" and w.command == Cmd.set_limits]
    assert "29,1,140,170;" in pushed and "29,0,49,180;" in pushed  # calibrated left.2, default left.1
    record = read_record(run / "trials.mcap")
    robot = record.metadata["robot"]
    assert "'left.2': '[140, 170] calibrated'" in robot["limits"] and robot["limits_file"] == limits_file()
    knee = np.asarray(record.trials[0].telemetry.command_deg)[:, 1]
    assert knee.min() >= 140 and knee.max() <= 170  # the gait was clipped to the calibrated range

    # a play on the same board records the same calibrated limits (read once connected, as a run does)
    played = subprocess.run([sys.executable, "-m", "gaitlab", "play", str(run), "--repeat", "1", "operator=off",
                             "--out", str(tmp_path / "play")], capture_output=True, text=True, timeout=90,
                            env=dict(os.environ))
    assert played.returncode == 0, played.stderr[-2000:]
    robot = read_record(tmp_path / "play" / "trials.mcap").metadata["robot"]
    assert "'left.2': '[140, 170] calibrated'" in robot["limits"] and robot["limits_file"] == limits_file()


def write_limits(board_id: str, servo: int, low: int, high: int) -> None:
    saved_limits.save(saved_limits.limits_path("", board_id), board_id, servo, JOINTS[servo], low, high)


def robot_on(sim, **overrides) -> SerialRobot:
    return SerialRobot(SerialConfig(port=str(sim.link), backoff_s=0.1, **overrides))


def test_an_explicit_setting_wins_over_a_calibrated_one_and_describe_says_which_applied(sim):
    write_limits(SIM_BOARD, 1, 140, 170)
    with robot_on(sim) as robot:
        assert robot.joint_limits()["left.2"] == (140.0, 170.0)
        assert robot.describe()["limits"]["left.2"] == "[140, 170] calibrated"
        assert robot.describe()["limits"]["left.1"] == "[49, 180] default"
        robot.run_trial(JointTable(np.tile([90, 150, 90, 90, 150, 90], (4, 1)).astype(float), JOINTS),
                        Protocol(steps=4, step_period_s=0.01, cycles=1, rest_s=0.0), 0)
        with pytest.raises(RobotError, match=r"left\.2 \(servo 1\) at 100 deg is outside its limits \[140, 170\] "
                                             r"\(calibrated\)"):
            robot.run_trial(JointTable(np.tile([90, 100, 90, 90, 150, 90], (4, 1)).astype(float), JOINTS),
                            Protocol(steps=4, step_period_s=0.01, cycles=1, rest_s=0.0), 0)
    explicit = list(DEFAULT_MIN_DEG)
    explicit[1] = 100
    with robot_on(sim, servo_min_deg=explicit) as robot:
        assert robot.joint_limits()["left.2"] == (100.0, 180.0)
        assert robot.describe()["limits"]["left.2"] == "[100, 180] robot.servo_min_deg/servo_max_deg"
    with robot_on(sim, limits_file="off") as robot:
        assert robot.joint_limits()["left.2"] == (59.0, 180.0)
        assert robot.describe()["limits_file"] == "off"


def test_a_limits_file_of_another_board_is_refused(sim, tmp_path):
    other = tmp_path / "other.json"
    saved_limits.save(other, "246f28a1b2c4", 1, "left.2", 140, 170)
    with pytest.raises(RobotError, match=r"the limits file .*other\.json is for board '246f28a1b2c4', but the board "
                                         r"connected is 'sim000000001'; calibrate this board"):
        robot_on(sim, limits_file=str(other)).connect()


def test_calibrate_stops_cleanly_when_the_operators_input_ends(sim, tmp_path, scripted):
    op = scripted(["calibrate", "robot=serial", f"robot.port={sim.link}", *CALIBRATE], tmp_path, use_pty=False)
    op.expect("[ask]")
    op.close_input()
    assert op.finish() == 2
    errors = op.drain_errors()
    assert any("the operator's input ended before the calibration did; nothing was saved" in e for e in errors)
    assert not os.path.exists(limits_file())


def test_a_robot_that_cannot_be_calibrated_says_so(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "calibrate", "robot=pymunk", "--joint", "left.2"],
                          capture_output=True, text=True, timeout=90, env=dict(os.environ), cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("gaitlab: error: robot 'pymunk' cannot be calibrated; gaitlab calibrate works with "
                                   "robots that move real servos (robot=serial)")


def test_ctrl_c_in_a_calibration_says_nothing_was_saved_and_rests_the_robot(board, tmp_path, scripted):
    op = scripted(["calibrate", "robot=serial", f"robot.port={board.link}", *CALIBRATE], tmp_path, use_pty=True)
    assert "at 150 deg" in op.expect("[ask]")
    mark = len(board.wire_log()) - 1
    op.interrupt()                                # Ctrl-C while the operator looks at the leg
    assert op.finish(timeout=30) == 130
    errors = op.drain_errors()
    assert errors == ["gaitlab calibrate: stopped by Ctrl-C; nothing was saved and the robot was told to rest"]
    board.wait_wire(lambda w: w.way == ">" and w.command == Cmd.stop, after=mark, timeout=5)
    assert not os.path.exists(limits_file())


def test_a_named_limits_file_that_is_not_there_stops_a_run_but_a_calibration_starts_it(sim, tmp_path, scripted):
    """A typo in robot.limits_file would run the robot on the wider default limits without a word."""
    missing = tmp_path / "limits-typo.json"
    with pytest.raises(ConfigError, match=r"robot\.limits_file=.*limits-typo\.json: there is no such file; fix the "
                                          r"path, calibrate the board into it") as caught:
        robot_on(sim, limits_file=str(missing)).connect()
    assert "\n" not in str(caught.value)
    op = scripted(["calibrate", "robot=serial", f"robot.port={sim.link}", f"robot.limits_file={missing}",
                   *CALIBRATE, "--yes"], tmp_path, use_pty=False)
    op.expect("[ask]")
    op.send("s")                                  # the lower limit: where it is
    op.expect("[ask]")
    op.send("s")                                  # the upper limit
    assert str(missing) in op.expect("[calibrate] saved")
    assert op.finish() == 0
    with robot_on(sim, limits_file=str(missing)) as robot:   # now there: the run uses it
        assert robot.describe()["limits_file"] == str(missing)
