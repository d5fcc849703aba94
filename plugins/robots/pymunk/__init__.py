"""The built-in simulator robot ``robot=pymunk``: the seed report's platform in 2D physics.

Model (``model=platform``). The report's platform (section 5): an acrylic chassis, two 106 mm
rubber rear wheels with 400-pulse encoders, a front caster, and two Lynxmotion 3-DOF legs at
the front corners (HS-422 on joints 1 and 3, HS-645MG on joint 2). A side view cannot turn, so
the robot is two sagittal half-models in one space: each is half the chassis, one wheel and
its encoder, half the caster and one leg, on its own strip of ground, never touching the other
half. The stiff plate gives both halves one pitch (a gear joint) and one height (a level lock
that gives way at ``roll_force``, so uneven ground can rock them); a zero-stiffness damper on
the halves' fore-aft gap stands for yaw inertia, scrubbing and the feet's sideways grip. It is
weak, so a half whose foot is up follows its pushed partner only partly: an asymmetric gait
makes the halves travel differently, the encoders count differently and
``(c1 + c2) - alpha*|c1 - c2|`` punishes it; ``yaw = atan((x_right - x_left) / track)``.

Joints (see :mod:`.leg`). Tables hold servo angles 0..180 (90 = centre) in columns
``left.1 .. right.3``; angles are clipped to that range. The real leg points sideways: joint 1
(coxa) swings it about a vertical axis, joints 2 (femur, > 90 lifts) and 3 (tibia, > 90 turns
outward) move in the leg's own sideways plane. The side view sees the foot where the 3D
kinematics put it: fore-aft ``x = reach * sin(s1 - 90)`` and height ``z`` from joints 2-3, with
``reach = coxa + femur cos(a) + tibia sin(a + b)`` (30, 60, 85 mm). At (90, 90, 90) the femur is
level, the tibia hangs down and the foot just touches flat ground; the rest pose (90, 150, 90)
lifts it. ``mirror_right`` flips the right servos (180 - s).

Servos. The foot is a small body (the tibia and knee servo) held to its target in the chassis
frame by two axis constraints whose anchors move to the kinematic target every 20 ms PWM frame.
Their limits come from the servos through the leg's levers, per command: fore-aft force <=
coxa torque / reach, vertical force <= min(femur torque / its lever, tibia torque / its lever),
speeds <= rated speed (0.16 or 0.20 s/60 deg) times the same levers, each torque (4.1 or
9.6 kg*cm) less what the commanded speed costs on a DC motor's torque-speed line. So the coxa
takes the fore-aft push and the femur servo the weight, as on the robot. The crawler's joints
are chipmunk limit joints (min = max = target) with the same speed, torque and derating.

Ground. ``ground=flat|grass`` presets of friction, roughness (smoothed-noise height profile,
thick segments so a pressed foot never tunnels) and rolling resistance (axle friction on a
wheel while its tyre touches), each overridable.

Noise (on by default). Per trial, from ``SeedSequence([seed, trial_index])`` only: each side's
friction, each servo's speed and torque, each encoder's pulses per metre (slip) and start phase,
the servo frame phase, the pull of the power cable trailing behind (report 5.3; 0..2x
``noise_cable_n``) and, on rough ground, where on the lawn the robot is put down. The drawn
values are in ``Telemetry.info["noise"]``. Noise off: the same seed gives bit-identical runs.
A walking gait's fitness varies by about 4-12% (coefficient of variation) over trials on flat
ground, 25-40% on grass.

Trials. Each trial builds a fresh space with the robot at the start line, legs in the rest
pose, settles it for ``settle_s`` and then plays the table ``protocol.cycles`` times. So the
rest between trials is not simulated (``rest()`` returns at once): nothing it simulated would be
seen. Modes of
report 9.2 are config: ``legs=left|right``, ``locked_joints=[1,2]``, ``caster=false``.

Wheel spin (report 9.1.6). A wheel off the ground for more than a few samples keeps only its
bearing's friction, so it spins on and its encoder counts rotation, not travel. Walking gaits
keep both wheels down (counts match travel within ~10%); gaits that press both feet down far
back lift the wheels and can overcount by metres.

The crawler (``model=crawler``). The report's section-4 robot: a box with one 2-joint leg
(``leg.1`` hip, ``leg.2`` knee), scored by distance, so the body's pose is recorded; its two
"encoders" are a virtual odometer of the platform's wheel so encoder fitness reads distance.

Limits. Planar contact only: no lateral slip, roll or toppling of the whole robot; the yaw
damper is a stand-in, not rigid-body yaw dynamics, and a turning robot's heading does not bend
its path. The leg's foot moves in a straight line between targets (not along the joints'
arcs), the force limits are per axis (not the joints' exact torque polytope), the lateral foot
force and the knee's load from the coxa's push (taken by the brackets) are not modelled. Each
leg stride moves the robot by at most the chord of the coxa's sweep (0.09 m for +-30 degrees
at the 90 mm centre reach), the far half about half of that; the torque-speed derating follows
the commanded speed; grass is bumps, friction and rolling drag; the cable pulls straight back.
"""

from __future__ import annotations

from typing import Any

from gaitlab.contracts import Robot
from gaitlab.hookspecs import hookimpl
from gaitlab.plugins.robots.pymunk.robot import PymunkRobot

__all__ = ["PymunkRobot", "gaitlab_robots"]


@hookimpl
def gaitlab_robots() -> list[type[Robot[Any]]]:
    """The simulator robot."""
    return [PymunkRobot]
