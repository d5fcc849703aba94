"""``MujocoRobot``: the simulated robot behind ``robot=mujoco`` (lifecycle, trial loop, telemetry)."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gaitlab.contracts import JointTable, Motion, Protocol, Robot, Telemetry, config_dict, hand_out_paced
from gaitlab.errors import RobotError
from gaitlab.plugins.robots.mujoco import ground as grounds
from gaitlab.plugins.robots.mujoco.config import JOINTS, MujocoConfig, check_combination, fitted, limits, rest_pose
from gaitlab.plugins.robots.pymunk import noise as noises
from gaitlab.plugins.robots.pymunk.ground import GroundSpec
from gaitlab.settings import check_config

# MuJoCo is imported when a robot first simulates, not when the plugin registers: every gaitlab
# command registers it, few of them simulate.
if TYPE_CHECKING:
    from gaitlab.plugins.robots.mujoco.world import Placement, Platform

#: entropy tags of the lawn and of the IMU's own noise, so neither shares a stream with a trial's noise
GROUND_TAG = 0x67726F756E64
IMU_TAG = 0x696D75
#: the IMU's white noise (MPU-6050 datasheet: 400 ug/sqrt(Hz) and 0.005 deg/s/sqrt(Hz) over the
#: bandwidth of its default filter, about 260 Hz)
IMU_ACCEL_SD_MG = 8.0
IMU_GYRO_SD_DPS = 0.1


class MujocoRobot(Robot[MujocoConfig]):
    """The report's platform simulated in 3D with MuJoCo, with per-trial noise.

    See :mod:`gaitlab.plugins.robots.mujoco` for the model and its limits.
    """

    name = "mujoco"
    joints = JOINTS
    simulator = True       # trials cost no robot time: the report may play more of them
    deterministic = True   # noise comes from (seed, trial index) alone
    incidental_settings = ("realtime",)   # pacing only: the physics is the same
    gif_frames = 60        # frames of a walk picture at most (4 s at 15 frames a second)

    def __init__(self, config: MujocoConfig | None = None, seed: int = 0):
        super().__init__(config, seed)
        check_config(self.config, "robot")
        check_combination(self.config)
        c = self.config
        self.ground = grounds.spec(c)
        self.frame_steps = max(1, round(c.servo_frame_s * c.physics_hz))
        self._platform: Platform | None = None
        self.placement: Placement | None = None

    @property
    def noisy(self) -> bool:
        return bool(self.config.noise)

    @property
    def platform(self) -> Platform:
        """The compiled model (compiled on first use: it needs MuJoCo)."""
        if self._platform is None:
            self._platform = _compile(self.config, self.ground, self._lawn())
        return self._platform

    def _lawn(self) -> grounds.Lawn | None:
        if self.ground.roughness_m <= 0.0:
            return None
        return grounds.lawn(self.ground.roughness_m, np.random.default_rng(np.random.SeedSequence([self.seed, GROUND_TAG])))

    # ------------------------------------------------------------------ lifecycle

    def connect(self) -> None:
        """Compiles the model; the first trial or rest puts the robot down at the start line."""
        self.platform
        super().connect()

    def close(self) -> None:
        self.placement = None
        super().close()

    def rest(self, seconds: float) -> None:
        """Rest between trials, which a simulator need not simulate: every trial puts the robot
        down afresh at the start line (settled, with that trial's seeded noise), so nothing a rest
        would simulate is ever seen. It returns at once, as the replay robot's does."""

    def _run_trial(self, table: JointTable, protocol: Protocol, trial_index: int) -> Telemetry:
        self._check_joints(table)
        started = time.monotonic()
        commands = self._commands(table, protocol.cycles)
        played, noise = self._simulate(commands, table.joints, protocol.step_period_s, trial_index)
        telemetry = self._telemetry(played, table.joints, commands, protocol.step_period_s, noise, trial_index)
        telemetry.info.update(self._info(noise, trial_index, telemetry, played, protocol.step_period_s))
        if self.watched or self.config.realtime:  # one rollout computed it all: hand it out on its clock
            hand_out_paced(self, telemetry.encoder_t, telemetry.encoder_counts, started, self.config.realtime)
        return telemetry

    def _simulate(self, commands: np.ndarray, joints: tuple[str, ...], step_s: float,
                  trial_index: int) -> tuple[Played, noises.TrialNoise]:
        """Put the robot down with the trial's noise and play every command."""
        noise = self._noise(trial_index)
        self.placement = self._place(noise)
        played = _play(self.placement, self.platform.ctrl_of(commands, joints), step_s, self.config.physics_hz,
                       (noise.frame_phase_steps, self.frame_steps), self.config.topple_deg)
        return played, noise

    def animate(self, telemetry: Telemetry, path: Path, title: str) -> str:
        """The trial drawn by MuJoCo's renderer: played again from its commands and trial index
        (the same trial: the robot is deterministic), up to ``gif_frames`` frames spread over it."""
        from gaitlab.plugins.robots.mujoco import render

        info = telemetry.info
        if info.get("robot") != self.name or "trial_index" not in info or len(telemetry.command_t) == 0:
            raise RobotError("the trial was not measured by robot=mujoco, so MuJoCo cannot play it again")
        played, noise = self._simulate(np.asarray(telemetry.command_deg, dtype=float), tuple(telemetry.joints),
                                       float(info["step_period_s"]), int(info["trial_index"]))
        again = self._telemetry(played, tuple(telemetry.joints), telemetry.command_deg, float(info["step_period_s"]),
                                noise, int(info["trial_index"]))
        if again.final_counts != telemetry.final_counts:
            raise RobotError(f"playing the trial again gave encoder counts {again.final_counts}, not the recorded "
                             f"{telemetry.final_counts} (another robot config or seed?)")
        model = self.platform.model
        images = render.frames(model, played.rows[:, 1:1 + model.nq], min(self.gif_frames, len(played.rows)))
        times = np.linspace(0.0, again.encoder_t[-1], len(images))
        render.save_gif(images, times, path, title)
        return f"drawn by MuJoCo's renderer ({render.backend()})"

    # ------------------------------------------------------------------ trial set-up

    def _driven_joints(self) -> tuple[str, ...]:
        return tuple(j for j in JOINTS if fitted(self.config, j.split(".")[0]))

    def _check_joints(self, table: JointTable) -> None:
        """RobotError unless the table's joints are the platform's and cover every fitted leg."""
        extra = [j for j in table.joints if j not in JOINTS]
        missing = [j for j in self._driven_joints() if j not in table.joints]
        if extra or missing or len(set(table.joints)) != len(table.joints):
            raise RobotError(f"joint table has joints {', '.join(table.joints)}; the mujoco platform expects "
                             f"{', '.join(JOINTS)} (use a gait for the platform)")

    def _commands(self, table: JointTable, cycles: int) -> np.ndarray:
        """Every step's servo angles for the whole trial: clipped to the servo range, locks applied."""
        angles = np.clip(np.asarray(table.angles, dtype=float), 0.0, 180.0)
        for i, joint in enumerate(table.joints):
            if int(joint[-1]) in self.config.locked_joints:
                angles[:, i] = self.config.locked_angle_deg
        return np.tile(angles, (cycles, 1))

    def _noise(self, trial_index: int) -> noises.TrialNoise:
        if not self.config.noise:
            return noises.nominal(len(JOINTS))
        c = self.config
        rough = self.ground.roughness_m > 0.0
        spread = noises.NoiseSpread(c.noise_friction, c.noise_servo, c.noise_encoder,
                                    c.placement_span_m if rough else 0.0, c.noise_cable_n)
        return noises.draw(self.seed, trial_index, spread, len(JOINTS), self.frame_steps)

    def _place(self, noise: noises.TrialNoise) -> Placement:
        """A fresh world with the robot at the start line, legs at rest, settled."""
        placement = self.platform.place(noise)
        placement.step(round(self.config.settle_s * self.config.physics_hz))
        return placement

    # ------------------------------------------------------------------ record

    def _telemetry(self, played: Played, joints: tuple[str, ...], commands: np.ndarray, step_s: float,
                   noise: noises.TrialNoise, trial_index: int) -> Telemetry:
        from gaitlab.plugins.robots.mujoco import signals

        p = self.platform
        samples = signals.Samples(played.rows, p.model.nq, p.model.nv)
        samples.t = samples.t - samples.t[0]
        found = signals.poses(samples, p.ground_rotation)
        imu_rng = np.random.default_rng(np.random.SeedSequence([self.seed, trial_index, IMU_TAG])) \
            if self.config.noise and self.config.noise_imu else None
        found["imu"] = signals.imu(samples, imu_rng, IMU_ACCEL_SD_MG, IMU_GYRO_SD_DPS)
        found["joint_deg"] = signals.joint_angles(samples, p.layout, self.config.mirror_right)
        counts = signals.counts(samples, p.layout, noise.encoder_scale, noise.encoder_phase)
        telemetry = Telemetry(encoder_t=samples.t, encoder_counts=counts, command_t=np.arange(played.commands) * step_s,
                              command_deg=commands[:played.commands], joints=joints, signals=found)
        if played.toppled_at is not None:
            telemetry.outcome = "toppled"
            telemetry.reason = (f"the chassis tipped {played.tilt_deg:.0f} deg from upright at "
                                f"t={played.toppled_at - played.rows[0, 0]:.2f} s (robot.topple_deg="
                                f"{self.config.topple_deg:g}); the trial ended there")
        return telemetry

    def signals(self) -> tuple[str, ...]:
        """The chassis' and each wheel's pose, the heading, the IMU and the measured servo angles."""
        return ("pose", "yaw", "pose.left", "pose.right", "imu", "joint_deg")

    def _info(self, noise: noises.TrialNoise, trial_index: int, telemetry: Telemetry, played: Played,
              step_s: float) -> dict[str, Any]:
        pose = telemetry.signals["pose"].values
        info: dict[str, Any] = {"robot": "mujoco", "seed": self.seed, "trial_index": trial_index, "step_period_s": step_s,
                                "noise": self._noise_info(noise) if self.config.noise else None,
                                "distance_m": float(pose[-1, 0] - pose[0, 0]),
                                "max_tilt_deg": played.max_tilt_deg}
        if played.toppled_at is not None:
            info["toppled_at_s"] = float(played.toppled_at - played.rows[0, 0])
        return info

    def _noise_info(self, noise: noises.TrialNoise) -> dict[str, Any]:
        imu = {"imu_accel_sd_mg": IMU_ACCEL_SD_MG, "imu_gyro_sd_dps": IMU_GYRO_SD_DPS} if self.config.noise_imu else {}
        return {**noise.info(), **imu}

    # ------------------------------------------------------------------ facts

    def motion(self) -> Motion | None:
        """The legs that can push (a leg without its tibia cannot) and the wheels, for the exploit detector."""
        from gaitlab.plugins.robots.mujoco.model import PLATFORM
        from gaitlab.plugins.robots.pymunk.leg import LEG_SERVOS

        g = PLATFORM
        legs = [side for side in ("left", "right") if fitted(self.config, side) and side not in self.config.missing_tibia]
        return Motion(metres_per_pulse=2 * math.pi * g.wheel_radius / g.encoder_ppr,
                      legs=tuple((f"{side}.1", f"{side}.2", f"{side}.3") for side in legs),
                      coxa_m=g.coxa, femur_m=g.femur, tibia_m=g.tibia, ground_z_m=-g.tibia,
                      coxa_speed_deg_s=60.0 / LEG_SERVOS[0].s_per_60deg,
                      mirrored=tuple(self.config.mirror_right and side == "right" for side in legs))

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        """Each driven joint's safe range (robot.joint_min_deg/joint_max_deg per leg joint): the run
        clips or refuses tables beyond it, as on the real platform."""
        per_joint = limits(self.config)
        return {j: per_joint[int(j[-1]) - 1] for j in self._driven_joints()}

    def describe(self) -> dict[str, Any]:
        """Model facts for the record: engine, geometry, servos, ground and solver settings."""
        import dataclasses

        from gaitlab.plugins.robots.mujoco.engine import load
        from gaitlab.plugins.robots.mujoco.model import BODY, PLATFORM, servo_terms
        from gaitlab.plugins.robots.pymunk.leg import LEG_SERVOS

        c, p = self.config, self.platform
        return {"backend": f"mujoco {load().__version__}", "model": "platform", "joints": list(JOINTS),
                "driven_joints": list(self._driven_joints()),
                "geometry": {**PLATFORM.describe(), **dataclasses.asdict(BODY)},
                "servos": {f"joint {n}": {**spec.describe(), **dataclasses.asdict(servo_terms(spec, c.servo_gain))}
                           for n, spec in enumerate(LEG_SERVOS, start=1)},
                "ground": {"preset": c.ground, **self.ground.describe(), "slope_deg": p.slope_deg},
                "rest_pose_deg": list(rest_pose(c)), "config": config_dict(c),
                "degrees_of_freedom": int(p.model.nv), "timestep_s": float(p.model.opt.timestep)}


def _compile(config: MujocoConfig, ground: GroundSpec, lawn: grounds.Lawn | None) -> Platform:
    try:
        from gaitlab.plugins.robots.mujoco.world import Platform
    except ImportError as exc:
        raise RobotError(f"robot=mujoco needs the mujoco package ({exc}); install it with "
                         f"pip install mujoco") from None
    return Platform(config, ground, lawn)


# ----------------------------------------------------------------------------- the trial loop


class Played:
    """What a trial loop sampled: one row per sample (time, qpos, qvel, sensors), the commands
    played, and when the chassis toppled (None: it did not), how far it tipped then and at most."""

    def __init__(self, rows: np.ndarray, commands: int, toppled_at: float | None, tilt_deg: float,
                 max_tilt_deg: float):
        self.rows, self.commands, self.toppled_at = rows, commands, toppled_at
        self.tilt_deg, self.max_tilt_deg = tilt_deg, max_tilt_deg


def _play(placement: Placement, ctrl: np.ndarray, step_period_s: float, hz: int, frames: tuple[int, int],
          topple_deg: float) -> Played:
    """Play ``ctrl`` (one row a command) and sample the state as each command starts and at the end.

    A servo takes the latest command at its next PWM frame (every ``frame_steps`` physics steps,
    offset by ``phase``), as a real servo does, so a command waits up to one frame. The whole
    trial runs inside MuJoCo (one rollout, no Python per step); the chassis' tilt is then checked
    at every sample, and a trial that tipped past ``topple_deg`` ends at that sample.
    """
    from gaitlab.plugins.robots.mujoco.world import tilt_deg

    starts = np.ceil(np.arange(len(ctrl)) * step_period_s * hz - 1e-9).astype(int)
    total = int(math.ceil(len(ctrl) * step_period_s * hz - 1e-9))
    at = np.append(np.unique(starts), total)
    rows = placement.play(servo_schedule(ctrl, starts, total, *frames, placement.data.ctrl.copy()), at)
    cos = placement.tilt_cos(rows)
    lowest = np.minimum.accumulate(cos)
    over = np.flatnonzero(cos < math.cos(math.radians(topple_deg)))
    if len(over) == 0:
        return Played(rows, len(ctrl), None, 0.0, tilt_deg(float(lowest[-1])))
    end = int(over[0])
    played = int(np.searchsorted(starts, at[end], side="left"))
    return Played(rows[:end + 1], played, float(rows[end, 0]), tilt_deg(float(cos[end])), tilt_deg(float(lowest[end])))


def servo_schedule(ctrl: np.ndarray, starts: np.ndarray, total: int, phase: int, frame_steps: int,
                   before: np.ndarray) -> np.ndarray:
    """The target each servo holds at each physics step (total, nu): at every PWM frame it takes the
    command that started last, and holds it to the next frame; ``before`` until the first frame."""
    frame_at = np.arange(phase, total, frame_steps)
    taken = np.full(total, -1)
    taken[frame_at] = np.searchsorted(starts, frame_at, side="right") - 1
    since = np.maximum.accumulate(np.where(taken >= 0, np.arange(total), -1))
    held = np.where(since >= 0, taken[np.maximum(since, 0)], -1)
    return np.where(held[:, None] >= 0, ctrl[np.maximum(held, 0)], before[None, :])
