"""The map's behaviour descriptors: how a gait moves the robot (``wheels``) or how it moves its feet (``feet``).

``repertoire.descriptors=wheels`` (the default) reads what a gait does to the body from the
platform's two wheel encoders (seed report section 5): the final counts ``(left, right)`` of a
trial of ``gait_s`` seconds, each pulse ``metres_per_pulse`` of wheel travel:

- ``speed_m_s``: forward speed, the mean of the two wheels' travel over the trial's time;
- ``turn_m_s``: turning speed, half the wheels' travel difference (right minus left) over the
  same time; divided by half the wheel track it is the yaw rate (rad/s), positive to the left.

Forward speed is close to the encoder fitness itself, so such a map sorts gaits by how well they
did in simulation. ``repertoire.descriptors=feet`` describes instead *how* a gait walks, as the
duty factors of Cully et al.'s hexapod do: from the commanded joint angles and the robot's leg
model (:class:`~gaitlab.contracts.Motion`, the kinematics the exploit detector uses), averaged
over the legs, each on [0, 1]:

- ``duty``: the share of the gait each foot is down (at or below the ground, within the
  detector's stance slack);
- ``stride``: how far each foot travels fore-aft while down, as a share of the widest such sweep
  the robot's joint limits allow;
- ``press``: how deep below the ground each foot is pressed at most (lifting the chassis on it),
  as a share of the deepest press the joint limits allow.

A damaged leg or a new floor spoils gaits by how they use their feet, so on a ``feet`` map the
gaits near a failed one share its flaw and ``optimiser=ite`` learns to leave that way of walking,
rather than every gait that was as fast in simulation. A robot without a leg model (the 2D
crawler) has only the wheel descriptors (in pulses per second).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.contracts import Motion, Telemetry
from gaitlab.exploits import STANCE_SLACK_M, Feet, foot

NAMES = ("speed_m_s", "turn_m_s")
FEET_NAMES = ("duty", "stride", "press")


def wheel_descriptors(final_counts: tuple[int, int], gait_s: float, metres_per_pulse: float) -> list[float]:
    """``[speed_m_s, turn_m_s]`` of one trial from its final encoder counts."""
    left, right = final_counts
    scale = metres_per_pulse / gait_s
    return [(left + right) / 2.0 * scale, (right - left) / 2.0 * scale]


@dataclass(frozen=True)
class LegReach:
    """The most a foot can do within the joint limits: the widest fore-aft sweep it can make
    while down (m) and the deepest it can press below the ground (m)."""

    stride_m: float
    press_m: float


def leg_reach(motion: Motion, limits: dict[str, tuple[float, float]], samples: int = 19) -> LegReach:
    """The first leg's reach over a grid of its servo angles within ``limits`` (0-180 where a
    joint has none); the legs are alike, mirrored or not."""
    joints = motion.legs[0]
    spans = [np.linspace(*limits.get(j, (0.0, 180.0)), samples) for j in joints]
    angles = np.stack(np.meshgrid(*spans, indexing="ij"), axis=-1).reshape(-1, 3)
    if motion.mirrors[0]:
        angles = 180.0 - angles    # the servo angle s acts as 180 - s on a mirrored leg
    x, z = foot(angles, motion)
    height = z - motion.ground_z_m
    down = height <= STANCE_SLACK_M
    stride = float(np.ptp(x[down])) if down.any() else 0.0
    return LegReach(max(stride, 1e-6), max(float(-height.min()), 1e-6))


def feet_descriptors(telemetry: Telemetry, motion: Motion, reach: LegReach) -> list[float] | None:
    """``[duty, stride, press]`` of one trial's commanded feet, the mean over the legs; None when
    the table moves no leg of the motion model."""
    feet = Feet.commanded(telemetry, motion, 0.0)
    if feet is None:
        return None
    down = feet.height <= STANCE_SLACK_M                     # (commands, legs)
    strides = [np.ptp(feet.x[down[:, leg], leg]) if down[:, leg].any() else 0.0 for leg in range(down.shape[1])]
    press = np.clip(-feet.height.min(axis=0), 0.0, None)
    return [float(np.mean(down)), float(np.clip(np.mean(strides) / reach.stride_m, 0.0, 1.0)),
            float(np.clip(np.mean(press) / reach.press_m, 0.0, 1.0))]
