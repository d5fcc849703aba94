"""The 3D simulator robot ``robot=mujoco``: real MuJoCo, no mocks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from PIL import Image

from helpers import check_rest_simulates_nothing
from gaitlab.contracts import Gait, JointTable, Parameter, Protocol
from gaitlab.errors import ConfigError, RobotError
from gaitlab.events import Kind, Outcome
from gaitlab.exploits import check_trial
from gaitlab.plugins.fitness.multiterm import MultiTerm
from gaitlab.plugins.robots.mujoco import MujocoRobot, gaitlab_robots
from gaitlab.plugins.robots.mujoco.engine import headless_backend
from gaitlab.plugins.robots.pymunk import PymunkRobot
from gaitlab.plugins.robots.pymunk.reference import walk_table
from gaitlab.registry import Registry
from gaitlab.settings import ExploitConfig

JOINTS = ("left.1", "left.2", "left.3", "right.1", "right.2", "right.3")
PROTOCOL = Protocol()  # 200 steps x 0.025 s x 3 cycles = 15 s
STILL = JointTable(np.full((200, 6), 90.0), JOINTS)
WHEEL_M = 2 * np.pi * 0.053 / 400  # travel per encoder pulse of a 106 mm wheel
WIDE = {"joint_min_deg": [0.0, 0.0, 0.0]}  # the servos' whole travel, past the platform's safe range


def robot(seed: int = 7, **settings) -> MujocoRobot:
    r = MujocoRobot(MujocoRobot.Config(**settings), seed=seed)
    r.connect()
    return r


def fitness(counts) -> float:
    c1, c2 = counts
    return (c1 + c2) - 0.05 * abs(c1 - c2)


def spin_m(tel) -> float:
    """The most a wheel's encoder overcounted the ground it rolled over in any 1 s window (m)."""
    t, counts = tel.encoder_t, tel.encoder_counts * WHEEL_M
    path = np.stack([tel.signals[f"pose.{side}"].values[:, 4] for side in ("left", "right")], axis=1)
    a = np.searchsorted(t, np.arange(0, t[-1] - 1.0, 0.05))
    b = np.searchsorted(t, t[a] + 1.0)
    return float((np.abs(counts[b] - counts[a]) - np.abs(path[b] - path[a])).max())


def press_back_table() -> JointTable:
    """Report 9.1.6 within the safe range: walk, then press both feet down far back and hold."""
    angles = walk_table(sweep=75.0).angles.copy()
    for col in (0, 3):
        angles[100:, col:col + 3] = (49.0, 59.0, 121.0)
    return JointTable(angles, JOINTS)


def kick_table() -> JointTable:
    """The left leg kicks from straight up to straight down while the right presses hard: it rolls over."""
    up = (np.arange(200) % 50) < 25
    left = np.where(up[:, None], [[30.0, 0.0, 90.0]], [[30.0, 180.0, 90.0]])
    return JointTable(np.hstack([left, np.tile([90.0, 0.0, 180.0], (200, 1))]), JOINTS)


def test_registers_through_the_hook_and_the_entry_point():
    assert gaitlab_robots() == [MujocoRobot] and MujocoRobot.name == "mujoco"
    info = Registry.load().get("robot", "mujoco")
    assert info.cls is MujocoRobot and MujocoRobot.simulator and MujocoRobot.deterministic


def test_noise_off_is_bit_identical_for_the_same_seed_and_table():
    a = robot(noise=False).run_trial(walk_table(), PROTOCOL, 0)
    b = robot(noise=False).run_trial(walk_table(), PROTOCOL, 5)  # trial index must not matter
    assert a.info["noise"] is None
    assert np.array_equal(a.encoder_counts, b.encoder_counts)
    for name in ("pose", "imu", "joint_deg", "pose.left"):
        assert np.array_equal(a.signals[name].values, b.signals[name].values), name


def test_noise_depends_only_on_seed_and_trial_index():
    first = robot(seed=3)
    a = first.run_trial(walk_table(), PROTOCOL, 4)
    first.run_trial(STILL, PROTOCOL, 9)  # history must not leak into later trials
    again = first.run_trial(walk_table(), PROTOCOL, 4)
    fresh = robot(seed=3).run_trial(walk_table(), PROTOCOL, 4)
    other = robot(seed=3).run_trial(walk_table(), PROTOCOL, 5)
    for twin in (again, fresh):
        assert np.array_equal(a.encoder_counts, twin.encoder_counts)
        assert np.array_equal(a.signals["imu"].values, twin.signals["imu"].values)
    assert a.info["noise"] == fresh.info["noise"] != other.info["noise"]
    assert {"friction_scale", "servo_speed_scale", "servo_torque_scale", "encoder_scale", "cable_n",
            "imu_accel_sd_mg"} <= set(a.info["noise"])
    assert not np.array_equal(a.encoder_counts, other.encoder_counts)


