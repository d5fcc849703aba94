"""``PymunkRobot``: the simulated robot behind ``robot=pymunk`` (lifecycle, trial loop, telemetry)."""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from gaitlab.contracts import JointTable, Motion, Protocol, Robot, Telemetry, config_dict, keep_pace
from gaitlab.errors import RobotError
from gaitlab.plugins.robots.pymunk import ground as grounds
from gaitlab.plugins.robots.pymunk import noise as noises
from gaitlab.plugins.robots.pymunk.config import LEG_JOINTS, PymunkConfig, check_combination, limits, rest_pose
from gaitlab.settings import check_config

# The physics (pymunk and the robot models) is imported when a robot is made, not when the
# plugin registers: every gaitlab command registers it, few of them simulate.
if TYPE_CHECKING:
    from gaitlab.plugins.robots.pymunk.platform import PlatformGeometry
    from gaitlab.plugins.robots.pymunk.world import World

#: entropy tag of the ground profiles, so they never share a stream with a trial's noise
GROUND_TAG = 0x67726F756E64
#: a watched trial's samples are handed out this many at a time (0.1 s of a trial at 40 Hz)
LIVE_BATCH = 4


class PymunkRobot(Robot[PymunkConfig]):
    """The report's platform (or its 2D crawler) simulated in pymunk, with per-trial noise.

    See :mod:`gaitlab.plugins.robots.pymunk` for the model and its limits.
    """

    name = "pymunk"
    simulator = True       # trials cost no robot time: the report may play more of them
    deterministic = True   # noise comes from (seed, trial index) alone
    incidental_settings = ("realtime",)   # pacing only: the physics is the same

    def __init__(self, config: PymunkConfig | None = None, seed: int = 0):
        from gaitlab.plugins.robots.pymunk.world import WORLDS

        super().__init__(config, seed)
        check_config(self.config, "robot")
        check_combination(self.config)
        c = self.config
        self.ground = grounds.resolve(c.ground, c.friction, c.roughness_m, c.rolling_resistance)
        self.world_cls = WORLDS[c.model]
        self.frame_steps = max(1, round(c.servo_frame_s * c.physics_hz))
        self.profiles = {side: grounds.profile(self.ground.roughness_m, self._ground_rng(i))
                         for i, side in enumerate(("left", "right"))}
        self.world: World | None = None

    @property
    def joints(self) -> tuple[str, ...]:
        """The model's joints: ``left.1 .. right.3`` for the platform, ``leg.1, leg.2`` for the crawler."""
        return tuple(self.world_cls.names)

    @property
    def noisy(self) -> bool:
        return bool(self.config.noise)

    def _ground_rng(self, side: int) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([self.seed, GROUND_TAG, side]))

    # ------------------------------------------------------------------ lifecycle

    def connect(self) -> None:
        """Nothing to open; the first trial or rest puts the robot down at the start line."""
        super().connect()

    def close(self) -> None:
        self.world = None
        super().close()

    def rest(self, seconds: float) -> None:
        """Rest between trials, which a simulator need not simulate: every trial puts the robot
        down afresh at the start line (settled, with that trial's seeded noise), so nothing a rest
        would simulate is ever seen. It returns at once, as the replay robot's does."""

    def _run_trial(self, table: JointTable, protocol: Protocol, trial_index: int) -> Telemetry:
        columns = self._columns(table)
        commands = self._commands(table, protocol.cycles)
        noise = self._noise(trial_index)
        self.world = self._place(noise)
        live = _Live(self, self.world) if self.watched or self.config.realtime else None
        telemetry = _play(self.world, table.joints, columns, commands, protocol.step_period_s,
                          (noise.frame_phase_steps, self.frame_steps), live)
        telemetry.info.update(self._info(noise, trial_index, telemetry))
        return telemetry

    # ------------------------------------------------------------------ trial set-up

    def _columns(self, table: JointTable) -> dict[str, int]:
        """Table column per joint this model drives; RobotError when the joints do not fit."""
        allowed, needed = self.world_cls.names, self._driven_joints()
        extra = [j for j in table.joints if j not in allowed]
        missing = [j for j in needed if j not in table.joints]
        if extra or missing or len(set(table.joints)) != len(table.joints):
            raise RobotError(f"joint table has joints {', '.join(table.joints)}; the pymunk {self.config.model} "
                             f"model expects {', '.join(allowed)} (use a gait for this model or set robot.model)")
        return {j: table.joints.index(j) for j in needed}

    def _driven_joints(self) -> tuple[str, ...]:
        legs = self.config.legs
        return tuple(j for j in self.world_cls.names if legs == "both" or j.startswith(legs))

    def _commands(self, table: JointTable, cycles: int) -> np.ndarray:
        """Every step's servo angles for the whole trial: clipped to the servo range, locks applied."""
        angles = np.clip(np.asarray(table.angles, dtype=float), 0.0, 180.0)
        for i, joint in enumerate(table.joints):
            if int(joint.rsplit(".", 1)[1]) in self.config.locked_joints:
                angles[:, i] = self.config.locked_angle_deg
        return np.tile(angles, (cycles, 1))

    def _noise(self, trial_index: int) -> noises.TrialNoise:
        servos = len(self.world_cls.names)
        if not self.config.noise:
            return noises.nominal(servos)
        c = self.config
        rough = self.ground.roughness_m > 0.0
        spread = noises.NoiseSpread(c.noise_friction, c.noise_servo, c.noise_encoder,
                                    c.placement_span_m if rough else 0.0, c.noise_cable_n)
        return noises.draw(self.seed, trial_index, spread, servos, self.frame_steps)

    def _place(self, noise: noises.TrialNoise) -> World:
        """A fresh world with the robot at the start line, legs at rest, settled."""
        world = self.world_cls(self.config, self.ground, self.profiles, noise)
        world.command(self._rest_angles())
        world.run(round(self.config.settle_s * self.config.physics_hz))
        return world

    def _rest_angles(self) -> dict[str, float]:
        pose = rest_pose(self.config)
        return {j: pose[int(j.rsplit(".", 1)[1]) - 1] for j in self.world_cls.names}

    # ------------------------------------------------------------------ record

    def _info(self, noise: noises.TrialNoise, trial_index: int, telemetry: Telemetry) -> dict[str, Any]:
        pose = telemetry.signals["pose"].values
        return {"robot": "pymunk", "model": self.config.model, "seed": self.seed, "trial_index": trial_index,
                "noise": noise.info() if self.config.noise else None,
                "distance_m": float(pose[-1, 0] - pose[0, 0])}

    def motion(self) -> Motion | None:
        """The platform's legs and wheels for the exploit detector (the crawler has no wheels)."""
        from gaitlab.plugins.robots.pymunk.platform import SERVO_SPECS as PLATFORM_SERVOS
        from gaitlab.plugins.robots.pymunk.world import PLATFORM

        if self.config.model != "platform":
            return None
        g, coxa = PLATFORM, PLATFORM_SERVOS[1]
        legs = [side for side in ("left", "right") if self.config.legs in ("both", side)]
        return Motion(metres_per_pulse=2 * math.pi * g.wheel_radius / g.encoder_ppr,
                      legs=tuple((f"{side}.1", f"{side}.2", f"{side}.3") for side in legs),
                      coxa_m=g.coxa, femur_m=g.femur, tibia_m=g.tibia, ground_z_m=_foot_ground_z(g, self.config.caster),
                      coxa_speed_deg_s=60.0 / coxa.s_per_60deg,
                      mirrored=tuple(self.config.mirror_right and side == "right" for side in legs))

    def signals(self) -> tuple[str, ...]:
        """The body pose and the measured servo angles; the platform also each half's pose and the yaw."""
        if self.config.model == "platform":
            return ("pose", "pose.left", "pose.right", "yaw", "joint_deg")
        return ("pose", "joint_deg")

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        """Each driven joint's safe range (robot.joint_min_deg/joint_max_deg per leg joint): the run
        clips or refuses tables beyond it, as on the real platform."""
        per_joint = limits(self.config)
        return {j: per_joint[int(j.rsplit(".", 1)[1]) - 1] for j in self._driven_joints()}

    def describe(self) -> dict[str, Any]:
        """Model facts for the record: geometry, servos, ground, noise and solver settings."""
        from gaitlab.plugins.robots.pymunk.crawler import SERVO_SPECS as CRAWLER_SERVOS
        from gaitlab.plugins.robots.pymunk.platform import SERVO_SPECS as PLATFORM_SERVOS
        from gaitlab.plugins.robots.pymunk.world import CRAWLER, PLATFORM

        c = self.config
        platform = c.model == "platform"
        servos = PLATFORM_SERVOS if platform else CRAWLER_SERVOS
        return {"backend": f"pymunk (chipmunk {_chipmunk_version()})", "model": c.model,
                "joints": list(self.world_cls.names), "driven_joints": list(self._driven_joints()),
                "geometry": (PLATFORM if platform else CRAWLER).describe(),
                "servos": {f"joint {j}": spec.describe() for j, spec in servos.items()},
                "ground": {"preset": c.ground, **self.ground.describe()},
                "config": config_dict(c), "legs_joints": LEG_JOINTS[c.model]}


