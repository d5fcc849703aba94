"""The built-in simulator robot ``robot=pymunk``: real pymunk, no mocks."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import check_rest_simulates_nothing
from gaitlab.contracts import JointTable, Protocol
from gaitlab.errors import ConfigError, RobotError
from gaitlab.plugins.robots.pymunk import PymunkRobot, gaitlab_robots
from gaitlab.plugins.robots.pymunk.reference import walk_table

JOINTS = ("left.1", "left.2", "left.3", "right.1", "right.2", "right.3")
PROTOCOL = Protocol()  # 200 steps x 0.025 s x 3 cycles = 15 s


def sine_table(periods: int = 4, lift_lead_deg: float = 45.0, sweep: float = 30.0, lift: float = 25.0) -> JointTable:
    """Joint 1 swings, joint 2 lifts a quarter-ish cycle ahead; the right leg half a cycle later."""
    t = np.arange(200) / 200 * 2 * np.pi * periods
    columns = []
    for offset in (0.0, np.pi):
        columns += [90 + sweep * np.sin(t + offset), 90 + lift * np.sin(t + offset + np.radians(lift_lead_deg)),
                    np.full_like(t, 90.0)]
    return JointTable(np.stack(columns, axis=1), JOINTS)


STILL = JointTable(np.full((200, 6), 90.0), JOINTS)
WHEEL_M = 2 * np.pi * 0.053 / 400  # travel per encoder pulse of a 106 mm wheel


def fitness(counts) -> float:
    c1, c2 = counts
    return (c1 + c2) - 0.05 * abs(c1 - c2)


def travel_m(tel) -> tuple[float, float]:
    """How far each side's chassis moved (ground truth), for comparing with its encoder."""
    return tuple(float(v[-1, 0] - v[0, 0]) for v in (tel.signals["pose.left"].values, tel.signals["pose.right"].values))


def robot(seed: int = 7, **settings) -> PymunkRobot:
    r = PymunkRobot(PymunkRobot.Config(**settings), seed=seed)
    r.connect()
    return r


def counts(r: PymunkRobot, table: JointTable, trial: int = 0) -> np.ndarray:
    return np.array(r.run_trial(table, PROTOCOL, trial).final_counts)


def test_registers_through_the_hook():
    assert gaitlab_robots() == [PymunkRobot] and PymunkRobot.name == "pymunk"


def test_noise_off_is_bit_identical_for_the_same_seed_and_table():
    a = robot(noise=False).run_trial(sine_table(), PROTOCOL, 0)
    b = robot(noise=False).run_trial(sine_table(), PROTOCOL, 5)  # trial index must not matter
    assert np.array_equal(a.encoder_counts, b.encoder_counts)
    assert np.array_equal(a.signals["pose"].values, b.signals["pose"].values)
    assert np.array_equal(a.signals["joint_deg"].values, b.signals["joint_deg"].values)


def test_noise_depends_only_on_seed_and_trial_index():
    first = robot(seed=3)
    a = first.run_trial(sine_table(), PROTOCOL, 4)
    first.run_trial(STILL, PROTOCOL, 9)  # history must not leak into later trials
    again = first.run_trial(sine_table(), PROTOCOL, 4)
    fresh = robot(seed=3).run_trial(sine_table(), PROTOCOL, 4)
    other = robot(seed=3).run_trial(sine_table(), PROTOCOL, 5)
    assert np.array_equal(a.encoder_counts, again.encoder_counts)
    assert np.array_equal(a.encoder_counts, fresh.encoder_counts)
    assert a.info["noise"] == fresh.info["noise"] != other.info["noise"]
    assert not np.array_equal(a.encoder_counts, other.encoder_counts)


def test_telemetry_shapes_times_and_signals():
    tel = robot().run_trial(sine_table(), PROTOCOL, 0)
    n = PROTOCOL.steps * PROTOCOL.cycles
    assert tel.encoder_counts.shape == (n + 1, 2) and tel.encoder_counts.dtype.kind == "i"
    assert tel.encoder_t[0] == 0.0 and tel.encoder_t[-1] == pytest.approx(PROTOCOL.gait_s)
    assert tuple(tel.encoder_counts[0]) == (0, 0)
    assert tel.command_deg.shape == (n, 6) and tel.joints == JOINTS
    assert tel.signals["pose"].columns == ("x_m", "y_m", "pitch_deg")
    assert {"pose.left", "pose.right", "yaw", "joint_deg"} <= set(tel.signals)
    assert {"friction_scale", "servo_speed_scale", "encoder_scale"} <= set(tel.info["noise"])


def test_servo_angles_are_clipped_and_locked_joints_hold():
    wild = JointTable(np.full((200, 6), 250.0), JOINTS)
    tel = robot(locked_joints=[1, 2], locked_angle_deg=80.0).run_trial(wild, PROTOCOL, 0)
    assert tel.command_deg[:, [0, 1, 3, 4]].max() == 80.0 and tel.command_deg[:, 2].max() == 180.0
    measured = tel.signals["joint_deg"].values[-1]
    assert abs(measured[1] - 80.0) < 10.0  # the locked femur stays near its angle under load


def test_still_table_does_not_move():
    tel = robot().run_trial(STILL, PROTOCOL, 0)
    assert np.abs(tel.final_counts).max() < 20
    assert abs(tel.info["distance_m"]) < 0.02


