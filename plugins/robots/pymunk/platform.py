"""The report's platform (section 5) as two sagittal half-models.

Each half is a side view of one side of the robot: half the chassis, one rear wheel with its
encoder, half the front caster and one 3-joint leg. The halves share one space (both start at
x = 0) but never touch each other; each runs on its own strip of ground. Three couplings stand
for the rigid chassis between them (see :func:`couple`): a gear joint gives both halves one
pitch and a level height lock (force-limited to ``roll_force``) one height, so a leg pressing
down lifts the whole front instead of rolling its own half off its wheel, while uneven ground
can still rock the halves apart; and a zero-stiffness damper on the fore-aft gap (yaw) stands
for the yaw inertia, the scrubbing of wheels and caster and the feet's sideways grip. The
damper is weak: a half with no foot down follows its pushed partner only partly, so one leg
curves the robot (report 9.2.3) and a stride of one leg moves the far wheel about half as
much as the near one.

Each wheel has rolling resistance (axle friction from the ground's coefficient) while its tyre
touches the ground; one off the ground for a few samples keeps only its bearing's friction,
so it spins on and its encoder counts rotation, not travel (the exploit of report 9.1.6).

The leg (see :mod:`.leg`): joint 1 (coxa, HS-422) swings the leg about a vertical axis, so the
side view sees the foot move fore-aft by ``reach * sin(s1 - 90)`` (s1 > 90: forward); joints 2
(femur, HS-645MG, s2 > 90 lifts) and 3 (tibia, HS-422, s3 > 90 turns the tibia outward) move
in the leg's sideways plane and set the foot's height and the reach. The foot is a small body
driven to that point in the chassis frame with the servos' force and speed limits.

``mirror_right`` flips the right side's angles (180 - s) for servos mounted mirror-image.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import pymunk

from gaitlab.plugins.robots.pymunk.ground import GroundSpec, robot_filter
from gaitlab.plugins.robots.pymunk.leg import LEG_SERVOS, Leg, LegGeometry
from gaitlab.plugins.robots.pymunk.servo import ServoSpec

GRAVITY = 9.81
SIDES = ("left", "right")
#: where each half starts along its own strip of ground (they overlap: neither touches the other)
HALF_GAP_M = {"left": 0.0, "right": 0.0}
#: the yaw damper's far anchor sits this far behind the left half's centre, so it lies fore-aft
#: through both centres and has no lever arm on either pitch
YAW_ANCHOR_M = 1.0
#: collision types of the tyres (the ground's shapes keep the default 0)
WHEEL_COLLISION_TYPE = {"left": 1, "right": 2}
#: friction torque of a wheel's bearing and encoder (N*m), all that slows a wheel off the ground
BEARING_TORQUE_NM = 2e-4
#: samples (commands, 25 ms each by default) a wheel must be off the ground to lose its rolling
#: resistance: a hop of a few milliseconds as a foot lands does not free it
AIRBORNE_SAMPLES = 3
#: the level yoke that carries the halves' height lock and yaw damper (see :func:`couple`)
YOKE_MASS_KG = 0.005
JOINTS = tuple(f"{side}.{j}" for side in SIDES for j in (1, 2, 3))
SERVO_SPECS: dict[int, ServoSpec] = dict(enumerate(LEG_SERVOS, start=1))


@dataclass(frozen=True)
class PlatformGeometry:
    """Dimensions (m) and masses (kg) of the whole robot; each half gets half the chassis.

    Estimated from the parts list: an 8 mm acrylic plate with the board and brackets, 106 mm
    wheels, Lynxmotion 3DOF legs (HS-422 coxa, HS-645MG femur, HS-422 tibia) on long C
    brackets at the front corners. ``hip_*`` is the coxa axis (chassis frame, from the plate's
    centre); at servo centre (90, 90, 90) the femur is level, the tibia hangs straight down
    and the foot just touches flat ground. ``leg_mass`` (coxa and femur servos, brackets)
    rides on the chassis at the hip; ``foot_mass`` (tibia and knee servo) moves with the foot.
    """

    chassis_length: float = 0.20
    chassis_thickness: float = 0.02
    chassis_mass: float = 0.60
    wheel_radius: float = 0.053
    wheel_mass: float = 0.06
    axle_x: float = -0.08
    caster_x: float = 0.075
    caster_radius: float = 0.012
    hip_x: float = 0.10
    hip_y: float = 0.04
    coxa: float = 0.03
    femur: float = 0.06
    tibia: float = 0.085
    foot_radius: float = 0.008
    leg_mass: float = 0.10
    foot_mass: float = 0.07
    track: float = 0.17
    encoder_ppr: int = 400

    @property
    def leg(self) -> LegGeometry:
        return LegGeometry(self.coxa, self.femur, self.tibia)

    def describe(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class Couplings:
    """How the halves are held together (see the module docstring)."""

    yaw_damping: float
    roll_force: float


@dataclass(frozen=True)
class Contacts:
    """Friction coefficients of each robot shape against the ground, from the ground spec."""

    wheel: float
    foot: float
    chassis: float
    caster: float

    @classmethod
    def on(cls, ground: GroundSpec) -> Contacts:
        # Acrylic slides more easily than rubber; a 24 mm caster rolls about 4x worse than a
        # 106 mm wheel (rolling resistance goes roughly with 1/radius).
        return cls(wheel=ground.friction, foot=ground.friction, chassis=0.6 * ground.friction,
                   caster=min(1.0, 4.0 * ground.rolling_resistance + 0.02))


class Half:
    """One side of the platform: bodies, the leg and the wheel encoder."""

    def __init__(self, space: pymunk.Space, side: str, geometry: PlatformGeometry, *,
                 ground_y: float, leg: bool, caster: bool, contacts: Contacts,
                 rolling_resistance: float, gain_per_s: float, mirror: bool,
                 speed_scales: tuple[float, ...], torque_scales: tuple[float, ...],
                 rest_pose_deg: tuple[float, ...]):
        self.side, self.g, self.space, self.mirror = side, geometry, space, mirror
        self.filter = robot_filter(side)
        self.chassis = self._add_chassis(ground_y, caster, contacts, leg)
        self.wheel = self._add_wheel(contacts, rolling_resistance, leg)
        self.leg: Leg | None = None
        if leg:
            g = geometry
            self.leg = Leg(space, self.chassis, side, g.leg, (g.hip_x, g.hip_y), foot_mass=g.foot_mass,
                           foot_radius=g.foot_radius, friction=contacts.foot, shape_filter=self.filter,
                           gain_per_s=gain_per_s, mirror=mirror, speed_scales=speed_scales,
                           torque_scales=torque_scales, rest_pose_deg=rest_pose_deg)
        self.actuators = [self.leg] if self.leg else []

    # ------------------------------------------------------------------ construction

    def _shape(self, shape: pymunk.Shape, friction: float) -> pymunk.Shape:
        shape.friction, shape.filter = friction, self.filter
        self.space.add(shape)
        return shape

    def _add_chassis(self, ground_y: float, caster: bool, contacts: Contacts, leg: bool) -> pymunk.Body:
        """Half the plate, with the leg's servos and brackets at the hip if the leg is fitted."""
        g = self.g
        plate, size = g.chassis_mass / 2, (g.chassis_length, g.chassis_thickness)
        extra = g.leg_mass if leg else 0.0
        mass = plate + extra
        cog = (extra * g.hip_x / mass, extra * g.hip_y / mass)
        moment = (pymunk.moment_for_box(plate, size) + plate * (cog[0] ** 2 + cog[1] ** 2)
                  + extra * ((g.hip_x - cog[0]) ** 2 + (g.hip_y - cog[1]) ** 2))
        body = pymunk.Body(mass, moment)
        body.center_of_gravity = cog
        body.position = (HALF_GAP_M[self.side], ground_y + g.wheel_radius + 0.001)  # centre at axle height
        self.space.add(body)
        self._shape(pymunk.Poly.create_box(body, size), contacts.chassis)
        if caster:  # the caster's post puts its wheel's bottom level with the rear wheels'
            offset = (g.caster_x, -(g.wheel_radius - g.caster_radius))
            self._shape(pymunk.Circle(body, g.caster_radius, offset), contacts.caster)
        return body

    def _add_wheel(self, contacts: Contacts, rolling_resistance: float, leg: bool) -> pymunk.Body:
        g = self.g
        wheel = pymunk.Body(g.wheel_mass, pymunk.moment_for_circle(g.wheel_mass, 0, g.wheel_radius))
        wheel.position = self.chassis.local_to_world((g.axle_x, 0.0))
        self.space.add(wheel)
        tyre = self._shape(pymunk.Circle(wheel, g.wheel_radius), contacts.wheel)
        tyre.collision_type = WHEEL_COLLISION_TYPE[self.side]
        self.space.add(pymunk.PivotJoint(self.chassis, wheel, wheel.position))
        # Rolling resistance as axle friction while the tyre is on the ground; a wheel that has
        # been off the ground for AIRBORNE_SAMPLES samples has only its bearing's friction left,
        # so it spins on and its encoder counts (report 9.1.6). Contact is counted by collision
        # begin/separate events (not per step) and looked at in state(), once per command.
        self.drag = pymunk.SimpleMotor(self.chassis, wheel, 0.0)
        self.rolling_torque = rolling_resistance * self._wheel_load(leg) * g.wheel_radius
        self.drag.max_force = BEARING_TORQUE_NM + self.rolling_torque
        self.space.add(self.drag)
        self.touching, self.airborne_for = [0], 0

        def begin(arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
            self.touching[0] += 1

        def separate(arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
            self.touching[0] = max(0, self.touching[0] - 1)

        self.space.on_collision(WHEEL_COLLISION_TYPE[self.side], 0, begin=begin, separate=separate)
        return wheel

    def _wheel_load(self, leg: bool) -> float:
        """Static load on the wheel (N): the half's weight shared with the caster (legs up)."""
        g = self.g
        front_mass = g.leg_mass + g.foot_mass if leg else 0.0
        mass = g.chassis_mass / 2 + front_mass
        com_x = front_mass * g.hip_x / mass  # the plate's centre is at 0
        return (mass * GRAVITY * (g.caster_x - com_x) / (g.caster_x - g.axle_x)
                + g.wheel_mass * GRAVITY)

    # ------------------------------------------------------------------ measurement

    def _update_drag(self) -> None:
        """Rolling resistance on while the tyre touches (or left it only a moment ago)."""
        if self.touching[0]:
            if self.airborne_for:
                self.drag.max_force = BEARING_TORQUE_NM + self.rolling_torque
            self.airborne_for = 0
        else:
            self.airborne_for += 1
            if self.airborne_for == AIRBORNE_SAMPLES:
                self.drag.max_force = BEARING_TORQUE_NM

    def state(self) -> tuple[float, ...]:
        """The raw state sampled during a trial (cheap reads only; see :meth:`measure`)."""
        self._update_drag()
        x, y = self.chassis.position
        raw = (x, y, self.chassis.angle, self.wheel.angle)
        return raw if self.leg is None else raw + self.leg.state()

    def measure(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """From sampled states: wheel turns forward (n,), pose (n,3) and servo angles by joint."""
        x, y, pitch, wheel = s[:, 0] - HALF_GAP_M[self.side], s[:, 1], s[:, 2], s[:, 3]
        revs = -(wheel - pitch) / (2.0 * math.pi)
        pose = np.stack([x, y, np.degrees(pitch)], axis=1)
        if self.leg is None:
            return revs, pose, {}
        return revs, pose, self.leg.angles(pitch, s[:, 4] - s[:, 0], s[:, 5] - s[:, 1], s[:, 6:8])


def couple(space: pymunk.Space, left: Half, right: Half, couplings: Couplings) -> None:
    """Join the halves: one pitch and one height for both (the stiff plate: a leg pressing down
    lifts the whole front, it does not roll one half up) and damping on their fore-aft gap (yaw).

    The height lock and the damper hang on a yoke that rides on the left half's centre and never
    turns, so both stay level when the plate pitches: a level lock passes only vertical force
    and a level damper only fore-aft force, and neither turns a leg's push into yaw.
    """
    yoke = pymunk.Body(YOKE_MASS_KG, float("inf"))
    yoke.position = left.chassis.position
    offset = HALF_GAP_M["right"] - HALF_GAP_M["left"]
    height = pymunk.GrooveJoint(yoke, right.chassis, (offset - 0.5, 0.0), (offset + 0.5, 0.0), (0.0, 0.0))
    height.max_force, height.max_bias = couplings.roll_force, 0.0
    yaw = pymunk.DampedSpring(yoke, right.chassis, (-YAW_ANCHOR_M, 0.0), (0.0, 0.0),
                              YAW_ANCHOR_M + offset, 0.0, couplings.yaw_damping)
    space.add(yoke, pymunk.PivotJoint(left.chassis, yoke, yoke.position), height, yaw,
              pymunk.GearJoint(left.chassis, right.chassis, 0.0, 1.0))