def _foot_ground_z(g: PlatformGeometry, caster: bool) -> float:
    """Where a foot below the hip meets flat ground (m, from the hip, in the chassis frame) with the
    robot at rest. On wheels and caster the plate is level and at servo centre (90, 90, 90) the
    foot just touches; without the caster the plate rests nose-down on its front edge, so the
    ground is that much nearer the hips."""
    if caster:
        return -float(g.tibia)
    edge = np.array([g.chassis_length / 2, -g.chassis_thickness / 2])
    to_axle = np.array([g.axle_x, 0.0]) - edge
    # the ground runs from the plate's front edge tangent under the wheel
    tilt = math.atan2(-to_axle[1], -to_axle[0]) + math.asin(g.wheel_radius / float(np.hypot(*to_axle)))
    below_hip = g.hip_y - edge[1] + math.tan(tilt) * (edge[0] - g.hip_x)
    return -float(below_hip - g.foot_radius / math.cos(tilt))


def _chipmunk_version() -> str:
    import pymunk
    return pymunk.chipmunk_version.split("-")[0]


# ----------------------------------------------------------------------------- the trial loop


class _Live:
    """A trial watched as it runs: its samples handed out as they are simulated (a few at a time),
    at ``robot.realtime`` pace. Only reads what the trial loop sampled, so the trial is the same."""

    def __init__(self, robot: PymunkRobot, world: World):
        self.robot, self.world = robot, world
        self.hz, self.realtime = world.config.physics_hz, robot.config.realtime
        self.started, self.sent = time.monotonic(), 0
        self.times: list[float] = []

    def sampled(self, at: int, states: list[tuple[float, ...]], last: bool = False) -> None:
        """The state at physics step ``at`` was just sampled (the last one: the trial's end)."""
        self.times.append(at / self.hz)
        keep_pace(self.started, self.times[-1], self.realtime)
        if self.robot.watched and (last or len(states) - self.sent >= LIVE_BATCH):
            self._hand_out(states)

    def _hand_out(self, states: list[tuple[float, ...]]) -> None:
        # counts are relative to the trial's first sample, one sample at a time: measuring the
        # first sample with the new ones gives exactly the counts the whole trial's measure gives
        rows = [0, *range(max(self.sent, 1), len(states))]
        counts, _ = self.world.measure(np.array(self.times)[rows], np.array(states)[rows])
        new = counts if self.sent == 0 else counts[1:]
        self.robot.sample(np.array(self.times[self.sent:]), new)
        self.sent = len(states)