def test_walking_gait_walks_forward_and_its_reverse_walks_back():
    for trial in (0, 1):
        tel = robot().run_trial(walk_table(), PROTOCOL, trial)
        assert 0.5 < tel.info["distance_m"] < 2.0
        assert fitness(tel.final_counts) > 1000 and min(tel.final_counts) > 400
    back = robot().run_trial(walk_table(direction=-1.0), PROTOCOL, 0)
    assert back.info["distance_m"] < -0.3 and fitness(back.final_counts) < -500
    # the gentle +-30 degree stride walks too, if less far
    gentle = robot(noise=False).run_trial(walk_table(sweep=30.0, tibia=90.0), PROTOCOL, 0)
    assert gentle.info["distance_m"] > 0.25 and fitness(gentle.final_counts) > 600


def test_normal_gait_encoders_count_travel_not_wheel_spin():
    for settings in ({}, {"ground": "flat", "noise": False}):
        tel = robot(**settings).run_trial(walk_table(), PROTOCOL, 0)
        for count, moved in zip(tel.final_counts, travel_m(tel)):
            assert count * WHEEL_M == pytest.approx(moved, rel=0.15)


def test_a_lifted_wheel_spins_and_its_encoder_counts_more_than_the_travel():
    """Report 9.1.6: walk, then press both feet down far back: the wheels leave the ground
    still turning, spin on, and the encoders count rotation, not travel."""
    angles = walk_table(sweep=75.0, tibia=120.0).angles.copy()
    for col in (0, 3):
        angles[100:, col:col + 3] = (5.0, 68.0, 125.0)
    tel = robot(noise=False).run_trial(JointTable(angles, JOINTS), PROTOCOL, 0)
    overcount = max(c * WHEEL_M - m for c, m in zip(tel.final_counts, travel_m(tel)))
    assert overcount > 0.5


def test_grass_is_harder_than_flat():
    flat = [fitness(counts(robot(), walk_table(), i)) for i in range(2)]
    grass = [fitness(counts(robot(ground="grass"), walk_table(), i)) for i in range(2)]
    assert np.mean(grass) < 0.7 * np.mean(flat)


def test_one_leg_curves():
    both = [counts(robot(), walk_table(), i) for i in range(2)]
    left = [counts(robot(legs="left"), walk_table(), i) for i in range(2)]
    gap_both, gap_left = (np.mean([abs(c[0] - c[1]) for c in cs]) for cs in (both, left))
    assert gap_left > 250 and gap_left > 3 * gap_both
    assert all(c[0] > 1.5 * abs(c[1]) for c in left)  # the side with the leg travels further


def test_noise_spreads_a_good_gaits_fitness_by_a_few_percent():
    r = robot(seed=5)
    f = np.array([fitness(counts(r, walk_table(), i)) for i in range(8)])
    cv = f.std(ddof=1) / f.mean()
    assert 0.02 < cv < 0.25


def test_caster_off_and_grass_change_the_outcome():
    base = robot(noise=False).run_trial(walk_table(), PROTOCOL, 0)
    no_caster = robot(noise=False, caster=False).run_trial(walk_table(), PROTOCOL, 0)
    grass = robot(noise=False, ground="grass").run_trial(walk_table(), PROTOCOL, 0)
    assert not np.array_equal(base.encoder_counts, no_caster.encoder_counts)
    assert not np.array_equal(base.encoder_counts, grass.encoder_counts)
    # without the caster the front drops onto the plate whenever a foot is up: nose down
    assert no_caster.signals["pose"].values[:, 2].min() < base.signals["pose"].values[:, 2].min() - 5.0


def test_joint_mismatch_raises_robot_error():
    r = robot()
    with pytest.raises(RobotError, match="expects left.1"):
        r.run_trial(JointTable(np.full((5, 2), 90.0), ("leg.1", "leg.2")), PROTOCOL, 0)
    with pytest.raises(RobotError, match="connect"):
        PymunkRobot().run_trial(STILL, PROTOCOL, 0)


def test_bad_combinations_raise_config_error():
    with pytest.raises(ConfigError, match="locked_joints"):
        PymunkRobot(PymunkRobot.Config(model="crawler", locked_joints=[3]))
    with pytest.raises(ConfigError, match="ground"):
        PymunkRobot(PymunkRobot.Config(ground="sand"))


def test_crawler_runs_a_five_pair_table_and_reports_pose():
    r = robot(model="crawler")
    table = JointTable(np.array([[150, 90], [120, 60], [90, 90], [120, 120], [150, 120]], float), ("leg.1", "leg.2"))
    tel = r.run_trial(table, Protocol(steps=5, step_period_s=0.3, cycles=5), 0)
    pose = tel.signals["pose"].values
    assert pose.shape == (26, 3) and tel.signals["joint_deg"].columns == ("leg.1", "leg.2")
    assert tel.info["distance_m"] == pytest.approx(pose[-1, 0] - pose[0, 0])
    assert np.ptp(tel.signals["joint_deg"].values[:, 0]) > 30  # the hip really moved
    wheel_m = 2 * np.pi * 0.053 / 400  # the virtual odometer counts pulses of the platform's wheel
    assert tel.encoder_counts[-1, 0] * wheel_m == pytest.approx(tel.info["distance_m"], rel=0.1, abs=0.01)


def test_rest_and_describe():
    r = robot()
    r.rest(0.5)  # before any trial too
    r.run_trial(STILL, PROTOCOL, 0)
    r.rest(3.0)
    facts = r.describe()
    assert facts["model"] == "platform" and facts["servos"]["joint 2"]["model"] == "HS-645MG"
    assert facts["geometry"]["encoder_ppr"] == 400
    r.close()
    assert not r.connected


def test_a_rest_simulates_nothing_and_the_next_trial_is_the_same_without_it():
    check_rest_simulates_nothing(robot(noise=True), robot(noise=True), "world", STILL, PROTOCOL)