def test_the_noise_is_the_pymunk_robots_for_the_same_seed_and_trial():
    """Both simulators draw the same friction, servo and encoder scales for a trial."""
    mine = robot(seed=5).run_trial(STILL, PROTOCOL, 2).info["noise"]
    theirs = PymunkRobot(seed=5)
    theirs.connect()
    assert {k: v for k, v in mine.items() if not k.startswith("imu")} == theirs.run_trial(STILL, PROTOCOL, 2).info["noise"]


def test_telemetry_shapes_times_and_signals():
    tel = robot().run_trial(walk_table(), PROTOCOL, 0)
    n = PROTOCOL.steps * PROTOCOL.cycles
    assert tel.encoder_counts.shape == (n + 1, 2) and tel.encoder_counts.dtype.kind == "i"
    assert tel.encoder_t[0] == 0.0 and tel.encoder_t[-1] == pytest.approx(PROTOCOL.gait_s)
    assert tuple(tel.encoder_counts[0]) == (0, 0) and tel.outcome == "ok"
    assert tel.command_deg.shape == (n, 6) and tel.joints == JOINTS
    assert tel.signals["pose"].columns == ("x_m", "y_m", "pitch_deg", "roll_deg", "yaw_deg", "lateral_m")
    assert tel.signals["imu"].columns == ("ax_mg", "ay_mg", "az_mg", "gx_ddps", "gy_ddps", "gz_ddps")
    assert {"pose.left", "pose.right", "yaw", "joint_deg"} <= set(tel.signals)
    imu = tel.signals["imu"].values
    assert np.array_equal(imu, np.trunc(imu)) and 800 < np.median(imu[:, 2]) < 1100  # whole mg, gravity on z
    measured = tel.signals["joint_deg"].values[:, 0]
    assert np.ptp(measured) > 90  # the coxa really swung (+-60 degrees commanded)


def test_the_imu_reads_the_slope_and_multiterm_scores_it():
    """On a 10 degree slope the accelerometer sees gravity tilted: multiterm reads 10 degrees of
    pitch from the IMU, while the pose (in the ground's frame) stays level; left alone the robot
    rolls back down."""
    tel = robot(noise=False, ground="slope").run_trial(STILL, PROTOCOL, 0)
    imu = tel.signals["imu"].values
    pitch = np.degrees(np.arctan2(imu[:, 0], imu[:, 2]))
    assert np.median(pitch) == pytest.approx(10.0, abs=1.0)
    assert abs(np.median(tel.signals["pose"].values[:, 2])) < 2.0
    terms = MultiTerm().score(tel).terms
    assert terms["attitude_measured"] == 1.0 and terms["pitch_rms_deg"] == pytest.approx(10.0, abs=1.0)
    assert tel.info["distance_m"] < -0.05


def test_the_gyro_turns_with_the_chassis():
    tel = robot(noise=False, legs="left").run_trial(walk_table(), PROTOCOL, 0)
    yaw = tel.signals["yaw"].values[:, 0]
    rate = np.gradient(yaw, tel.signals["yaw"].t)
    gz = tel.signals["imu"].values[:, 5] / 10.0
    assert abs(yaw[-1]) > 10.0 and np.corrcoef(gz, rate)[0, 1] > 0.9


def test_walking_gait_walks_forward_and_its_reverse_walks_back():
    r = robot()
    for trial in (0, 1):
        tel = r.run_trial(walk_table(), PROTOCOL, trial)
        assert 0.5 < tel.info["distance_m"] < 1.5
        assert fitness(tel.final_counts) > 700 and min(tel.final_counts) > 300
    back = r.run_trial(walk_table(direction=-1.0), PROTOCOL, 0)
    assert back.info["distance_m"] < -0.5 and fitness(back.final_counts) < -700


