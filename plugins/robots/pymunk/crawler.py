"""The report's section-4 crawler: a box that drags itself along with one 2-joint leg.

A rigid body lies on the ground; a leg hinged at its front top corner reaches forward, plants
its foot and pulls. The gait of the report is 5 pairs of joint angles cycled in turn, and its
fitness is the distance the body travels, so the body's ground-truth pose is the signal that
matters. The crawler has no wheels: its two "encoders" are a virtual odometer, the body's
forward travel in pulses of the platform's 106 mm, 400-pulse wheel, so encoder-based fitness
still reads distance (and both counts are equal: a side view cannot turn).

Servo angle -> joint: ``leg.1`` (hip, HS-645MG) pitches the upper leg ``s1 - 90`` degrees above
the forward horizontal; ``leg.2`` (knee, HS-422) turns the lower leg relative to the upper one,
square to it and pointing down at 90, swinging the foot forward above 90.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import pymunk

from gaitlab.plugins.robots.pymunk.ground import robot_filter
from gaitlab.plugins.robots.pymunk.servo import HS422, HS645MG, SERVO_CENTRE_DEG, Servo

JOINTS = ("leg.1", "leg.2")
SERVO_SPECS = {1: HS645MG, 2: HS422}


@dataclass(frozen=True)
class CrawlerGeometry:
    """Dimensions (m) and masses (kg) of the crawler."""

    body_length: float = 0.24
    body_height: float = 0.05
    body_mass: float = 0.50
    upper: float = 0.10
    lower: float = 0.10
    upper_mass: float = 0.06
    lower_mass: float = 0.04
    foot_radius: float = 0.008
    odometer_radius: float = 0.053
    encoder_ppr: int = 400

    def describe(self) -> dict[str, float]:
        return asdict(self)


class Crawler:
    """The crawler's bodies, its two servos and its odometer."""

    side = "left"  # it runs on the left ground strip

    def __init__(self, space: pymunk.Space, geometry: CrawlerGeometry, *, ground_y: float,
                 body_friction: float, foot_friction: float, gain_per_s: float,
                 speed_scales: tuple[float, ...], torque_scales: tuple[float, ...],
                 rest_pose_deg: tuple[float, ...]):
        self.g, self.space, self.filter = geometry, space, robot_filter("left")
        self.servos: dict[str, Servo] = {}
        self.body = self._add_body(ground_y, body_friction)
        self.start_x = self.body.position.x
        self._add_leg(foot_friction, gain_per_s, speed_scales, torque_scales, rest_pose_deg)

    def _shape(self, shape: pymunk.Shape, friction: float) -> None:
        shape.friction, shape.filter = friction, self.filter
        self.space.add(shape)

    def _add_body(self, ground_y: float, friction: float) -> pymunk.Body:
        g, size = self.g, (self.g.body_length, self.g.body_height)
        body = pymunk.Body(g.body_mass, pymunk.moment_for_box(g.body_mass, size))
        body.position = (0.0, ground_y + g.body_height / 2 + 0.001)
        self.space.add(body)
        self._shape(pymunk.Poly.create_box(body, size, radius=0.004), friction)
        return body

    def _add_leg(self, friction: float, gain: float, speeds: tuple[float, ...],
                 torques: tuple[float, ...], rest: tuple[float, ...]) -> None:
        g = self.g
        hip = self.body.local_to_world((g.body_length / 2, g.body_height / 2))
        alpha, beta = (math.radians(angle - SERVO_CENTRE_DEG) for angle in rest)
        upper = self._link(g.upper_mass, hip, alpha, (g.upper / 2, 0.0), g.upper)
        self._shape(pymunk.Segment(upper, (0, 0), (g.upper, 0), 0.006), friction)
        knee = upper.local_to_world((g.upper, 0.0))
        lower = self._link(g.lower_mass, knee, alpha + beta, (0.0, -g.lower / 2), g.lower)
        self._shape(pymunk.Segment(lower, (0, 0), (0, -g.lower), 0.005), friction)
        self._shape(pymunk.Circle(lower, g.foot_radius, (0, -g.lower)), friction)
        self._add_rotary(1, self.body, upper, hip, gain, speeds[0], torques[0])
        self._add_rotary(2, upper, lower, knee, gain, speeds[1], torques[1])
        self.upper, self.lower = upper, lower

    def _link(self, mass: float, position: pymunk.Vec2d, angle: float,
              centre: tuple[float, float] = (0.0, 0.0), length: float = 0.0) -> pymunk.Body:
        """A body whose origin is its joint; its mass sits at ``centre`` (a rod of ``length``)."""
        body = pymunk.Body(mass, max(mass * length ** 2 / 12.0, mass * 0.01 ** 2))
        body.center_of_gravity = centre
        body.position, body.angle = position, angle
        self.space.add(body)
        return body

    def _add_rotary(self, joint: int, a: pymunk.Body, b: pymunk.Body, pivot: pymunk.Vec2d,
                    gain: float, speed: float, torque: float) -> None:
        limit = pymunk.RotaryLimitJoint(a, b, 0.0, 0.0)
        limit.min = limit.max = b.angle - a.angle  # hold the placement pose until commanded
        self.space.add(pymunk.PivotJoint(a, b, pivot), limit)
        self.servos[f"leg.{joint}"] = Servo(f"leg.{joint}", limit, SERVO_SPECS[joint], gain_per_s=gain,
                                            speed_scale=speed, torque_scale=torque, to_limit=_rad)

    def state(self) -> tuple[float, ...]:
        """The raw state sampled during a trial (cheap reads only; see :meth:`measure`)."""
        x, y = self.body.position
        return (x, y, self.body.angle, self.upper.angle, self.lower.angle)

    def measure(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """From sampled states: odometer turns (n,), body pose (n,3) and servo angles by joint."""
        revs = (s[:, 0] - self.start_x) / (2.0 * math.pi * self.g.odometer_radius)
        pose = np.stack([s[:, 0], s[:, 1], np.degrees(s[:, 2])], axis=1)
        angles = {"leg.1": SERVO_CENTRE_DEG + np.degrees(s[:, 3] - s[:, 2]),
                  "leg.2": SERVO_CENTRE_DEG + np.degrees(s[:, 4] - s[:, 3])}
        return revs, pose, angles


def _rad(deg: np.ndarray) -> np.ndarray:
    return np.radians(deg - SERVO_CENTRE_DEG)
