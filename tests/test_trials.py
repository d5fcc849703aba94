"""The trial executor: render -> round -> limit -> robot -> score -> classify, one attempt at a time."""

from __future__ import annotations

import numpy as np

from gaitlab.contracts import Protocol
from gaitlab.events import Action, Kind, Outcome, Stage
from gaitlab.plugins.fitness.encoder import Encoder
from gaitlab.plugins.gaits.interpolated import Interp3
from gaitlab.plugins.robots.pymunk import PymunkRobot
from gaitlab.settings import RunConfig
from gaitlab.trials import TrialExecutor

PROTOCOL = Protocol(steps=30, cycles=1, rest_s=0.0)
NAMES = {"gait": "gait 'interp3' (gaitlab 0.1.0)", "fitness": "fitness 'encoder' (gaitlab 0.1.0)",
         "robot": "robot 'pymunk' (gaitlab 0.1.0)"}


class Servo1Deg(PymunkRobot):
    """The simulator with the serial robot's whole-degree servos and a full 0..180 range."""

    @property
    def resolution_deg(self) -> float:
        return 1.0

    def joint_limits(self):
        return {j: (0.0, 180.0) for j in self.joints}


def executor(robot, limits="refuse") -> TrialExecutor:
    settings = RunConfig(gait=None, optimiser=None, fitness=None, robot=None, limits=limits)
    robot.connect()
    return TrialExecutor(Interp3(), Encoder(), robot, PROTOCOL, settings, NAMES)


def test_float_noise_at_a_limit_is_not_a_breach():
    """A gait's 180.00000000000003 (0.1 + 0.2 style rounding) is 180, which the limits allow."""
    robot = PymunkRobot(PymunkRobot.Config(noise=False, joint_min_deg=[0, 0, 0]))
    run = executor(robot)
    gait = run.gait
    gait.table = lambda physical, steps: np.full((steps, 6), 180.00000000000003)
    measured = run.attempt(Kind.TRIAL, 1, 1, np.full(gait.dimension, 0.5))
    assert measured.event.outcome is Outcome.OK, measured.event.reason
    assert measured.telemetry.command_deg.max() == 180.0


def test_the_table_is_rounded_to_the_robots_resolution_before_the_limits_are_checked():
    run = executor(Servo1Deg(Servo1Deg.Config(noise=False)))
    run.gait.table = lambda physical, steps: np.full((steps, 6), 180.4)  # rounds to 180: inside
    measured = run.attempt(Kind.TRIAL, 1, 1, np.full(run.gait.dimension, 0.5))
    assert measured.event.outcome is Outcome.OK and set(measured.telemetry.command_deg.ravel()) == {180.0}
    run.gait.table = lambda physical, steps: np.full((steps, 6), 180.6)  # rounds to 181: outside
    refused = run.attempt(Kind.TRIAL, 2, 1, np.full(run.gait.dimension, 0.5))
    assert (refused.event.outcome, refused.event.stage) == (Outcome.REFUSED, Stage.LIMITS)
    assert "would go to 181.00 deg, outside its limits [0, 180]" in refused.event.reason


def test_clip_plays_the_table_inside_the_limits_and_records_what_was_played():
    run = executor(PymunkRobot(PymunkRobot.Config(noise=False)), limits="clip")
    measured = run.attempt(Kind.TRIAL, 1, 1, np.zeros(run.gait.dimension))  # every angle 0: below every limit
    assert measured.event.outcome is Outcome.OK
    assert np.allclose(measured.telemetry.command_deg, [49, 59, 46, 49, 59, 46])


def test_a_fitness_returning_nan_is_a_fault_that_keeps_the_telemetry():
    run = executor(PymunkRobot(PymunkRobot.Config(noise=False)), limits="clip")
    run.fitness.score = lambda telemetry: type("S", (), {"value": float("nan"), "terms": {}})()
    measured = run.attempt(Kind.TRIAL, 1, 1, np.full(run.gait.dimension, 0.5))
    event = measured.event
    assert (event.outcome, event.stage) == (Outcome.FAULT, Stage.FITNESS) and not event.measured
    assert event.reason.startswith("fitness 'encoder' (gaitlab 0.1.0) returned nan")
    assert len(measured.telemetry.encoder_t) > 0 and event.robot_s > 0  # the robot moved: kept


def test_clipped_names_each_joint_the_limits_change_without_playing():
    run = executor(PymunkRobot(PymunkRobot.Config(noise=False)), limits="clip")
    notes = run.clipped(np.zeros(run.gait.dimension))  # every angle 0: below every joint's limit
    assert len(notes) == 6 and notes[0] == f"{run.gait.joints[0]} 30 of 30 steps clipped to [49, 180] deg"
    inside = run.clipped(np.full(run.gait.dimension, 0.5))  # mid-range angles: inside every limit
    assert inside == []
    refusing = executor(PymunkRobot(PymunkRobot.Config(noise=False)), limits="refuse")
    assert refusing.clipped(np.zeros(run.gait.dimension))[0].endswith("30 of 30 steps outside [49, 180] deg")


def test_the_end_of_run_summary_says_where_the_limits_change_the_recommended_table(tmp_path):
    from gaitlab import runner
    from gaitlab.console import summary_text
    from gaitlab.registry import Registry
    from test_outcomes import FAST, compose_run

    cfg = compose_run(*FAST, "optimiser=random", "budget=3", "seed=1")
    run = runner.Run(runner.plan(cfg, Registry.load()), tmp_path / "run")
    run.robot.joint_limits = lambda: {"left.1": (89.0, 91.0)}  # narrower than any table the gait renders
    text = summary_text(run.execute())
    assert "the robot plays it within its joint limits: left.1 " in text and "clipped to [89, 91] deg" in text


def test_a_pick_that_was_never_measured_is_not_the_recommendation(tmp_path):
    """A refused table told its penalty (0) beats every measured value of a poor run; the
    optimiser's "best observed" is then a table the robot never played, so the run recommends
    its best measured trial and keeps the optimiser's pick beside it."""
    from gaitlab import runner
    from gaitlab.console import summary_text
    from gaitlab.recording import read_record
    from gaitlab.registry import Registry
    from test_outcomes import compose_run

    cfg = compose_run("protocol.cycles=1", "protocol.rest_s=0", "live=false", "optimiser=hillclimb", "budget=15",
                      "seed=1", "limits=refuse", "gait.low_deg=40")
    summary = runner.Run(runner.plan(cfg, Registry.load()), tmp_path / "run").execute()
    record = read_record(tmp_path / "run" / "trials.mcap")
    events = [t.event for t in record.trials]
    measured = [e for e in events if e.measured and e.action is Action.TELL]
    refused = [e for e in events if e.outcome is Outcome.REFUSED]
    assert refused and measured and max(e.fitness for e in measured) < min(e.told for e in refused)
    best = max(measured, key=lambda e: e.fitness)
    assert record.recommendation.policy == best.policy and summary.recommendation.policy.tolist() == best.policy
    assert record.recommendation.optimiser_pick["policy"] in [e.policy for e in refused]
    assert f"recommended policy (best measured trial, #{best.number}: the optimiser's pick was refused" \
        in summary_text(summary)