def test_the_power_cable_pulls_the_robot_back():
    """With its legs up the robot stands on its wheels and caster: a pull stronger than their
    rolling resistance (about 0.6 N, mostly the small caster's) rolls it back."""
    legs_up = JointTable(np.tile([90.0, 150.0, 90.0], (200, 2)), JOINTS)
    tel = robot(noise_cable_n=3.0).run_trial(legs_up, PROTOCOL, 0)
    assert tel.info["noise"]["cable_n"] > 1.0 and tel.info["distance_m"] < -0.1
    assert robot(noise=False).run_trial(legs_up, PROTOCOL, 0).info["distance_m"] == pytest.approx(0.0, abs=0.01)


def test_still_table_does_not_move():
    tel = robot().run_trial(STILL, PROTOCOL, 0)
    assert np.abs(tel.final_counts).max() < 20 and abs(tel.info["distance_m"]) < 0.02
    assert tel.info["max_tilt_deg"] < 5.0


def test_encoders_count_the_wheels_rotation_and_a_lifted_wheel_misses_travel():
    """A foot pressing at the front corner unloads the wheel on its side (the rear wheels carry
    about a quarter of the weight): it leaves the ground and stops counting the travel, so a
    walking gait's encoders count less than the wheels' ground truth, never more."""
    tel = robot(noise=False).run_trial(walk_table(), PROTOCOL, 0)
    for side, count in zip(("left", "right"), tel.final_counts):
        path = tel.signals[f"pose.{side}"].values[-1, 4]
        assert 0.4 * path < count * WHEEL_M < 1.02 * path
    assert spin_m(tel) < 0.05


def test_a_lifted_wheel_spins_and_the_exploit_detector_flags_it():
    """Report 9.1.6 as physics: walk, then press both feet down far back: a wheel leaves the
    ground still turning, spins on its bearing, and counts more than it rolls; the detector
    sees a wheel turning while the legs hold still."""
    r = robot(noise=False, seed=11)
    tel = r.run_trial(press_back_table(), PROTOCOL, 0)
    overcount = max(c * WHEEL_M - tel.signals[f"pose.{side}"].values[-1, 4]
                    for side, c in zip(("left", "right"), tel.final_counts))
    assert overcount > 0.08 and spin_m(tel) > 0.08  # measured 0.13 m and 0.14 m
    finding = check_trial(tel, r.motion())
    assert finding is not None and finding.t_s >= 2.0, finding  # the walk's first 2 s are clean


# The detector's model is trained on both engines' trials, the 3D robot without its caster too
@pytest.mark.parametrize("settings", [{}, {"ground": "grass"}, {"legs": "left"}, {"caster": False}])
def test_walking_is_not_flagged(settings):
    r = robot(seed=11, **settings)
    for trial, table in enumerate([walk_table(), walk_table(sweep=30.0, tibia=90.0), walk_table(lift=40.0)]):
        tel = r.run_trial(table, PROTOCOL, trial)
        assert check_trial(tel, r.motion()) is None, (settings, trial)


FEET_UP = JointTable(np.tile([90.0, 150.0, 90.0], (200, 2)), JOINTS)  # the rest pose: both feet off the ground


def test_a_robot_rolling_down_a_slope_with_its_feet_up_is_flagged():
    """On passive wheels the robot rolls down a slope with nothing pushing it: the encoder counts
    metres of real travel, which the fitness would reward (a gait that turns round on the slope
    and rolls down it). Slower than the speed check's limit, and unlike any level-ground trial the
    model learnt from, the roll rule catches it."""
    r = robot(seed=11, noise=False, slope_deg=-3.0)
    tel = r.run_trial(FEET_UP, PROTOCOL, 0)
    assert tel.info["distance_m"] > 4.0  # measured 5.9 m down the slope
    finding = check_trial(tel, r.motion())
    assert finding is not None and finding.check == "wheel rolled on its own", finding
    assert "rolled on its own" in finding.reason() and finding.excess_m > 2.0
    assert check_trial(tel, r.motion(), ExploitConfig(roll_share=2.0)) is None  # the model alone scores it clean
    level = robot(seed=11, noise=False).run_trial(FEET_UP, PROTOCOL, 0)
    assert check_trial(level, r.motion()) is None  # on level ground the same table goes nowhere


