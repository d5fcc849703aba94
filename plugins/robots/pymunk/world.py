"""One placement of a model in a fresh space: what a trial or a rest steps and measures.

A world is built for every trial, as a person puts the robot down at the start line, so no
trial inherits anything from the one before (and, with noise off, a trial is bit-identical
to any other run of it). Every model offers the same face to the trial loop: its actuators
(each drives one or more named joints: a crawler servo, a platform leg), a cheap raw
``state()`` sampled during the trial, and ``measure()``, which turns the sampled states into
encoder counts and signals afterwards, vectorised. On the platform, noise may add the power
cable's pull (report 5.3: a 3 m bench-supply cable) as a very soft spring from far behind.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pymunk

from gaitlab.contracts import Signal
from gaitlab.plugins.robots.pymunk import ground as grounds
from gaitlab.plugins.robots.pymunk.config import PymunkConfig, rest_pose
from gaitlab.plugins.robots.pymunk.crawler import Crawler, CrawlerGeometry
from gaitlab.plugins.robots.pymunk.noise import TrialNoise
from gaitlab.plugins.robots.pymunk.platform import (
    HALF_GAP_M, SIDES, Contacts, Couplings, Half, PlatformGeometry, couple)
from gaitlab.plugins.robots.pymunk.leg import Leg
from gaitlab.plugins.robots.pymunk.servo import Servo

Actuator = Servo | Leg

GRAVITY = (0.0, -9.81)
#: allowed contact overlap; chipmunk's default (0.1) assumes pixels, here it would be 10 cm
COLLISION_SLOP_M = 0.0005
PLATFORM = PlatformGeometry()
CRAWLER = CrawlerGeometry()
POSE_COLUMNS = ("x_m", "y_m", "pitch_deg")
#: the power cable's pull comes from this far behind, so it hardly changes over a trial
CABLE_ANCHOR_M = 100.0

Profiles = dict[str, tuple[np.ndarray, np.ndarray]]


class World:
    """A space with one model in it, its actuators and its measurements."""

    names: tuple[str, ...] = ()
    ppr: int = 400

    def __init__(self, config: PymunkConfig, spec: grounds.GroundSpec, profiles: Profiles, noise: TrialNoise):
        self.config, self.spec, self.noise = config, spec, noise
        self.dt = 1.0 / config.physics_hz
        self.space = pymunk.Space()
        self.space.gravity = GRAVITY
        self.space.iterations = config.solver_iterations
        self.space.collision_slop = COLLISION_SLOP_M
        placed_at = grounds.BUILT_BEHIND_M + noise.ground_offset_m
        for i, side in enumerate(SIDES):
            xs, ys = profiles[side]
            grounds.add_strip(self.space, side, xs, ys, placed_at, HALF_GAP_M[side], noise.friction_scale[i])
        ground_y = max(grounds.height_at(*profiles[side], placed_at) for side in SIDES)
        self.actuators: list[Actuator] = []
        self._build(ground_y)
        self.step = fast_stepper(self.space, self.dt)

    def _build(self, ground_y: float) -> None:
        raise NotImplementedError

    def _scales(self, joints: tuple[str, ...]) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The servo speed and torque scales of ``joints``, picked from the noise by name."""
        index = [self.names.index(j) for j in joints]
        return (tuple(self.noise.servo_speed_scale[i] for i in index),
                tuple(self.noise.servo_torque_scale[i] for i in index))

    # ------------------------------------------------------------------ running

    def run(self, steps: int) -> None:
        for _ in range(steps):
            self.step()

    def command(self, angles: dict[str, float]) -> None:
        """Send servo angles (degrees) to the actuators this model has (each needs all its joints)."""
        for actuator in self.actuators:
            if all(j in angles for j in actuator.joints):
                actuator.command([angles[j] for j in actuator.joints])

    def state(self) -> tuple[float, ...]:
        raise NotImplementedError

    def measure(self, t: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, dict[str, Signal]]:
        """Encoder counts (n,2) since the first sample, and the signals, from sampled states."""
        raise NotImplementedError

    def _counts(self, revs: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """Wheel turns since the first sample -> pulses, with the trial's slip and edge phase."""
        out = []
        for i, r in enumerate(revs):
            phase = self.noise.encoder_phase[i]
            pulses = (r - r[0]) * self.ppr * self.noise.encoder_scale[i]
            out.append(np.floor(pulses + phase) - math.floor(phase))
        return np.stack(out, axis=1).astype(np.int64)


class PlatformWorld(World):
    """The wheeled two-legged platform as two coupled sagittal halves."""

    names = tuple(f"{side}.{j}" for side in SIDES for j in (1, 2, 3))
    ppr = PLATFORM.encoder_ppr

    def _build(self, ground_y: float) -> None:
        c, contacts = self.config, Contacts.on(self.spec)
        self.halves: list[Half] = []
        for side in SIDES:
            speeds, torques = self._scales(tuple(f"{side}.{j}" for j in (1, 2, 3)))
            half = Half(self.space, side, PLATFORM, ground_y=ground_y, leg=c.legs in ("both", side),
                        caster=c.caster, contacts=contacts, rolling_resistance=self.spec.rolling_resistance,
                        gain_per_s=c.servo_gain, mirror=c.mirror_right and side == "right",
                        speed_scales=speeds, torque_scales=torques, rest_pose_deg=rest_pose(c))
            self.actuators += half.actuators
            self.halves.append(half)
        self.split = len(self.halves[0].state())
        left, right = self.halves
        couple(self.space, left, right, Couplings(c.yaw_damping, c.roll_force))
        if self.noise.cable_n > 0.0:
            self._add_cable(self.noise.cable_n)

    def _add_cable(self, pull_n: float) -> None:
        """The bench supply's cable (report 5.3) trailing behind: a near-constant backward pull
        on each half, a very soft spring anchored far behind the start line."""
        for half in self.halves:
            at = half.chassis.position
            cable = pymunk.DampedSpring(self.space.static_body, half.chassis, (at.x - CABLE_ANCHOR_M, at.y),
                                        (0.0, 0.0), 0.0, pull_n / 2 / CABLE_ANCHOR_M, 0.0)
            self.space.add(cable)

    def state(self) -> tuple[float, ...]:
        return self.halves[0].state() + self.halves[1].state()

    def measure(self, t: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, dict[str, Signal]]:
        (rev_l, left, ang_l), (rev_r, right, ang_r) = (
            self.halves[0].measure(states[:, :self.split]), self.halves[1].measure(states[:, self.split:]))
        yaw = np.degrees(np.arctan2(right[:, 0] - left[:, 0], PLATFORM.track))
        signals = {"pose": Signal(t, (left + right) / 2, POSE_COLUMNS, "m,m,deg"),
                   "pose.left": Signal(t, left, POSE_COLUMNS, "m,m,deg"),
                   "pose.right": Signal(t, right, POSE_COLUMNS, "m,m,deg"),
                   "yaw": Signal(t, yaw[:, None], ("yaw_deg",), "deg")}
        _add_joint_signal(signals, t, {**ang_l, **ang_r})
        return self._counts((rev_l, rev_r)), signals


class CrawlerWorld(World):
    """The section-4 crawler on the left ground strip; both encoders read its odometer."""

    names = ("leg.1", "leg.2")
    ppr = CRAWLER.encoder_ppr

    def _build(self, ground_y: float) -> None:
        c, spec = self.config, self.spec
        speeds, torques = self._scales(self.names)
        self.crawler = Crawler(self.space, CRAWLER, ground_y=ground_y, body_friction=0.5 * spec.friction,
                               foot_friction=spec.friction, gain_per_s=c.servo_gain,
                               speed_scales=speeds, torque_scales=torques, rest_pose_deg=rest_pose(c))
        self.actuators += list(self.crawler.servos.values())

    def state(self) -> tuple[float, ...]:
        return self.crawler.state()

    def measure(self, t: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, dict[str, Signal]]:
        revs, pose, angles = self.crawler.measure(states)
        signals = {"pose": Signal(t, pose, POSE_COLUMNS, "m,m,deg")}
        _add_joint_signal(signals, t, angles)
        return self._counts((revs, revs)), signals


def _add_joint_signal(signals: dict[str, Signal], t: np.ndarray, angles: dict[str, np.ndarray]) -> None:
    """The measured servo angles (what each servo's potentiometer would read), if any."""
    if angles:
        signals["joint_deg"] = Signal(t, np.stack(list(angles.values()), axis=1), tuple(angles), "deg")


def fast_stepper(space: pymunk.Space, dt: float) -> Callable[[], None]:
    """A no-argument step of ``dt`` that skips ``Space.step``'s per-call Python bookkeeping.

    ``Space.step`` checks new bodies and flushes add/remove queues and post-step callbacks
    around the C step, a few microseconds a call, a fifth of a trial's time. A trial adds
    nothing mid-step and uses no callbacks, so after one ordinary step (which runs the checks)
    the C function is called directly. Falls back to ``Space.step`` if pymunk's internals move.
    """
    space.step(dt)
    try:
        from pymunk._chipmunk import lib
        c_step, handle = lib.cpSpaceStep, space._space
    except (ImportError, AttributeError):
        return lambda: space.step(dt)
    return lambda: c_step(handle, dt)


WORLDS: dict[str, type[World]] = {"platform": PlatformWorld, "crawler": CrawlerWorld}
