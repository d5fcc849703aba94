"""The built-in 3D simulator robot ``robot=mujoco``: the seed report's platform in MuJoCo.

The same robot as ``robot=pymunk`` (its dimensions, masses, servos, safe joint range, ground
presets and per-trial noise are read from the pymunk plugin), the same contract and trial
protocol, but one rigid body in three dimensions: topples, turns and wheel spin happen as
physics, not as rules. See :mod:`.model` for the MJCF model.

What is physics. The chassis is a free body on two rear wheels (hinges, 106 mm, 60 g, bearing
friction) and a swivel caster (a vertical pivot with a trailing wheel); each leg is the
Lynxmotion chain of three hinges, joint 1 (coxa) about a vertical axis at the hip, joints 2
(femur) and 3 (tibia) about horizontal axes in the leg's sideways plane, with the pymunk
model's lengths (30, 60, 85 mm) and its leg mass spread over the servos and links. Contacts
(MuJoCo's soft constraints, elliptic friction cones) are the tyres, the caster's wheel, the
rubber feet and the plate against the ground. A tyre's rolling resistance is rolling friction at
its contact (``c_rr * radius``, on the pymunk presets' ``c_rr``): it acts while, and only while,
the tyre is loaded, so a wheel that leaves the ground keeps only its bearing's friction and
spins on, its encoder counting rotation, not travel (report 9.1.6). The robot turns because
its feet push it sideways and round (real yaw dynamics, no damper), rolls and pitches as its
feet lift a side, and topples if a gait throws it over. Servos: a P loop on a DC motor, its
torque clipped to the stall torque (HS-422 4.1 kg cm on joints 1 and 3, HS-645MG 9.6 kg cm on
joint 2) and derated by back-EMF from the actual speed (``stall * (1 - w / w0)``, ``w0`` the
rated 0.16 or 0.20 s/60 deg), with the motor's rotor inertia reflected through the gears; a
servo takes a new target at each 20 ms PWM frame. The IMU (report 9.2.1) is MuJoCo's
accelerometer and gyro at the board, recorded as ``/signal/imu`` in the serial robot's units.
The power cable (report 5.3) pulls the chassis back along the track.

What is a stand-in. A tyre touches the ground at one point (a sphere of the wheel's radius on
its hinge; a thin tyre does); rolling resistance and a contact patch's resistance to twisting
are per-contact coefficients, not tyre mechanics; the servo has no deadband, backlash or gear
friction, and its rotor inertia is estimated (a small DC motor through a 150-200:1 train); the
lawn is a height field of smoothed Gaussian bumps (the pymunk profile's 8 mm and 6 cm, now in
two dimensions, on a 45 mm grid: their correlation length), not grass blades; the cable is a constant force. Dimensions and masses that
a side view never needed (the plate's 13 cm width, the hips at its front corners, the caster's
12 mm trail) are estimates from the parts list. The leg geometry leaves the rear wheels about a
quarter of the weight (1.4 N each, the caster 7.7 N with the legs up), so a foot pressing down
at a front corner soon lifts the wheel on its side: this, not slip, is why a walking gait's
encoders count 40-90% of the ground its wheels cover here (pymunk: about 90-100%). With one
leg, the coxa's arc turns the robot: a gripping foot sweeping back ahead of the hip turns it
away from the leg (as in the pymunk robot and report 9.2.3), behind the hip towards it (the
foot moves inwards along its arc and pushes the nose out), which the side view cannot show.

Trials. Each trial puts the robot down at the start line with the legs at rest (``settle_s``;
so the rest between trials is not simulated, ``rest()`` returns at once), then plays the table
``protocol.cycles`` times inside one MuJoCo rollout at ``physics_hz``; the state is sampled as
each command starts. A chassis tilted more than ``topple_deg`` from upright
at a sample ends the trial there: ``Telemetry.outcome = "toppled"``, with the tilt and the time
in the reason and ``info["toppled_at_s"]``; the run's ``outcomes.toppled`` rule applies (default:
penalise). Within the platform's safe joint range a topple is rare (none in 120 random gaits);
with the servos' whole travel (``robot.joint_min_deg=[0,0,0]``) a kicking leg throws it over.

Modes and variations (all config): ``legs=left|right``, ``locked_joints=[1,2]`` (report 9.2),
``caster=false``, ``mirror_right``; ground ``flat|grass|slope`` (``slope_deg``, uphill ahead;
``friction``, ``roughness_m``, ``rolling_resistance`` override the preset); damage for the
adaptation work: ``weak_joints`` (a servo left with ``weak_torque_share`` of its torque),
``seized_joints`` (gears jammed at ``seized_angle_deg``: the joint held rigidly),
``missing_tibia`` (a leg's lower leg broken off: that leg cannot push, and the exploit detector
stops counting it), ``payload_kg`` at ``payload_x_m``.

Noise (on by default). Per trial from ``SeedSequence([seed, trial_index])`` only, and the very
draws of the pymunk robot (so both engines see the same scales in a trial): each side's friction
(its tyre and foot), each servo's speed and torque, each encoder's pulses per metre and edge
phase, the servo frame phase, the cable's pull and, on the lawn, where the robot is put down;
plus the IMU's white noise (MPU-6050 datasheet densities, its own stream from the same seed and
trial index). All in ``Telemetry.info["noise"]``. Noise off: a seed gives bit-identical telemetry.

Signals: ``pose`` (``x_m``, ``y_m`` the height as in the pymunk side view, ``pitch_deg``,
``roll_deg``, ``yaw_deg``, ``lateral_m``; in the ground's frame, so on a slope x runs along it),
``pose.left``/``pose.right`` (each wheel's centre and ``path_m``, the ground it rolled over: the
wheel's ground truth), ``yaw``, ``imu``, ``joint_deg`` (what the servos' potentiometers read).
See :mod:`.signals`. ``gaitlab report`` draws the walk with MuJoCo's renderer (headless EGL or
OSMesa, :mod:`.engine`), replaying the trial; without OpenGL it draws the side-view schematic.

Speed: about half the pymunk robot's (a full 18 s trial, of which 15.3 s are simulated, in
about 46 ms of CPU on a quiet core, about 390x real time; 95% of it inside MuJoCo's stepping, the
constraint solver the largest part); the lawn's height field costs nearly twice that (about
210x: its collision tests, one per prism under a part, and the extra contacts they make). ``benchmarks/sim_speed.py --profile`` measures it;
``benchmarks/engines.py`` compares the engines (``benchmarks/RESULTS-engines.md``).

The exploit detector (:mod:`gaitlab.exploits`) is trained on both engines' trials; it flags
3-5% of this robot's honest walks (about 1% on pymunk; ``benchmarks/exploits.py``), so a study
where every penalised trial matters can set ``outcomes.suspect.then=tell``.
"""

from __future__ import annotations

from typing import Any

from gaitlab.contracts import Robot
from gaitlab.hookspecs import hookimpl
from gaitlab.plugins.robots.mujoco.robot import MujocoRobot

__all__ = ["MujocoRobot", "gaitlab_robots"]


@hookimpl
def gaitlab_robots() -> list[type[Robot[Any]]]:
    """The 3D simulator robot."""
    return [MujocoRobot]
