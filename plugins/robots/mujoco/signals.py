"""What a trial measured, from the states sampled during it (vectorised, after the trial).

- encoders: each rear wheel's hinge angle relative to the chassis, as the encoder on its axle
  reads it (400 pulses a turn, the trial's slip and edge phase): a lifted wheel that spins
  counts its rotation, not the ground it covers;
- ``pose``: the chassis in the ground's frame (x along the track, ``y_m`` its height above the
  ground plane as in the pymunk side view, ``lateral_m`` to the left), pitch (nose up > 0), roll
  (left side up > 0) and yaw (turned left > 0);
- ``pose.left`` / ``pose.right``: each rear wheel's centre, and ``path_m``, the ground it rolled
  over along the chassis' heading: what its encoder would count if it never slipped;
- ``yaw``: the heading alone, as the pymunk robot records it;
- ``imu``: the board's accelerometer (mg) and gyro (0.1 deg/s) in the chassis frame (x forward,
  y left, z up), whole numbers as the MPU-6050 driver on the board gives them, so
  ``fitness=multiterm`` reads pitch and roll from gravity as it does on the robot;
- ``joint_deg``: each servo's angle as its potentiometer reads it, in the table's terms.
"""

from __future__ import annotations

import math

import numpy as np

from gaitlab.contracts import Signal
from gaitlab.plugins.robots.mujoco.model import PLATFORM
from gaitlab.plugins.robots.mujoco.world import Layout, quat_matrix

POSE_COLUMNS = ("x_m", "y_m", "pitch_deg", "roll_deg", "yaw_deg", "lateral_m")
WHEEL_COLUMNS = ("x_m", "y_m", "pitch_deg", "lateral_m", "path_m")
IMU_COLUMNS = ("ax_mg", "ay_mg", "az_mg", "gx_ddps", "gy_ddps", "gz_ddps")
STANDARD_GRAVITY = 9.80665


class Samples:
    """The sampled rows (time, qpos, qvel, sensors) of one trial, split into their parts."""

    def __init__(self, rows: np.ndarray, nq: int, nv: int):
        self.t = rows[:, 0]
        self.qpos = rows[:, 1:1 + nq]
        self.qvel = rows[:, 1 + nq:1 + nq + nv]
        self.sensors = rows[:, 1 + nq + nv:]


def counts(samples: Samples, layout: Layout, scale: tuple[float, float], phase: tuple[float, float]) -> np.ndarray:
    """Pulse counts (n, 2) since the first sample, with the trial's slip and edge phase."""
    out = []
    for i, adr in enumerate(layout.wheel_qpos):
        turns = samples.qpos[:, adr] / (2.0 * math.pi)
        pulses = (turns - turns[0]) * PLATFORM.encoder_ppr * scale[i]
        out.append(np.floor(pulses + phase[i]) - math.floor(phase[i]))
    return np.stack(out, axis=1).astype(np.int64)


def poses(samples: Samples, ground_rotation: np.ndarray) -> dict[str, Signal]:
    """The chassis' and each wheel's pose in the ground's frame, and the heading."""
    t = samples.t
    rotation = np.einsum("ji,njk->nik", ground_rotation, quat_matrix(samples.qpos[:, 3:7]))
    position = samples.qpos[:, 0:3] @ ground_rotation
    forward, left = rotation[:, :, 0], rotation[:, :, 1]
    pitch = np.degrees(np.arctan2(forward[:, 2], np.hypot(forward[:, 0], forward[:, 1])))
    roll = np.degrees(np.arcsin(np.clip(left[:, 2], -1.0, 1.0)))
    yaw = np.degrees(np.unwrap(np.arctan2(forward[:, 1], forward[:, 0])))
    signals = {"pose": Signal(t, np.column_stack([position[:, 0], position[:, 2], pitch, roll, yaw, position[:, 1]]),
                              POSE_COLUMNS, "m,m,deg,deg,deg,m"),
               "yaw": Signal(t, yaw[:, None], ("yaw_deg",), "deg")}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        centre = position + rotation @ np.array([PLATFORM.axle_x, sign * PLATFORM.track / 2, 0.0])
        heading = (forward[1:] + forward[:-1]) / 2
        path = np.concatenate([[0.0], np.cumsum(np.einsum("ni,ni->n", np.diff(centre, axis=0), heading))])
        signals[f"pose.{side}"] = Signal(t, np.column_stack([centre[:, 0], centre[:, 2], pitch, centre[:, 1], path]),
                                         WHEEL_COLUMNS, "m,m,deg,m,m")
    return signals


def imu(samples: Samples, rng: np.random.Generator | None, accel_sd_mg: float, gyro_sd_dps: float) -> Signal:
    """The accelerometer and gyro readings at each sample, in the board driver's units."""
    accel = samples.sensors[:, 0:3] / STANDARD_GRAVITY * 1000.0
    gyro = np.degrees(samples.sensors[:, 3:6]) * 10.0
    if rng is not None:
        accel = accel + rng.normal(0.0, accel_sd_mg, accel.shape)
        gyro = gyro + rng.normal(0.0, gyro_sd_dps * 10.0, gyro.shape)
    return Signal(samples.t, np.trunc(np.column_stack([accel, gyro])), IMU_COLUMNS, "mg, 0.1 deg/s")


def joint_angles(samples: Samples, layout: Layout, mirror_right: bool) -> Signal:
    """Each fitted servo's angle at each sample, as the table commands it (degrees; a mirror-mounted
    right servo reads 180 - s for its joint at s)."""
    joints = tuple(layout.leg_qpos)
    columns = []
    for joint in joints:
        deg = 90.0 + np.degrees(samples.qpos[:, layout.leg_qpos[joint]])
        columns.append(180.0 - deg if mirror_right and joint.startswith("right") else deg)
    return Signal(samples.t, np.column_stack(columns), joints, "deg")