def _play(world: World, joints: tuple[str, ...], columns: dict[str, int], commands: np.ndarray,
          step_period_s: float, frames: tuple[int, int], live: _Live | None = None) -> Telemetry:
    """Step the world through ``commands`` (one row a step); sample at each step and at the end
    (``live``, when watched or paced, is told of each sample).

    A servo takes the latest command at its next PWM frame (every ``frame_steps`` physics steps,
    offset by ``phase``), as a real servo does, so a command waits up to one frame. Targets are
    precomputed per servo and the loop only steps, writes targets and reads raw state.
    """
    phase, frame_steps = frames
    hz = world.config.physics_hz
    starts = np.ceil(np.arange(len(commands)) * step_period_s * hz - 1e-9).astype(int)
    total = int(math.ceil(len(commands) * step_period_s * hz - 1e-9))
    targets = [_Target(a, commands[:, [columns[j] for j in a.joints]], step_period_s)
               for a in world.actuators if all(j in columns for j in a.joints)]
    pos, states, step = 0, [], world.step
    for at, row in _schedule(starts, total, phase, frame_steps):
        for _ in range(at - pos):
            step()
        pos = at
        if row < 0:
            states.append(world.state())
            if live is not None:
                live.sampled(at, states)
        else:
            _send(targets, row)
    for _ in range(total - pos):
        step()
    states.append(world.state())
    if live is not None:
        live.sampled(total, states, last=True)
    sample_t = np.append(np.unique(starts), total) / hz
    counts, signals = world.measure(sample_t, np.array(states))
    return Telemetry(encoder_t=sample_t, encoder_counts=counts, command_t=np.arange(len(commands)) * step_period_s,
                     command_deg=commands, joints=joints, signals=signals)


def _schedule(starts: np.ndarray, total: int, phase: int, frame_steps: int) -> list[tuple[int, int]]:
    """(physics step, row) events in order: row -1 samples the state at a command's start,
    row >= 0 sends that table row to the servos at a PWM frame (only when it is new)."""
    samples = [(int(at), -1) for at in np.unique(starts)]
    ticks = np.arange(phase, total, frame_steps)
    rows = np.searchsorted(starts, ticks, side="right") - 1
    fresh = (rows >= 0) & (rows != np.concatenate([[-1], rows[:-1]]))
    sends = [(int(at), int(row)) for at, row in zip(ticks[fresh], rows[fresh])]
    return sorted(samples + sends)


class _Target:
    """One actuator's precomputed writes per command (targets, force and speed limits)."""

    def __init__(self, actuator: Any, angles: np.ndarray, step_s: float):
        self.apply, self.last = actuator.apply, None
        self.values = actuator.plan(angles, step_s)


def _send(targets: list[_Target], row: int) -> None:
    """Write one row's targets into the actuators (unchanged ones skipped)."""
    for target in targets:
        value = target.values[row]
        if value != target.last:
            target.apply(value)
            target.last = value
