"""The platform as an MJCF model: one kinematic tree, every part where the pymunk robot puts it.

The dimensions, masses and servos are the pymunk robot's (:class:`PlatformGeometry` and the
HS-422 / HS-645MG figures); what only a 3D model needs is in :class:`Body3D`. The chassis is a
free body (the plate with the board, the IMU at its centre); the rear wheels and the caster's
swivel and wheel are hinges; each leg is three hinges in a chain, as the Lynxmotion leg is:
joint 1 (coxa) about a vertical axis at the hip, joints 2 (femur) and 3 (tibia) about
horizontal axes in the leg's own plane, which points sideways.

Servos. A hobby servo is a P position loop on a geared DC motor. Each joint has a position
actuator (``kp``) whose torque is clipped to the servo's stall torque, and joint damping
``stall / no_load_speed`` for the motor's back-EMF, so the torque left at speed w is
``stall * (1 - w / w0)``: the torque-speed line of a DC motor, from the actual speed (the
derating the pymunk robot takes from the commanded speed). ``kp = gain * damping``, so below
its rated speed a servo closes its error at ``gain`` per second, as in the pymunk model. The
joint's armature is the motor's rotor inertia reflected through the gear train.

Contacts. Only the tyres, the caster's wheel, the feet and the plate touch the ground; the robot
never collides with itself (the joint limits keep the legs clear of the chassis and the wheels).
The tyres and the caster's wheel have rolling friction: a torque of ``rolling * normal force``
resists their rolling while, and only while, they touch the ground (``rolling = c_rr * radius``),
so a lifted wheel keeps only its bearing's friction and spins on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gaitlab.plugins.robots.mujoco.config import SIDES, MujocoConfig, fitted
from gaitlab.plugins.robots.pymunk.ground import GroundSpec
from gaitlab.plugins.robots.pymunk.leg import LEG_SERVOS
from gaitlab.plugins.robots.pymunk.platform import BEARING_TORQUE_NM, PlatformGeometry
from gaitlab.plugins.robots.pymunk.servo import ServoSpec

PLATFORM = PlatformGeometry()
#: which way each leg points (+y is the robot's left)
SIDE_SIGN = {"left": 1.0, "right": -1.0}
#: rotor inertia of each servo's motor reflected through its gear train (kg m^2): a small DC
#: motor's rotor (about 0.5 g cm^2) times the square of a gear ratio of about 150 (HS-422) or 200
ARMATURE_KGM2 = {"HS-422": 1.1e-3, "HS-645MG": 2.0e-3}
#: the contact patch's resistance to twisting (m): about 2/3 of a rubber tyre's 5 mm patch radius
TORSION_M = 0.003
#: the ground's own coefficients are tiny: MuJoCo takes the larger of two geoms' frictions, so the
#: robot's parts carry their coefficients against this ground
GROUND_FRICTION = "0.01 0 0"
#: collision classes: robot parts touch the ground, never each other
ROBOT_CONTACT = 'contype="2" conaffinity="1"'
GROUND_CONTACT = 'contype="1" conaffinity="2"'
NO_CONTACT = 'contype="0" conaffinity="0"'


@dataclass(frozen=True)
class Body3D:
    """What a side view does not need: widths, the caster's fork, how each leg's mass is spread.

    The plate fits between the wheels; the hips (coxa axes) sit at its front corners. Of the
    leg's 0.17 kg (the pymunk model's 0.10 at the hip plus 0.07 moving with the foot): the coxa
    servo on the plate at the hip, the femur servo at the end of the coxa bracket, the knee
    servo at the end of the femur, and the tibia with its rubber foot.
    """

    plate_width: float = 0.13
    hip_lateral: float = 0.065
    wheel_width: float = 0.025
    caster_trail: float = 0.012
    caster_mass: float = 0.015
    coxa_servo_kg: float = 0.05
    femur_servo_kg: float = 0.05
    knee_servo_kg: float = 0.05
    tibia_kg: float = 0.02
    knee_radius: float = 0.012
    imu_height: float = 0.015


BODY = Body3D()


@dataclass(frozen=True)
class ServoTerms:
    """One servo as MuJoCo parameters: P gain, back-EMF damping, stall torque, rotor inertia."""

    kp: float
    damping: float
    torque: float
    armature: float


def servo_terms(spec: ServoSpec, gain_per_s: float, speed_scale: float = 1.0, torque_scale: float = 1.0) -> ServoTerms:
    """The MuJoCo parameters of a servo with its speed and torque scaled (noise or damage)."""
    torque = spec.torque_nm * torque_scale
    damping = torque / (spec.speed_rad_s * speed_scale)
    return ServoTerms(gain_per_s * damping, damping, torque, ARMATURE_KGM2[spec.model])


@dataclass(frozen=True)
class Surface:
    """The ground as the model sees it: its tilt and whether a height field (rows, columns, the
    field's half-sizes and top) lies on the floor."""

    slope_deg: float
    field: tuple[int, int, float, float, float] | None = None


def mjcf(config: MujocoConfig, ground: GroundSpec, surface: Surface) -> str:
    """The whole model as an MJCF document."""
    timestep = 1.0 / config.physics_hz
    return "\n".join([
        '<mujoco model="gaitlab platform">',
        '  <compiler angle="radian" autolimits="true"/>',
        # elliptic friction cones: the exact Coulomb cone (a pyramid's corners grip harder sideways);
        # Euler integrates joint damping (the servos' back-EMF) implicitly, all the implicit part
        # this model needs (no force depends on velocity otherwise)
        f'  <option timestep="{timestep!r}" integrator="Euler" cone="elliptic">',
        '    <flag island="disable"/>',   # one small tree: finding islands costs more than it saves
        '  </option>',
        _visual(), _assets(surface),
        '  <worldbody>', _ground(surface), _chassis(config, ground), '  </worldbody>',
        _actuators(config), _equalities(config), _sensors(), '</mujoco>'])


def _visual() -> str:
    return ('  <visual><global offwidth="640" offheight="400"/><quality shadowsize="1024"/>'
            '<headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/></visual>')


def _assets(surface: Surface) -> str:
    field = ""
    if surface.field is not None:
        rows, cols, rx, ry, top = surface.field
        field = f'<hfield name="lawn" nrow="{rows}" ncol="{cols}" size="{rx!r} {ry!r} {top!r} 0.05"/>'
    return ('  <asset><texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.8" rgb2="0.7 0.72 0.7" '
            'width="256" height="256"/><material name="grid" texture="grid" texrepeat="4 4" texuniform="true"/>'
            f'<texture name="sky" type="skybox" builtin="gradient" rgb1="0.9 0.93 1" rgb2="1 1 1" width="64" '
            f'height="64"/>{field}</asset>')


def ground_quat(slope_deg: float) -> tuple[float, float, float, float]:
    """The ground frame's orientation: tilted about y so that the track (+x) rises by the slope."""
    half = -math.radians(slope_deg) / 2
    return (math.cos(half), 0.0, math.sin(half), 0.0)


def _ground(surface: Surface) -> str:
    quat = " ".join(repr(v) for v in ground_quat(surface.slope_deg))
    lines = ['    <light pos="0 -1 3" dir="0 0.3 -1" diffuse="0.5 0.5 0.5"/>',
             f'    <geom name="floor" type="plane" size="0 0 0.05" quat="{quat}" material="grid" '
             f'friction="{GROUND_FRICTION}" {GROUND_CONTACT}/>']
    if surface.field is not None:  # the lawn lies on the floor; beyond it the floor goes on flat
        lines.append(f'    <geom name="lawn" type="hfield" hfield="lawn" quat="{quat}" rgba="0.35 0.55 0.25 1" '
                     f'friction="{GROUND_FRICTION}" {GROUND_CONTACT}/>')
    return "\n".join(lines)


def _chassis(config: MujocoConfig, ground: GroundSpec) -> str:
    g, b = PLATFORM, BODY
    plate = (g.chassis_length / 2, b.plate_width / 2, g.chassis_thickness / 2)
    parts = ['    <body name="chassis" pos="0 0 0">', '      <freejoint name="root"/>',
             f'      <geom name="plate" type="box" size="{_vec(plate)}" mass="{g.chassis_mass!r}" rgba="0.55 0.75 0.9 0.9" '
             f'friction="{0.6 * ground.friction!r} 0 0" {ROBOT_CONTACT}/>',
             f'      <site name="imu" pos="0 0 {b.imu_height!r}" size="0.01"/>',
             '      <camera name="follow" mode="trackcom" pos="-0.25 -0.75 0.4" xyaxes="0.95 -0.31 0 0.16 0.5 0.85"/>']
    parts += [_wheel(side, ground) for side in SIDES]
    if config.caster:
        parts.append(_caster(ground))
    if config.payload_kg > 0:
        parts.append(f'      <geom name="payload" type="box" size="0.03 0.03 0.01" pos="{config.payload_x_m!r} 0 '
                     f'{plate[2] + 0.01!r}" mass="{config.payload_kg!r}" rgba="0.8 0.4 0.2 1" {NO_CONTACT}/>')
    parts += [_leg(side, config, ground) for side in SIDES if fitted(config, side)]
    parts.append('    </body>')
    return "\n".join(parts)


def _wheel(side: str, ground: GroundSpec) -> str:
    """A rear wheel: a hinge with its bearing's friction, a tyre touching the ground at one point
    (a thin tyre does) with rolling friction, and a disc to look at."""
    g, s = PLATFORM, SIDE_SIGN[side]
    inertia = 0.5 * g.wheel_mass * g.wheel_radius ** 2  # a disc about its axle
    return (f'      <body name="{side}_wheel" pos="{g.axle_x!r} {s * g.track / 2!r} 0">'
            f'<inertial pos="0 0 0" mass="{g.wheel_mass!r}" diaginertia="{inertia / 2!r} {inertia!r} {inertia / 2!r}"/>'
            f'<joint name="{side}_wheel" axis="0 1 0" frictionloss="{BEARING_TORQUE_NM!r}"/>'
            f'<geom name="{side}_tyre" type="sphere" size="{g.wheel_radius!r}" condim="6" '
            f'friction="{ground.friction!r} {TORSION_M!r} {ground.rolling_resistance * g.wheel_radius!r}" '
            f'group="3" {ROBOT_CONTACT}/>'
            f'<geom type="cylinder" size="{g.wheel_radius!r} {BODY.wheel_width / 2!r}" zaxis="0 1 0" mass="0" '
            f'rgba="0.3 0.3 0.3 1" {NO_CONTACT}/></body>')


def caster_rolling(ground: GroundSpec) -> float:
    """The caster wheel's rolling-resistance coefficient: a 24 mm wheel rolls about 4x worse than
    a 106 mm one (rolling resistance goes roughly with 1/radius); the pymunk robot's figure."""
    return min(1.0, 4.0 * ground.rolling_resistance + 0.02)


def _caster(ground: GroundSpec) -> str:
    """A swivel caster: a fork on a vertical pivot, its wheel trailing behind it, its bottom level
    with the rear wheels' (the caster's post sets it so)."""
    g, b = PLATFORM, BODY
    drop = g.wheel_radius - g.caster_radius
    return (f'      <body name="caster" pos="{g.caster_x!r} 0 0"><joint name="caster_swivel" axis="0 0 1" '
            f'frictionloss="{BEARING_TORQUE_NM!r}"/>'
            f'<geom type="capsule" fromto="0 0 0 {-b.caster_trail!r} 0 {-drop!r}" size="0.003" mass="{b.caster_mass / 3!r}" '
            f'rgba="0.5 0.5 0.5 1" {NO_CONTACT}/>'
            f'<body name="caster_wheel" pos="{-b.caster_trail!r} 0 {-drop!r}"><joint name="caster_axle" axis="0 1 0" '
            f'frictionloss="{BEARING_TORQUE_NM / 10!r}"/>'
            f'<geom name="caster_tyre" type="sphere" size="{g.caster_radius!r}" mass="{2 * b.caster_mass / 3!r}" condim="6" '
            f'friction="{ground.friction!r} {TORSION_M / 4!r} {caster_rolling(ground) * g.caster_radius!r}" '
            f'rgba="0.3 0.3 0.3 1" {ROBOT_CONTACT}/></body></body>')


def _leg(side: str, config: MujocoConfig, ground: GroundSpec) -> str:
    """Coxa about a vertical axis at the hip, femur and tibia about horizontal axes along the body
    (the leg's own plane points sideways); each axis's sign makes a servo angle above 90 swing the
    foot forward (joint 1), lift it (joint 2) and turn the tibia outward (joint 3) on either leg."""
    g, b, s = PLATFORM, BODY, SIDE_SIGN[side]
    coxa_axis, lift_axis = f"0 0 {-s!r}", f"{s!r} 0 0"
    hip = f"{g.hip_x!r} {s * b.hip_lateral!r} {g.hip_y!r}"
    femur_end, tibia_end = f"0 {s * g.femur!r} 0", f"0 0 {-g.tibia!r}"
    tibia = "" if side in config.missing_tibia else (
        f'<body name="{side}_tibia" pos="{femur_end}">{_joint(side, 3, lift_axis)}'
        f'<geom type="capsule" fromto="0 0 0 {tibia_end}" size="0.006" mass="{b.tibia_kg * 0.75!r}" '
        f'rgba="0.2 0.2 0.2 1" {NO_CONTACT}/>'
        f'<geom name="{side}_foot" type="sphere" pos="{tibia_end}" size="{g.foot_radius!r}" mass="{b.tibia_kg * 0.25!r}" '
        f'friction="{ground.friction!r} 0 0" rgba="0.1 0.1 0.1 1" {ROBOT_CONTACT}/></body>')
    knee = "" if tibia else (f'<geom name="{side}_knee" type="sphere" pos="{femur_end}" size="{b.knee_radius!r}" '
                             f'mass="0" rgba="0.9 0.2 0.2 1" {ROBOT_CONTACT}/>')
    return (f'      <geom type="box" size="0.02 0.01 0.02" pos="{hip}" mass="{b.coxa_servo_kg!r}" rgba="0.1 0.1 0.1 1" '
            f'{NO_CONTACT}/>'
            f'<body name="{side}_coxa" pos="{hip}">{_joint(side, 1, coxa_axis)}'
            f'<geom type="capsule" fromto="0 0 0 0 {s * g.coxa!r} 0" size="0.01" mass="0" rgba="0.7 0.7 0.7 1" {NO_CONTACT}/>'
            f'<geom type="box" size="0.01 0.02 0.02" pos="0 {s * g.coxa!r} 0" mass="{b.femur_servo_kg!r}" '
            f'rgba="0.1 0.1 0.1 1" {NO_CONTACT}/>'
            f'<body name="{side}_femur" pos="0 {s * g.coxa!r} 0">{_joint(side, 2, lift_axis)}'
            f'<geom type="capsule" fromto="0 0 0 {femur_end}" size="0.008" mass="0" rgba="0.7 0.7 0.7 1" {NO_CONTACT}/>'
            f'<geom type="box" size="0.01 0.02 0.02" pos="{femur_end}" mass="{b.knee_servo_kg!r}" '
            f'rgba="0.1 0.1 0.1 1" {NO_CONTACT}/>{knee}{tibia}</body></body>')


def _joint(side: str, number: int, axis: str) -> str:
    spec = LEG_SERVOS[number - 1]
    return f'<joint name="{side}.{number}" axis="{axis}" armature="{ARMATURE_KGM2[spec.model]!r}"/>'


def _actuators(config: MujocoConfig) -> str:
    """A position servo per leg joint (gains and limits are set per trial, see ``world``)."""
    lines = ['  <actuator>']
    for side in SIDES:
        for number in (1, 2, 3):
            if fitted(config, side) and not (number == 3 and side in config.missing_tibia):
                lines.append(f'    <position name="{side}.{number}" joint="{side}.{number}" kp="1" '
                             f'forcerange="-1 1" ctrlrange="{-math.pi / 2!r} {math.pi / 2!r}"/>')
    return "\n".join(lines + ['  </actuator>'])


def _equalities(config: MujocoConfig) -> str:
    """Seized servos: their joints held rigidly at the seized angle (the jammed gears)."""
    angle = math.radians(config.seized_angle_deg - 90.0)
    held = [f'    <joint name="seized {j}" joint1="{j}" polycoef="{angle!r} 0 0 0 0"/>' for j in config.seized_joints
            if not (j.endswith(".3") and j.split(".")[0] in config.missing_tibia)]
    return "\n".join(['  <equality>', *held, '  </equality>']) if held else ""


def _sensors() -> str:
    """The board's IMU (report 9.2.1): an accelerometer and a gyro at the plate's centre."""
    return ('  <sensor><accelerometer name="accel" site="imu"/><gyro name="gyro" site="imu"/></sensor>')


def _vec(values: tuple[float, ...]) -> str:
    return " ".join(repr(float(v)) for v in values)