def test_a_kicking_gait_topples_the_robot_and_the_trial_ends_there():
    tel = robot(seed=1, **WIDE).run_trial(kick_table(), PROTOCOL, 0)
    assert tel.outcome == "toppled" and "tipped" in tel.reason and "t=" in tel.reason
    assert 0.5 < tel.info["toppled_at_s"] < PROTOCOL.gait_s
    assert tel.encoder_t[-1] == pytest.approx(tel.info["toppled_at_s"])
    assert len(tel.command_t) < PROTOCOL.steps * PROTOCOL.cycles  # the rest was never played
    assert len(tel.command_deg) == len(tel.command_t)
    never = robot(seed=1, topple_deg=180.0, **WIDE).run_trial(kick_table(), PROTOCOL, 0)
    assert never.outcome == "ok" and never.info["max_tilt_deg"] > 60.0


def test_a_topple_is_the_runs_toppled_outcome_and_its_rule_penalises_it():
    from gaitlab.outcomes import decide
    from gaitlab.settings import RunConfig
    from gaitlab.trials import TrialExecutor

    class Kick(Gait):  # a gait whose every policy is the kicking table
        name, joints, parameters = "kick", JOINTS, (Parameter("unused", 0.0, 1.0, ""),)

        def table(self, physical, steps):
            return kick_table().angles

    settings = RunConfig(gait=None, optimiser=None, fitness=None, robot=None)
    names = {"gait": "gait 'kick'", "fitness": "fitness 'encoder'", "robot": "robot 'mujoco'"}
    encoder = Registry.load().get("fitness", "encoder").cls()
    executor = TrialExecutor(Kick(), encoder, robot(seed=1, **WIDE), PROTOCOL, settings, names)
    event = executor.attempt(Kind.TRIAL, 1, 1, np.full(1, 0.5)).event
    assert event.outcome is Outcome.TOPPLED and "tipped" in event.reason and event.measured
    decision = decide(event.outcome, event.fitness, 0, settings.outcomes)
    assert decision.action.value == "penalise" and decision.told == settings.outcomes.toppled.penalty


@pytest.mark.skipif(not headless_backend(), reason="no OpenGL library here (scripts/test installs Debian's EGL)")
def test_a_toppled_trials_picture_is_drawn_by_mujoco_up_to_the_topple(tmp_path):
    r = robot(seed=1, **WIDE)
    r.gif_frames = 6
    tel = r.run_trial(kick_table(), PROTOCOL, 3)
    assert tel.outcome == "toppled"
    how = r.animate(tel, tmp_path / "walk.gif", "kick")  # raises unless playing it again topples the same way
    assert how.startswith("drawn by MuJoCo's renderer")
    with Image.open(tmp_path / "walk.gif") as gif:
        assert gif.n_frames == 6 and gif.size == (480, 300)
    with pytest.raises(RobotError, match="not measured by robot=mujoco"):
        r.animate(dataclasses.replace(tel, info={"robot": "pymunk"}), tmp_path / "other.gif", "other")


def test_the_safe_joint_limits_are_the_platforms_and_random_gaits_inside_them_stay_up():
    r = robot()
    assert r.joint_limits() == PymunkRobot().joint_limits()
    assert robot(joint_min_deg=[10.0, 20.0, 30.0]).joint_limits()["right.3"] == (30.0, 180.0)
    gait = Registry.load().get("gait", "osc").cls()
    rng = np.random.default_rng(4)
    limits = r.joint_limits()
    for trial in range(4):
        table = gait.render(rng.random(gait.dimension), PROTOCOL.steps)
        angles = np.column_stack([np.clip(table.angles[:, k], *limits[j]) for k, j in enumerate(table.joints)])
        assert r.run_trial(JointTable(angles, table.joints), PROTOCOL, trial).outcome == "ok"


def test_grass_is_harder_than_flat_and_the_lawn_moves_with_the_placement():
    flat = [fitness(robot().run_trial(walk_table(), PROTOCOL, i).final_counts) for i in range(2)]
    lawn = robot(ground="grass")
    grass = [lawn.run_trial(walk_table(), PROTOCOL, i) for i in range(2)]
    assert np.mean([fitness(t.final_counts) for t in grass]) < 0.7 * np.mean(flat)
    offsets = [t.info["noise"]["ground_offset_m"] for t in grass]
    assert offsets[0] != offsets[1] and all(0.0 <= o <= 4.0 for o in offsets)
    assert robot(ground="grass").platform.model.nhfield == 1 and robot().platform.model.nhfield == 0


