"""The compiled platform and one placement of it: what a trial or a rest steps and samples.

The model is compiled once per robot; every trial starts from a fresh ``MjData`` with the
trial's noise written into the model's parameters from their nominal values, so no trial
inherits anything from another (noise off: a trial is bit-identical to any other run of it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.plugins.robots.mujoco import ground as grounds
from gaitlab.plugins.robots.mujoco.engine import load
from gaitlab.plugins.robots.mujoco.config import JOINTS, SIDES, MujocoConfig, rest_pose, slope
from gaitlab.plugins.robots.mujoco.model import (PLATFORM, Surface, ground_quat, mjcf, servo_terms)
from gaitlab.plugins.robots.pymunk.ground import GroundSpec
from gaitlab.plugins.robots.pymunk.leg import LEG_SERVOS
from gaitlab.plugins.robots.pymunk.noise import TrialNoise

mujoco = load()

#: clearance between the tyres and the ground when the robot is put down (m)
DROP_M = 0.001


def quat_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of unit quaternions (n, 4) in MuJoCo's (w, x, y, z) order."""
    w, x, y, z = (quat[..., k] for k in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


@dataclass(frozen=True)
class Layout:
    """Where each part lives in the compiled model: addresses in qpos/qvel, ids of actuators and geoms."""

    actuated: tuple[str, ...]            # leg joints with a servo, in actuator order
    leg_qpos: dict[str, int]             # every fitted leg joint's qpos address
    leg_dof: dict[str, int]
    wheel_qpos: tuple[int, int]          # left, right
    side_geoms: dict[str, tuple[int, ...]]   # the tyre and the foot of each side
    shared_geoms: tuple[int, ...]        # the plate and the caster, on both sides' friction
    lawn_geom: int                       # -1 without a lawn
    chassis_body: int

    @classmethod
    def of(cls, model: Any) -> Layout:
        def find(kind: Any, name: str) -> int:
            return int(mujoco.mj_name2id(model, kind, name))

        obj = mujoco.mjtObj
        actuated = tuple(model.actuator(i).name for i in range(model.nu))
        legs = [j for j in JOINTS if find(obj.mjOBJ_JOINT, j) >= 0]
        joint = {j: find(obj.mjOBJ_JOINT, j) for j in legs}
        geoms = {side: tuple(g for g in (find(obj.mjOBJ_GEOM, f"{side}_tyre"), find(obj.mjOBJ_GEOM, f"{side}_foot"),
                                         find(obj.mjOBJ_GEOM, f"{side}_knee")) if g >= 0) for side in SIDES}
        shared = tuple(g for g in (find(obj.mjOBJ_GEOM, "plate"), find(obj.mjOBJ_GEOM, "caster_tyre")) if g >= 0)
        left, right = (int(model.jnt_qposadr[find(obj.mjOBJ_JOINT, f"{side}_wheel")]) for side in SIDES)
        return cls(actuated, {j: int(model.jnt_qposadr[i]) for j, i in joint.items()},
                   {j: int(model.jnt_dofadr[i]) for j, i in joint.items()}, (left, right), geoms, shared,
                   find(obj.mjOBJ_GEOM, "lawn"), find(obj.mjOBJ_BODY, "chassis"))


class Platform:
    """The compiled model of one configuration, its lawn (if any) and its nominal parameters."""

    def __init__(self, config: MujocoConfig, ground: GroundSpec, lawn: grounds.Lawn | None):
        self.config, self.ground, self.lawn = config, ground, lawn
        self.slope_deg = slope(config)
        field = None if lawn is None else (*lawn.heights.shape, *lawn.half_sizes, lawn.top)
        self.xml = mjcf(config, ground, Surface(self.slope_deg, field))
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        if lawn is not None:
            self.model.hfield_data[:] = lawn.normalised()
        self.layout = Layout.of(self.model)
        self.nominal_friction = self.model.geom_friction.copy()
        self.ground_rotation = quat_matrix(np.array(ground_quat(self.slope_deg)))
        self.rest_ctrl = self.ctrl_of(np.array([[rest_pose(config)[int(j[-1]) - 1] for j in JOINTS]]), JOINTS)[0]

    # ------------------------------------------------------------------ commands

    def ctrl_of(self, angles: np.ndarray, joints: tuple[str, ...]) -> np.ndarray:
        """Servo angles (n, joints; the joints' frame, degrees) -> actuator targets (n, nu), radians
        from centre, mirrored for mirror-mounted right servos; a joint not in ``joints`` holds its
        rest angle."""
        c = self.config
        out = np.zeros((len(angles), len(self.layout.actuated)))
        for k, joint in enumerate(self.layout.actuated):
            deg = np.asarray(angles, dtype=float)[:, joints.index(joint)] if joint in joints \
                else np.full(len(angles), rest_pose(c)[int(joint[-1]) - 1])
            if c.mirror_right and joint.startswith("right"):
                deg = 180.0 - deg
            out[:, k] = np.radians(np.clip(deg, 0.0, 180.0) - 90.0)
        return out

    # ------------------------------------------------------------------ a trial's world

    def place(self, noise: TrialNoise) -> Placement:
        """A fresh ``MjData`` with this trial's noise, the robot at the start line, legs at rest."""
        self._apply(noise)
        data = mujoco.MjData(self.model)
        height = self._ground_height(noise)
        data.qpos[0:3] = self.ground_rotation @ np.array([0.0, 0.0, height + PLATFORM.wheel_radius + DROP_M])
        data.qpos[3:7] = ground_quat(self.slope_deg)
        start = dict(zip(self.layout.actuated, self.rest_ctrl))
        start.update({j: math.radians(self.config.seized_angle_deg - 90.0) for j in self.config.seized_joints})
        for joint, adr in self.layout.leg_qpos.items():
            data.qpos[adr] = start.get(joint, 0.0)
        data.ctrl[:] = self.rest_ctrl
        if noise.cable_n > 0.0:  # the bench supply's cable (report 5.3) pulls back along the track
            data.xfrc_applied[self.layout.chassis_body, 0:3] = -noise.cable_n * self.ground_rotation[:, 0]
        mujoco.mj_forward(self.model, data)
        return Placement(self.model, data)

    def _ground_height(self, noise: TrialNoise) -> float:
        if self.lawn is None:
            return 0.0
        placed_at = grounds.PLACED_FROM_M + noise.ground_offset_m
        self.model.geom_pos[self.layout.lawn_geom] = self.ground_rotation @ np.array([self.lawn.centre_x(placed_at),
                                                                                      0.0, 0.0])
        return self.lawn.highest_near(placed_at)

    def _apply(self, noise: TrialNoise) -> None:
        """Write the trial's friction and servo scales (and the damage) into the model."""
        m, lay, c = self.model, self.layout, self.config
        m.geom_friction[:] = self.nominal_friction
        for i, side in enumerate(SIDES):
            m.geom_friction[list(lay.side_geoms[side])] *= noise.friction_scale[i]
        m.geom_friction[list(lay.shared_geoms)] *= float(np.mean(noise.friction_scale))
        for k, joint in enumerate(lay.actuated):
            index, number = JOINTS.index(joint), int(joint[-1])
            weak = c.weak_torque_share if joint in c.weak_joints else 1.0
            terms = servo_terms(LEG_SERVOS[number - 1], c.servo_gain, noise.servo_speed_scale[index],
                                noise.servo_torque_scale[index] * weak)
            m.actuator_gainprm[k, 0], m.actuator_biasprm[k, 1] = terms.kp, -terms.kp
            m.actuator_forcerange[k] = (-terms.torque, terms.torque)
            m.dof_damping[lay.leg_dof[joint]] = terms.damping


class Placement:
    """One trial's state: steps the physics and samples it."""

    def __init__(self, model: Any, data: Any) -> None:
        from mujoco import rollout

        self.model, self.data = model, data
        self._rollout, self._spec = rollout.rollout, mujoco.mjtState.mjSTATE_FULLPHYSICS
        self._inputs = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED
        self.width = mujoco.mj_stateSize(model, self._spec)
        assert self.width == 1 + model.nq + model.nv, "the platform's physics state is time, qpos and qvel"

    def step(self, steps: int) -> None:
        if steps > 0:
            mujoco.mj_step(self.model, self.data, steps)

    def command(self, ctrl: np.ndarray) -> None:
        self.data.ctrl[:] = ctrl

    def state(self) -> np.ndarray:
        state = np.empty(self.width)
        mujoco.mj_getState(self.model, self.data, state, self._spec)
        return state

    def play(self, ctrl: np.ndarray, at: np.ndarray) -> np.ndarray:
        """Run ``len(ctrl)`` steps with the servo targets ``ctrl[k]`` at step k, inside MuJoCo; the
        rows (time, qpos, qvel, sensors) after ``at`` steps (0: before the first). The data is left
        at the final state."""
        first, warm, sensed = self.state(), self.data.qacc_warmstart.copy(), self.data.sensordata.copy()
        # the cable's pull is an applied force: handed to the rollout with the servo targets, every step
        pull = np.broadcast_to(self.data.xfrc_applied.ravel(), (len(ctrl), self.data.xfrc_applied.size))
        states, sensors = self._rollout(self.model, self.data, first[None], np.hstack([ctrl, pull])[None],
                                        control_spec=self._inputs, initial_warmstart=warm[None])
        states, sensors = states[0], sensors[0]
        rows = np.empty((len(at), self.width + self.model.nsensordata))
        after = np.maximum(at - 1, 0)
        rows[:, :self.width] = states[after]
        rows[:, self.width:] = sensors[after]
        if at[0] == 0:  # the first sample is the state before any step, as the placement left it
            rows[0] = np.concatenate([first, sensed])
        mujoco.mj_setState(self.model, self.data, states[-1], self._spec)
        self.data.ctrl[:] = ctrl[-1]
        return rows

    def tilt_cos(self, rows: np.ndarray) -> np.ndarray:
        """Cosine of the chassis' tilt from upright (the world's z: a slope tilts the ground, not gravity)."""
        x, y = rows[:, 5], rows[:, 6]  # the root quaternion (w, x, y, z) follows time and position
        cos_tilt: np.ndarray = 1 - 2 * (x * x + y * y)
        return cos_tilt


def tilt_deg(cos_tilt: float) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, cos_tilt))))
