"""The configured joint limits are enforced by the board (set_limits at connect), not only by the host."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from firmware_support import walking_table
import pytest
from firmware_support import FIRMWARE, Simulator, played_whole, simulator_binary

from gaitlab.contracts import JointTable, Protocol
from gaitlab.errors import ConfigError, RobotError
from gaitlab.plugins.robots.serial import SerialConfig, SerialRobot
from gaitlab.plugins.robots.serial.link import Link
from gaitlab.plugins.robots.serial.protocol import Cmd, Message, encode
from gaitlab.plugins.robots.serial.robot import DEFAULT_MAX_DEG, DEFAULT_MIN_DEG, JOINTS

FAST = Protocol(steps=20, step_period_s=0.01, cycles=1, rest_s=0.0)
OUTSIDE = ("3", "10", "angle outside the servo's limits")


def defaults_with(base: list[int], **by_servo: int) -> list[int]:
    """The default limits with some servos' entries changed: ``defaults_with(DEFAULT_MAX_DEG, s1=150)``."""
    out = list(base)
    for key, value in by_servo.items():
        out[int(key[1:])] = value
    return out


def narrow_binary() -> Path:
    """``gaitlab-sim-narrow``: the simulator built with compiled limits of 20-160 deg on every servo."""
    binary = simulator_binary().with_name("gaitlab-sim-narrow")  # built beside gaitlab-sim
    if not binary.exists():
        build = FIRMWARE / "build"
        if not (build / "CMakeCache.txt").exists():
            subprocess.run(["cmake", "-S", str(FIRMWARE), "-B", str(build)], check=True, capture_output=True,
                           timeout=300)
        subprocess.run(["cmake", "--build", str(build), "--target", "gaitlab-sim-narrow"], check=True,
                       capture_output=True, timeout=600)
        binary = build / "gaitlab-sim-narrow"
    return binary


@pytest.fixture
def narrow_sim(tmp_path):
    simulator = Simulator(narrow_binary(), tmp_path / "ttyNARROW").start()
    yield simulator
    simulator.stop()


def robot_on(sim, **overrides) -> SerialRobot:
    return SerialRobot(SerialConfig(port=str(sim.link), backoff_s=0.1, **overrides))


def raw(link: Link, *messages: bytes) -> list[tuple[str, tuple[str, ...]]]:
    """Send ``messages`` as they are (no host check), then hello; what the board said before its answer."""
    link.drain()  # late replies of a trial (imu_return)
    link.send(*messages, encode(Cmd.hello))
    replies: list[Message] = []
    while True:
        message = link.poll(2.0)
        assert message is not None, f"the board did not answer hello after {messages}"
        if message.command == Cmd.hello_return:
            return [(m.name, m.args) for m in replies]
        replies.append(message)




# Inside the compiled limits and around the rest pose (left 90/160/90, right 90/20/90).
NARROW = {"servo_min_deg": [60, 70, 60, 10, 10, 10, 0, 0, 0, 0],
          "servo_max_deg": [170, 170, 170, 120, 110, 120, 180, 180, 180, 180]}


def test_the_board_refuses_a_raw_set_servo_outside_the_configured_limits(sim):
    with robot_on(sim, **NARROW) as robot:
        assert raw(robot.link, encode(Cmd.set_servo, 0, 55)) == [("error", OUTSIDE)]   # inside 49-180 compiled
        assert raw(robot.link, encode(Cmd.set_servo, 3, 125)) == [("error", OUTSIDE)]  # inside 0-131 compiled
        assert raw(robot.link, encode(Cmd.set_servo, 0, 60), encode(Cmd.set_servo, 3, 120)) == []
        assert raw(robot.link, encode(Cmd.set_rest, 0, 55)) == [("error", ("22", *OUTSIDE[1:]))]
        assert raw(robot.link, encode(Cmd.table_begin, 1, 0), encode(Cmd.table_rows, 0, 175)) == \
            [("ack", ("14", "1")), ("error", ("15", *OUTSIDE[1:]))]
        assert raw(robot.link, encode(Cmd.set_servo, 6, 10)) == []  # an unmapped mount keeps the board's limits
        tel = robot.run_trial(walking_table(20), FAST, 0)                # normal runs still work
    assert played_whole(tel, 20) and tel.faults == []


def test_the_limits_are_pushed_again_after_a_reconnect(sim):
    with robot_on(sim, reconnect_attempts=12, backoff_max_s=1.0, **NARROW) as robot:
        sim.kill()
        sim.start()  # a fresh board: compiled limits only
        tel = robot.run_trial(walking_table(20), FAST, 0)
        assert tel.faults[0]["recovery"].startswith("reconnect")
        assert raw(robot.link, encode(Cmd.set_servo, 0, 55)) == [("error", OUTSIDE)]