def test_the_lawn_has_the_presets_bumps_on_a_grid_as_coarse_as_their_correlation_length():
    """A tyre spans fewer cells of the lawn (MuJoCo tests each prism under it), while the heights
    keep the preset's spread and the pymunk profile's Gaussian correlation (kernel sd 30 mm)."""
    lawn = robot(ground="grass").platform.lawn
    correlation_m = np.sqrt(2) * 0.03  # the autocorrelation's sd of heights smoothed by a 30 mm kernel
    assert lawn.cell_m >= correlation_m
    h = lawn.heights - lawn.heights.mean()
    assert h.std() == pytest.approx(0.008, rel=1e-6)
    for lag in (1, 2):  # along the track, lag cells apart: a Gaussian of the correlation's sd
        measured = np.mean(h[:, lag:] * h[:, :-lag]) / h.var()
        assert measured == pytest.approx(np.exp(-0.5 * (lag * lawn.cell_m / correlation_m) ** 2), abs=0.05)


def test_one_leg_turns_the_robot_and_the_encoders_count_differently():
    both = [robot().run_trial(walk_table(), PROTOCOL, i) for i in range(2)]
    left = [robot(legs="left").run_trial(walk_table(), PROTOCOL, i) for i in range(2)]
    turn_both, turn_left = (np.mean([abs(t.signals["yaw"].values[-1, 0]) for t in ts]) for ts in (both, left))
    gap_both, gap_left = (np.mean([abs(t.final_counts[0] - t.final_counts[1]) for t in ts]) for ts in (both, left))
    assert turn_left > 15.0 and turn_left > 2 * turn_both
    assert gap_left > 150 and gap_left > 2 * gap_both


def stroke_table(centre_deg: float) -> JointTable:
    """The walking stride with joint 1 swinging +-30 degrees about ``centre_deg``: above 90 the
    foot strokes ahead of the hip, below 90 behind it."""
    angles = walk_table(sweep=30.0).angles.copy()
    angles[:, [0, 3]] += centre_deg - 90.0
    return JointTable(angles, JOINTS)


def one_leg_turn(cls, legs: str, table: JointTable, **settings) -> tuple[float, int]:
    """Heading at the end (deg, left > 0) and the left minus the right wheel's pulses, noise off."""
    r = cls(cls.Config(legs=legs, noise=False, **settings), seed=7)
    r.connect()
    tel = r.run_trial(table, PROTOCOL, 0)
    return float(tel.signals["yaw"].values[-1, 0]), int(tel.final_counts[0] - tel.final_counts[1])


@pytest.mark.parametrize("legs, away", [("left", -1.0), ("right", 1.0)])
def test_one_leg_curves_away_from_its_side_on_both_engines_while_it_strokes_ahead_of_the_hip(legs, away):
    """Report 9.2.3: the one-legged robot curved away from the leg's side. Both engines agree
    while the foot strokes ahead of the hip: the pushed side travels further, its wheel counts more."""
    for cls in (PymunkRobot, MujocoRobot):
        yaw, gap = one_leg_turn(cls, legs, stroke_table(120.0))
        assert yaw * away > 20.0 and gap * -away > 100, (cls.name, yaw, gap)


@pytest.mark.parametrize("legs, away", [("left", -1.0), ("right", 1.0)])
def test_a_planted_foot_stroking_behind_the_hip_turns_the_3d_robot_towards_its_leg(legs, away):
    """The coxa swings the foot on an arc about the hip: behind the hip a foot sweeping back moves
    inwards, so a foot that grips pushes the nose out and the robot turns towards the leg (the
    side view has no sideways motion: robot=pymunk still curves away). A slipping foot only pushes,
    and the 3D robot curves away again."""
    yaw, gap = one_leg_turn(MujocoRobot, legs, stroke_table(60.0))
    assert yaw * away < -40.0 and gap * away > 400
    assert one_leg_turn(PymunkRobot, legs, stroke_table(60.0))[0] * away > 20.0
    assert one_leg_turn(MujocoRobot, legs, walk_table(), friction=0.2)[0] * away > 20.0


def test_caster_off_drags_the_nose():
    """Without the caster the plate's front drops onto the ground whenever no foot holds it up."""
    base = robot(noise=False).run_trial(walk_table(), PROTOCOL, 0)
    no_caster = robot(noise=False, caster=False).run_trial(walk_table(), PROTOCOL, 0)
    height = {name: tel.signals["pose"].values[:, 1].min() for name, tel in (("base", base), ("off", no_caster))}
    assert height["off"] < height["base"] - 0.01  # measured 34 mm against 51 mm
    assert MultiTerm().score(no_caster).terms["drag_share"] > MultiTerm().score(base).terms["drag_share"]
    assert no_caster.info["distance_m"] < base.info["distance_m"]


