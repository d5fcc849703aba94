"""The serial robot's default servo limits: derived from the simulator's leg geometry
(benchmarks/servo_limits.py), and the same in the firmware and on the host."""

from __future__ import annotations

import importlib.util
import re
import sys

from firmware_support import FIRMWARE, ROOT

from gaitlab.plugins.robots.serial import SerialConfig

BOARD_CONFIG = FIRMWARE / "lib" / "gaitlab_core" / "src" / "board_config.cpp"


def derivation():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("servo_limits", ROOT / "benchmarks" / "servo_limits.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def firmware_array(name: str) -> list[int]:
    match = re.search(rf"constexpr uint8_t {name}\[kServoCount\]\s*=\s*\{{([^}}]*)\}};", BOARD_CONFIG.read_text())
    assert match, f"{name} not found in {BOARD_CONFIG}"
    return [int(v) for v in match[1].split(",")]


def test_the_geometry_gives_the_firmwares_compiled_limits():
    low, high = derivation().default_limits()
    assert firmware_array("kMin") == low
    assert firmware_array("kMax") == high


def test_the_host_defaults_are_the_firmwares():
    config = SerialConfig()
    assert config.servo_min_deg == firmware_array("kMin")
    assert config.servo_max_deg == firmware_array("kMax")


def test_the_defaults_hold_the_rest_pose_and_the_centre_of_each_joint():
    config, (low, high) = SerialConfig(), derivation().default_limits()
    for joint, angle in config.rest_pose_deg.items():
        servo = config.servo_map[joint]
        assert low[servo] <= angle <= high[servo], joint
        assert low[servo] <= 90 <= high[servo], joint  # the gaits' centre pose stays reachable


def test_each_bound_follows_from_its_criterion():
    from gaitlab.plugins.robots.pymunk.platform import PlatformGeometry

    module = derivation()
    # A longer tibia reaches the wheel, the ground and the space under the chassis sooner.
    longer_legs = PlatformGeometry(tibia=0.12)
    assert module.coxa_back(longer_legs).left_deg > module.coxa_back(PlatformGeometry()).left_deg
    assert module.femur_down(longer_legs).left_deg > module.femur_down(PlatformGeometry()).left_deg
    assert module.tibia_in(longer_legs).left_deg > module.tibia_in(PlatformGeometry()).left_deg


def test_the_simulator_of_the_platform_has_the_same_limits_in_the_joints_frame():
    """A gait learnt on the simulator plays the same on the robot: both clip (or refuse) at one range."""
    from gaitlab.plugins.robots.pymunk import PymunkRobot
    from gaitlab.plugins.robots.serial import SerialRobot

    simulated, real = PymunkRobot().joint_limits(), SerialRobot().joint_limits()
    assert simulated == real
    assert simulated["left.1"] == simulated["right.1"] == (49.0, 180.0)  # mirrored on the board, not in the table