def test_limits_wider_than_the_boards_compiled_ones_fail_at_connect(narrow_sim):
    with pytest.raises(ConfigError) as info:
        robot_on(narrow_sim).connect()
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("robot.servo_min_deg/servo_max_deg: the board at ")
    assert "refused [49, 180] (default) for left.1 (servo 0): they go past the limits compiled into its firmware; " \
           "narrow robot.servo_min_deg[0]/servo_max_deg[0] to the board's range" in message


def test_limits_inside_the_boards_compiled_ones_run(narrow_sim):
    low = [max(v, 20) for v in DEFAULT_MIN_DEG]   # what gaitlab-sim-narrow compiles: 20-160 inside the defaults
    high = [min(v, 160) for v in DEFAULT_MAX_DEG]
    with robot_on(narrow_sim, servo_min_deg=low, servo_max_deg=high) as robot:
        tel = robot.run_trial(walking_table(20), FAST, 0)
        assert raw(robot.link, encode(Cmd.set_servo, 0, 48)) == [("error", OUTSIDE)]
        assert raw(robot.link, encode(Cmd.set_servo, 6, 19)) == [("error", OUTSIDE)]
    played_whole(tel, 20)


def test_the_gaitlab_command_line_names_the_key_when_the_board_refuses(narrow_sim, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "GAITLAB_TRACEBACK"}
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "robot=serial", f"robot.port={narrow_sim.link}",
                           "budget=1", "optimiser=random", "protocol.steps=20", "protocol.cycles=1",
                           "protocol.rest_s=0", "operator=off", f"hydra.run.dir={tmp_path / 'run'}"],
                          capture_output=True, text=True, timeout=90, env=env)
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    assert "robot.servo_min_deg/servo_max_deg" in proc.stderr and "servo 0" in proc.stderr, proc.stderr[-2000:]


def test_limits_that_leave_out_the_boards_rest_angle_move_the_rest_first(sim):
    # The board rests left.2 (servo 1) at 160, leg lifted; this build's knee reaches 150 at most.
    with robot_on(sim, rest_pose_deg={"left.2": 140}, servo_max_deg=defaults_with(DEFAULT_MAX_DEG, s1=150)) as robot:
        assert raw(robot.link, encode(Cmd.set_servo, 1, 155)) == [("error", OUTSIDE)]
        assert raw(robot.link, encode(Cmd.set_servo, 1, 150)) == []


def test_limits_that_leave_out_a_rest_angle_the_config_does_not_set_are_refused(sim):
    rest = {j: a for j, a in SerialConfig().rest_pose_deg.items() if j != "left.2"}  # the board's 160 stays
    with pytest.raises(ConfigError, match=r"refused \[59, 150\] \(robot\.servo_min_deg/servo_max_deg\) for left\.2 "
                                          r"\(servo 1\): its rest angle lies outside them; give left\.2 a rest angle "
                                          r"inside \[59, 150\] in robot\.rest_pose_deg"):
        robot_on(sim, rest_pose_deg=rest, servo_max_deg=defaults_with(DEFAULT_MAX_DEG, s1=150)).connect()


def test_an_earlier_runs_limits_and_rest_that_exclude_this_configs_say_power_cycle(sim):
    with robot_on(sim, rest_pose_deg={"left.2": 140}, servo_max_deg=defaults_with(DEFAULT_MAX_DEG, s1=150)):
        pass  # the board keeps servo 1 at [59, 150], resting at 140
    with pytest.raises(RobotError, match=r"keeps limits and a rest angle for left\.2 \(servo 1\) from an earlier run "
                                         r".*power-cycle the board"):
        robot_on(sim, rest_pose_deg={"left.2": 170}, servo_min_deg=defaults_with(DEFAULT_MIN_DEG, s1=145)).connect()


@pytest.mark.parametrize("overrides, match", [
    ({"servo_min_deg": [0] * 9}, r"robot\.servo_min_deg has 9 entries; give one per servo id 0-9 \(10\)"),
    ({"servo_min_deg": [100] * 10, "servo_max_deg": [90] * 10, "rest_pose_deg": {}},
     r"robot\.servo_min_deg\[0\]=100 is above robot\.servo_max_deg\[0\]=90 \(left\.1\)"),
])
def test_inconsistent_limits_are_refused_before_connecting(tmp_path, overrides, match):
    with pytest.raises(ConfigError, match=match):
        SerialRobot(SerialConfig(port=str(tmp_path / "nope"), **overrides)).connect()
