"""The multi-term fitness: every term recorded; pitch, dragging and effort penalised."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.checks import check_fitness, sample_telemetry
from gaitlab.contracts import JointTable, Protocol, Signal
from gaitlab.plugins.fitness.encoder import Encoder
from gaitlab.plugins.fitness.multiterm import MultiTerm
from gaitlab.plugins.robots.pymunk import PymunkRobot

from test_exploits import JOINTS, walk_table


def test_it_conforms_and_all_weights_zero_is_the_encoder_fitness():
    check_fitness(MultiTerm(), sample_telemetry())
    zero = MultiTerm(MultiTerm.Config(pitch_weight=0, roll_weight=0, drag_weight=0))
    tel = sample_telemetry()
    assert zero.score(tel).value == Encoder().score(tel).value
    assert {"pitch_rms_deg", "roll_rms_deg", "drag_share", "effort_deg", "jerk_deg"} <= set(zero.score(tel).terms)


def test_imu_pitch_roll_and_nose_down_dragging_are_penalised():
    tel = sample_telemetry()
    n = 20
    level = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, 1000.0), np.zeros((n, 3))])
    nose_down = level.copy()
    nose_down[:, 0] = -1000.0 * np.tan(np.radians(10.0))  # 10 degrees nose down
    cols = ("ax_mg", "ay_mg", "az_mg", "gx_ddps", "gy_ddps", "gz_ddps")
    scores = []
    for values in (level, nose_down):
        tel.signals = {"imu": Signal(tel.encoder_t.copy(), values, cols, "mg")}
        scores.append(MultiTerm().score(tel))
    assert scores[0].terms["pitch_rms_deg"] == 0.0 and scores[0].terms["attitude_measured"] == 1.0
    assert scores[1].terms["pitch_rms_deg"] == pytest.approx(10.0) and scores[1].terms["drag_share"] == 1.0
    assert scores[0].value - scores[1].value == pytest.approx(5.0 * 10.0 + 500.0)


def test_without_the_caster_the_simulator_drags_and_scores_lower():
    """Report 9.2.1 in the simulator: the same gait without the caster drops its nose."""
    protocol = Protocol()
    table = JointTable(walk_table(), JOINTS)
    with_caster = PymunkRobot(PymunkRobot.Config(noise=False))
    without = PymunkRobot(PymunkRobot.Config(noise=False, caster=False))
    trials = []
    for robot in (with_caster, without):
        robot.connect()
        trials.append(robot.run_trial(table, protocol, 0))
    enc = [Encoder().score(t).value for t in trials]
    scores = [MultiTerm().score(t) for t in trials]
    strict = [MultiTerm(MultiTerm.Config(drag_weight=3000.0)).score(t).value for t in trials]
    assert scores[1].terms["drag_share"] > scores[0].terms["drag_share"] + 0.1
    assert enc[1] > enc[0]  # the encoder count rewards dragging (report 9.2.1) ...
    assert scores[1].value - scores[0].value < enc[1] - enc[0] - 30  # ... the IMU terms take some back ...
    assert strict[1] < strict[0]  # ... and a heavier drag weight ranks dragging below walking
    effort = MultiTerm(MultiTerm.Config(effort_weight=1.0)).score(with_caster.run_trial(table, protocol, 0))
    assert effort.terms["effort_deg"] > 0 and effort.value < scores[0].value
