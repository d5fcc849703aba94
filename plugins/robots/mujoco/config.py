"""The settings of ``robot=mujoco`` (every field typed, ranged and documented).

The platform's facts (its safe joint range, rest pose and ground presets) are the pymunk
robot's: both simulators model the same robot, so they read them from one place.
"""

from __future__ import annotations

from dataclasses import dataclass

from gaitlab.errors import ConfigError
from gaitlab.plugins.robots.pymunk.config import leg_limits, leg_rest_pose
from gaitlab.settings import setting

SIDES = ("left", "right")
JOINTS = tuple(f"{side}.{j}" for side in SIDES for j in (1, 2, 3))
#: the ground presets; ``slope`` is the flat floor tilted by ``SLOPE_DEG`` (uphill ahead)
GROUNDS = ("flat", "grass", "slope")
SLOPE_DEG = 10.0


@dataclass
class MujocoConfig:
    """The simulated platform in 3D: on what ground, in which mode, with what damage and noise."""

    ground: str = setting("flat", choices=GROUNDS,
                          help="surface preset: flat floor, grass (a rough height field) or slope (the floor "
                               "tilted uphill ahead); the fields below override it")
    friction: float | None = setting(None, low=0.05, high=3.0,
                                     help="wheel and foot friction coefficient (empty: the preset's)")
    roughness_m: float | None = setting(None, low=0.0, high=0.05,
                                        help="standard deviation of the ground height (empty: the preset's)")
    rolling_resistance: float | None = setting(None, low=0.0, high=1.0,
                                               help="rear wheels' rolling-resistance coefficient (empty: the preset's)")
    slope_deg: float | None = setting(None, low=-30.0, high=30.0,
                                      help="incline along the track, uphill ahead > 0 (empty: 10 on ground=slope, else 0)")
    caster: bool = setting(True, help="fit the front caster (report 9.2.1 ran without it)")
    legs: str = setting("both", choices=("both", "left", "right"), help="legs fitted (report 9.2.3: one leg)")
    locked_joints: list[int] = setting([], low=1, high=3,
                                       help="joint numbers held at locked_angle_deg on both legs whatever the "
                                            "table says (report 9.2.2: [1, 2])")
    locked_angle_deg: float = setting(90.0, low=0.0, high=180.0, help="servo angle of the locked joints")
    mirror_right: bool = setting(False, help="right servos mounted mirror-image: servo angle s acts as 180 - s")
    joint_min_deg: list[float] = setting([], low=0.0, high=180.0,
                                         help="lowest angle per leg joint (both legs), as the real platform's "
                                              "limits (empty: 49,59,46); tables are clipped or refused at it "
                                              "(limits=clip|refuse)")
    joint_max_deg: list[float] = setting([], low=0.0, high=180.0,
                                         help="highest angle per leg joint (both legs; empty: 180 for each)")
    rest_pose_deg: list[float] = setting([], low=0.0, high=180.0,
                                         help="servo angles of the rest pose per leg joint (empty: 90,150,90)")
    weak_joints: list[str] = setting([], choices=JOINTS,
                                     help="damage: servos left with weak_torque_share of their torque, e.g. [left.2]")
    weak_torque_share: float = setting(0.3, low=0.0, high=1.0, help="the torque a weak servo has left (share of stall)")
    seized_joints: list[str] = setting([], choices=JOINTS,
                                       help="damage: servos whose gears have seized at seized_angle_deg, e.g. [right.1]")
    seized_angle_deg: float = setting(90.0, low=0.0, high=180.0, help="servo angle a seized joint is stuck at")
    missing_tibia: list[str] = setting([], choices=SIDES,
                                       help="damage: legs whose lower leg (tibia and foot) has broken off, e.g. [left]")
    payload_kg: float = setting(0.0, low=0.0, high=2.0, help="extra mass carried on the plate (kg)")
    payload_x_m: float = setting(0.0, low=-0.1, high=0.1, help="where the payload sits, forward of the plate's centre (m)")
    topple_deg: float = setting(60.0, low=10.0, high=180.0,
                                help="the trial ends as toppled when the chassis tilts this far from upright (180: never)")
    physics_hz: int = setting(200, low=100, high=5000, help="physics steps per simulated second")
    servo_frame_s: float = setting(0.02, low=0.002, high=0.1, help="servo PWM frame: how often a servo takes a new target")
    servo_gain: float = setting(60.0, low=1.0, high=1000.0,
                                help="servo P gain (1/s): speed per unit of error below the rated speed")
    settle_s: float = setting(0.3, low=0.0, high=5.0, help="time to settle after placement, before the trial's clock starts")
    realtime: float = setting(0.0, low=0.0, high=100.0,
                              help="hand out each trial's samples at this multiple of real time (1: as long as "
                                   "on the real robot, to watch it live; 0: as fast as it computes); the physics "
                                   "is the same")
    noise: bool = setting(True, help="per-trial noise, drawn from (seed, trial index); off: bit-identical repeats")
    noise_friction: float = setting(0.08, low=0.0, high=1.0, help="relative spread of each side's friction")
    noise_servo: float = setting(0.05, low=0.0, high=1.0, help="relative spread of each servo's speed and torque")
    noise_encoder: float = setting(0.01, low=0.0, high=0.5, help="relative spread of each wheel's pulses per metre (slip)")
    noise_cable_n: float = setting(0.05, low=0.0, high=5.0,
                                   help="mean pull (N) of the power cable trailing behind the platform; drawn per trial in 0..2x")
    noise_imu: bool = setting(True, help="add the IMU's own white noise (MPU-6050 datasheet densities) to its readings")
    placement_span_m: float = setting(4.0, low=0.0, high=10.0,
                                      help="the robot is put down anywhere on this length of rough ground")