def test_damage_changes_the_walk():
    base = robot(noise=False).run_trial(walk_table(), PROTOCOL, 0)
    weak = robot(noise=False, weak_joints=["left.2", "right.2"], weak_torque_share=0.2).run_trial(walk_table(), PROTOCOL, 0)
    broken = robot(noise=False, missing_tibia=["left"]).run_trial(walk_table(), PROTOCOL, 0)
    heavy = robot(noise=False, payload_kg=0.5).run_trial(walk_table(), PROTOCOL, 0)
    roll = {name: np.abs(tel.signals["pose"].values[:, 3]).max() for name, tel in (("base", base), ("weak", weak))}
    assert roll["weak"] < 0.7 * roll["base"]  # a weak femur cannot press hard enough to lift its side
    assert abs(broken.signals["yaw"].values[-1, 0]) > 10.0 and "left.3" not in broken.signals["joint_deg"].columns
    assert not np.array_equal(heavy.encoder_counts, base.encoder_counts)
    assert robot(missing_tibia=["left"]).motion().legs == (("right.1", "right.2", "right.3"),)


def test_a_slippery_floor_shortens_the_walk():
    grippy = robot(noise=False).run_trial(walk_table(), PROTOCOL, 0)
    slippery = robot(noise=False, friction=0.15).run_trial(walk_table(), PROTOCOL, 0)
    assert slippery.info["distance_m"] < 0.7 * grippy.info["distance_m"]
    assert fitness(slippery.final_counts) < 0.7 * fitness(grippy.final_counts)


def test_locked_and_seized_joints_hold_whatever_the_table_says():
    wild = JointTable(np.tile(walk_table().angles, (1, 1)), JOINTS)
    locked = robot(locked_joints=[1, 2], locked_angle_deg=80.0).run_trial(wild, PROTOCOL, 0)
    assert locked.command_deg[:, [0, 1, 3, 4]].max() == 80.0  # the host sends the locked angle
    assert np.abs(locked.signals["joint_deg"].values[:, 0] - 80.0).max() < 3.0
    seized = robot(seized_joints=["right.1"], seized_angle_deg=120.0).run_trial(wild, PROTOCOL, 0)
    angles = seized.signals["joint_deg"]
    assert np.ptp(seized.command_deg[:, 3]) > 100  # commanded to swing...
    assert np.abs(angles.values[:, angles.columns.index("right.1")] - 120.0).max() < 1.0  # ...it does not


def test_joint_mismatch_and_lifecycle_raise_robot_error():
    r = robot()
    with pytest.raises(RobotError, match="expects left.1"):
        r.run_trial(JointTable(np.full((5, 2), 90.0), ("leg.1", "leg.2")), PROTOCOL, 0)
    with pytest.raises(RobotError, match="connect"):
        MujocoRobot().run_trial(STILL, PROTOCOL, 0)


@pytest.mark.parametrize("settings,match", [
    ({"ground": "sand"}, "ground"),
    ({"weak_joints": ["left.4"]}, "weak_joints"),
    ({"legs": "left", "weak_joints": ["right.2"]}, "leaves that leg off"),
    ({"legs": "left", "missing_tibia": ["right"]}, "robot.missing_tibia names right, but robot.legs=left leaves"),
    ({"weak_joints": ["left.2"], "seized_joints": ["left.2"]}, "either weak or seized"),
    ({"joint_min_deg": [10.0, 20.0]}, "needs 3"),
    ({"topple_deg": 5.0}, "topple_deg"),
])
def test_bad_settings_raise_one_line_config_errors(settings, match):
    with pytest.raises(ConfigError, match=match) as caught:
        MujocoRobot(dataclasses.replace(MujocoRobot.Config(), **settings))
    assert "\n" not in str(caught.value)


def test_rest_and_describe():
    r = robot()
    r.rest(0.5)  # before any trial too
    r.run_trial(STILL, PROTOCOL, 0)
    r.rest(3.0)
    facts = r.describe()
    assert facts["backend"].startswith("mujoco ") and facts["servos"]["joint 2"]["model"] == "HS-645MG"
    assert facts["geometry"]["encoder_ppr"] == 400 and facts["degrees_of_freedom"] == 16
    r.close()
    assert not r.connected


def test_a_rest_simulates_nothing_and_the_next_trial_is_the_same_without_it():
    check_rest_simulates_nothing(robot(noise=True), robot(noise=True), "placement", STILL, PROTOCOL)
