"""The platform's 3-DOF leg seen from the side: a foot driven to where the real leg puts it.

The Lynxmotion leg points sideways out of the chassis. Joint 1 (coxa, HS-422) turns the whole
leg about a vertical axis; joints 2 (femur, HS-645MG) and 3 (tibia, HS-422) turn about
horizontal axes in the leg's own vertical plane, which points sideways. With servo angles
``s1, s2, s3`` (90 = centre), ``a = s2 - 90`` (femur above horizontal), ``b = s3 - 90``
(tibia turned outward from square-to-the-femur) and ``q = s1 - 90`` (coxa, forward > 0):

    lever3 = tibia * sin(a + b)                 horizontal distance knee -> foot
    lever2 = femur * cos(a) + lever3            horizontal distance femur joint -> foot
    reach  = coxa + lever2                      horizontal distance coxa axis -> foot
    x      = reach * sin(q)                     fore-aft, what the side view sees
    z      = femur * sin(a) - tibia * cos(a + b)   height below the hip (negative: down)

(the lateral position ``reach * cos(q)`` is out of the side view's plane). So in the side view
joint 1 moves the foot fore-aft and joints 2-3 set its height and the reach that joint 1
swings, as on the robot, where the coxa takes the fore-aft foot force and the femur servo the
vertical one.

The model is a small foot body (a rubber ball that does not turn) held in the chassis frame
by two constraints, one fore-aft and one vertical: each is a slide joint of fixed length whose
far anchor on the chassis sits one metre away along its axis, and the anchors are moved to the
kinematic target (x, z) at every servo frame. Each axis's limits come from the servos through
their levers, computed per command from the commanded pose:

- fore-aft force <= coxa torque / reach, speed <= coxa speed * reach;
- vertical force <= min(femur torque / lever2, tibia torque / lever3),
  speed <= femur speed * lever2 + tibia speed * lever3;

each torque derated by the speed its joint is asked for (see :mod:`.servo`). The closing gain
is the servo P gain, as in :class:`.servo.Servo`. The foot's path between targets is a straight
line in the side view, not the joints' arcs; the lateral force and the knee's load from the
fore-aft push (taken by the brackets on the robot) are not modelled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pymunk

from gaitlab.plugins.robots.pymunk.servo import (
    HS422, HS645MG, MIN_TORQUE_SHARE, SERVO_CENTRE_DEG, SERVO_MAX_DEG, SERVO_MIN_DEG, ServoSpec, property_setter)

#: the joints of one leg, in order, and their servos
LEG_SERVOS: tuple[ServoSpec, ServoSpec, ServoSpec] = (HS422, HS645MG, HS422)
#: the far anchors of the two axis constraints sit this far from the foot (m)
ANCHOR_M = 1.0
#: shortest lever (m) the force and speed limits are computed with (a joint right above the
#: foot carries the load on its bearing, not its motor)
MIN_LEVER_M = 0.01
#: what :meth:`Leg.apply` writes for one command: both anchors, both force limits, both speed
#: limits, and the commanded femur and tibia angles (rad)
LegCommand = tuple[tuple[float, float], tuple[float, float], float, float, float, float, tuple[float, float]]


@dataclass(frozen=True)
class LegGeometry:
    """Segment lengths (m) of one leg: coxa axis -> femur joint, femur, tibia."""

    coxa: float
    femur: float
    tibia: float

    def foot(self, deg: np.ndarray) -> dict[str, np.ndarray]:
        """Side-view foot position and levers for servo angles ``deg`` (n, 3), clipped to 0..180."""
        s = np.radians(np.clip(np.asarray(deg, dtype=float), SERVO_MIN_DEG, SERVO_MAX_DEG) - SERVO_CENTRE_DEG)
        q, a, b = s[..., 0], s[..., 1], s[..., 2]
        lever3 = self.tibia * np.sin(a + b)
        lever2 = self.femur * np.cos(a) + lever3
        reach = self.coxa + lever2
        return {"x": reach * np.sin(q), "z": self.femur * np.sin(a) - self.tibia * np.cos(a + b),
                "reach": reach, "lever2": lever2, "lever3": lever3}

    def joints_from_foot(self, x: np.ndarray, z: np.ndarray, a_cmd: np.ndarray,
                         b_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint 1 and 2 angles (rad from centre) that put the foot at (x, z), joint 3 at its
        commanded ``b_cmd``; of the two femur angles giving height z, the one nearer ``a_cmd``."""
        p, r = self.femur + self.tibia * np.sin(b_cmd), self.tibia * np.cos(b_cmd)
        radius, phi = np.hypot(p, r), np.arctan2(r, p)  # z = radius * sin(a - phi)
        base = np.arcsin(np.clip(z / radius, -1.0, 1.0))
        a1, a2 = base + phi, math.pi - base + phi
        a = np.where(np.abs(wrap(a1 - a_cmd)) <= np.abs(wrap(a2 - a_cmd)), a1, wrap(a2))
        reach = self.coxa + self.femur * np.cos(a) + self.tibia * np.sin(a + b_cmd)
        safe = np.where(np.abs(reach) < 1e-6, 1e-6, reach)
        return np.arcsin(np.clip(x / safe, -1.0, 1.0)), a


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped into [-pi, pi)."""
    wrapped: np.ndarray = (angle + math.pi) % (2 * math.pi) - math.pi
    return wrapped


class Leg:
    """One leg's foot body, its two axis constraints and the three servos' limits on them.

    ``hip`` is the coxa axis in the chassis frame; targets are written by :meth:`apply` with
    values from :meth:`plan` (precomputed per command) or at once by :meth:`command`.
    """

    def __init__(self, space: pymunk.Space, chassis: pymunk.Body, side: str, geometry: LegGeometry,
                 hip: tuple[float, float], *, foot_mass: float, foot_radius: float, friction: float,
                 shape_filter: pymunk.ShapeFilter, gain_per_s: float, mirror: bool,
                 speed_scales: tuple[float, ...], torque_scales: tuple[float, ...],
                 rest_pose_deg: tuple[float, ...]):
        self.joints = tuple(f"{side}.{j}" for j in (1, 2, 3))
        self.g, self.hip, self.chassis, self.mirror = geometry, hip, chassis, mirror
        self.speed = np.array([spec.speed_rad_s * k for spec, k in zip(LEG_SERVOS, speed_scales)])
        self.torque = np.array([spec.torque_nm * k for spec, k in zip(LEG_SERVOS, torque_scales)])
        rest = np.asarray(rest_pose_deg, dtype=float)[None, :]
        x0, z0 = self._target(rest)
        self.foot = pymunk.Body(foot_mass, float("inf"))  # a ball foot that does not roll
        self.foot.position = chassis.local_to_world((float(x0[0]), float(z0[0])))
        shape = pymunk.Circle(self.foot, foot_radius)
        shape.friction, shape.filter = friction, shape_filter
        self.along = pymunk.SlideJoint(chassis, self.foot, (0.0, 0.0), (0.0, 0.0), ANCHOR_M, ANCHOR_M)
        self.up = pymunk.SlideJoint(chassis, self.foot, (0.0, 0.0), (0.0, 0.0), ANCHOR_M, ANCHOR_M)
        bias = math.exp(-gain_per_s)  # fraction of the error left after 1 s
        self.along.error_bias = self.up.error_bias = bias
        space.add(self.foot, shape, self.along, self.up)
        slide = pymunk.SlideJoint
        self._set_along = self._set_up = property_setter(slide, "anchor_a")
        self._set_force, self._set_bias = property_setter(slide, "max_force"), property_setter(slide, "max_bias")
        self.commanded = (0.0, 0.0)  # femur and tibia angles (rad) last sent, for measure()
        self.command(rest[0])

    # ------------------------------------------------------------------ targets and limits

    def _mirror_deg(self, deg: np.ndarray) -> np.ndarray:
        return 180.0 - deg if self.mirror else deg

    def _target(self, deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        foot = self.g.foot(self._mirror_deg(deg))
        return self.hip[0] + foot["x"], self.hip[1] + foot["z"]

    def plan(self, deg: np.ndarray, step_s: float) -> list[LegCommand]:
        """What :meth:`apply` writes for each of a cyclic sequence of commands (n, 3), ``step_s``
        apart: both anchors, both force limits and both speed limits."""
        deg = self._mirror_deg(np.clip(np.asarray(deg, dtype=float), SERVO_MIN_DEG, SERVO_MAX_DEG))
        foot = self.g.foot(deg)
        x, z = self.hip[0] + foot["x"], self.hip[1] + foot["z"]
        travel = np.abs(np.radians(np.diff(deg, axis=0, prepend=deg[-1:])))
        share = np.clip(1.0 - travel / step_s / self.speed, MIN_TORQUE_SHARE, 1.0)
        torque = self.torque * share
        reach = np.maximum(np.abs(foot["reach"]), MIN_LEVER_M)
        lever2 = np.maximum(np.abs(foot["lever2"]), MIN_LEVER_M)
        lever3 = np.maximum(np.abs(foot["lever3"]), MIN_LEVER_M)
        force_x = torque[:, 0] / reach
        force_z = np.minimum(torque[:, 1] / lever2, torque[:, 2] / lever3)
        speed_x = self.speed[0] * reach
        speed_z = self.speed[1] * lever2 + self.speed[2] * np.abs(foot["lever3"])
        a, b = np.radians(deg[:, 1] - SERVO_CENTRE_DEG), np.radians(deg[:, 2] - SERVO_CENTRE_DEG)
        return list(zip(((xi - ANCHOR_M, zi) for xi, zi in zip(x.tolist(), z.tolist())),
                        ((xi, zi + ANCHOR_M) for xi, zi in zip(x.tolist(), z.tolist())),
                        force_x.tolist(), force_z.tolist(), speed_x.tolist(), speed_z.tolist(),
                        zip(a.tolist(), b.tolist())))

    def apply(self, value: LegCommand) -> None:
        along, up, force_x, force_z, speed_x, speed_z, commanded = value
        self._set_along(self.along, along)
        self._set_up(self.up, up)
        self._set_force(self.along, force_x)
        self._set_force(self.up, force_z)
        self._set_bias(self.along, speed_x)
        self._set_bias(self.up, speed_z)
        self.commanded = commanded

    def command(self, deg: npt.ArrayLike) -> None:
        """Move the target to servo angles ``deg`` (3,) and hold it with full torque."""
        self.apply(self.plan(np.asarray(deg, dtype=float)[None, :], 1e9)[0])

    # ------------------------------------------------------------------ measurement

    def state(self) -> tuple[float, ...]:
        x, y = self.foot.position
        return (x, y) + self.commanded

    def angles(self, pitch: np.ndarray, rel_x: np.ndarray, rel_y: np.ndarray,
               commanded: np.ndarray) -> dict[str, np.ndarray]:
        """Servo angles (deg) a potentiometer would read, from the foot's position relative to
        the chassis (world axes) and the commanded femur and tibia angles (rad)."""
        c, s = np.cos(pitch), np.sin(pitch)
        x = rel_x * c + rel_y * s - self.hip[0]
        z = -rel_x * s + rel_y * c - self.hip[1]
        q, a = self.g.joints_from_foot(x, z, commanded[:, 0], commanded[:, 1])
        raw = (q, a, commanded[:, 1])
        return {j: self._mirror_deg(SERVO_CENTRE_DEG + np.degrees(v)) for j, v in zip(self.joints, raw)}