def check_combination(config: MujocoConfig) -> None:
    """Cross-field checks the per-field ranges cannot express."""
    for key in ("joint_min_deg", "joint_max_deg", "rest_pose_deg"):
        if getattr(config, key) and len(getattr(config, key)) != 3:
            raise ConfigError(f"robot.{key} has {len(getattr(config, key))} angles; the platform's leg needs 3 "
                              f"(or leave it empty for the default)")
    if any(low > high for low, high in limits(config)):
        raise ConfigError(f"robot.joint_min_deg={[low for low, _ in limits(config)]} is above robot.joint_max_deg="
                          f"{[high for _, high in limits(config)]} for a joint; make each lowest angle at most its highest")
    absent = [j for j in config.weak_joints + config.seized_joints if not fitted(config, j.split(".")[0])]
    if absent:
        raise ConfigError(f"robot.weak_joints/seized_joints name {absent[0]}, but robot.legs={config.legs} leaves "
                          f"that leg off; damage a fitted leg or fit it")
    unfitted = [side for side in config.missing_tibia if not fitted(config, side)]
    if unfitted:   # else the damage would do nothing, yet stand in the record as if it did
        raise ConfigError(f"robot.missing_tibia names {unfitted[0]}, but robot.legs={config.legs} leaves that leg "
                          f"off; break a fitted leg's tibia or fit the leg")
    both = sorted(set(config.weak_joints) & set(config.seized_joints))
    if both:
        raise ConfigError(f"{both[0]} is in both robot.weak_joints and robot.seized_joints; a servo is either weak "
                          f"or seized, name it in one")


def fitted(config: MujocoConfig, side: str) -> bool:
    """Whether the leg on ``side`` is fitted."""
    return config.legs in ("both", side)


def limits(config: MujocoConfig) -> list[tuple[float, float]]:
    """(lowest, highest) angle of each leg joint, the same for both legs."""
    return leg_limits(config, "platform")


def rest_pose(config: MujocoConfig) -> tuple[float, ...]:
    """The rest pose of one leg in servo degrees, locked joints included."""
    return leg_rest_pose(config, "platform")


def slope(config: MujocoConfig) -> float:
    """The ground's incline (degrees, uphill ahead > 0)."""
    if config.slope_deg is not None:
        return float(config.slope_deg)
    return SLOPE_DEG if config.ground == "slope" else 0.0
