"""``robot=replay``: recorded trials answered again, re-scored, reproduced; logs are data, not code."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from helpers import run_gaitlab
from gaitlab.checks import check_robot, sample_table
from gaitlab.contracts import Protocol
from gaitlab.recording import Recorder, read_record
from gaitlab.plugins.robots.replay import ReplayConfig, ReplayRobot

SHORT = ("protocol.cycles=1", "protocol.rest_s=0.5")
ORIGINAL = ("budget=20", "seed=3", "optimiser=hillclimb", *SHORT)


@pytest.fixture(scope="module")
def logged(tmp_path_factory) -> Path:
    """A recorded simulator run to replay."""
    folder = tmp_path_factory.mktemp("logged")
    result = run_gaitlab(*ORIGINAL, "hydra.run.dir=run", cwd=folder)
    assert result.code == 0, result.stderr
    return folder / "run" / "trials.mcap"


def replay(cwd: Path, log: Path, *overrides: str, folder: str = "replayed"):
    result = run_gaitlab("robot=replay", f"robot.log={log}", *overrides, f"hydra.run.dir={folder}", cwd=cwd)
    assert result.code == 0, result.stderr
    return read_record(cwd / folder / "trials.mcap")


def answers(record) -> Counter:
    return Counter(t.event.info["replay"]["answer"] for t in record.trials)


def test_same_optimiser_seed_and_fitness_reproduce_the_run_exactly(outside, logged):
    original, again = read_record(logged), replay(outside, logged, *ORIGINAL)
    assert [(t.event.policy, t.event.fitness) for t in again.trials] == \
        [(t.event.policy, t.event.fitness) for t in original.trials]
    assert again.recommendation.policy == original.recommendation.policy
    assert answers(again) == {"logged": 20}


def test_another_fitness_rescores_the_logged_trials(outside, logged):
    again = replay(outside, logged, *ORIGINAL, "fitness.alpha=0.2")
    original = {t.event.number: t.event for t in read_record(logged).trials}
    scored = [t.event for t in again.trials if t.event.info["replay"]["answer"] == "logged"]
    assert len(scored) >= 5  # the random starts come before any decision the new fitness changes
    for event in scored:
        c1, c2 = original[event.number].final_counts
        assert event.fitness == pytest.approx((c1 + c2) - 0.2 * abs(c1 - c2))
        assert event.info["replay"]["logged_fitness"] == original[event.number].fitness


def test_a_policy_never_tried_is_answered_by_the_nearest_logged_trial(outside, logged):
    again = replay(outside, logged, "optimiser=random", "seed=11", "budget=6", *SHORT)
    original = {f"trial {t.event.number}": t for t in read_record(logged).trials}
    assert answers(again) == {"nearest": 6}
    for trial in again.trials:
        source = original[trial.event.info["replay"]["source"]]
        tried = trial.telemetry.command_deg
        distances = [np.sqrt(((t.telemetry.command_deg - tried) ** 2).mean()) for t in original.values()]
        assert trial.event.info["replay"]["distance_deg"] == pytest.approx(min(distances), abs=1e-3)
        assert trial.event.fitness == source.event.fitness  # same fitness, same telemetry
        np.testing.assert_array_equal(trial.telemetry.encoder_counts, source.telemetry.encoder_counts)


def test_replay_passes_the_public_robot_check(outside):
    result = run_gaitlab("budget=3", "protocol.steps=20", "protocol.cycles=1", "protocol.rest_s=0", "live=false",
                         "hydra.run.dir=short", cwd=outside)
    assert result.code == 0, result.stderr
    robot = ReplayRobot(ReplayConfig(log=str(outside / "short" / "trials.mcap")), seed=0)
    check_robot(robot, sample_table(("left.1", "left.2", "left.3", "right.1", "right.2", "right.3"), 20),
                Protocol(steps=20, cycles=1, rest_s=0.1))
    checked = run_gaitlab("check", "robot", "replay", cwd=outside,
                          env={"GAITLAB_REPLAY_LOG": str(outside / "short" / "trials.mcap")})
    assert checked.code == 0, checked.stdout + checked.stderr
    assert checked.stdout.splitlines()[0] == "ok: robot 'replay' (gaitlab 0.1.0)"


def test_a_cut_off_log_replays_its_readable_trials(outside, logged):
    data = logged.read_bytes()
    cut = outside / "cut.mcap"
    cut.write_bytes(data[:len(data) // 2])
    readable = len(read_record(cut).trials)
    result = run_gaitlab("robot=replay", f"robot.log={cut}", *ORIGINAL, "hydra.run.dir=r", cwd=outside)
    assert result.code == 0, result.stderr
    assert f"replaying its {readable} readable measured attempts" in result.stderr
    assert answers(read_record(outside / "r" / "trials.mcap"))["logged"] == readable


@pytest.mark.parametrize("log, expected", [
    ("", "robot.log is not set"),
    ("notes.mcap", "is not a gaitlab MCAP record"),
    ("missing.mcap", "cannot read record"),
])
def test_a_bad_log_is_one_line(outside, log, expected):
    (outside / "notes.mcap").write_text("not mcap at all\n")
    result = run_gaitlab("robot=replay", f"robot.log={log}", "budget=2", *SHORT, "hydra.run.dir=r", cwd=outside)
    assert result.code == 2
    assert result.stderr.startswith("gaitlab: error: ") and expected in result.stderr
    assert result.stderr.count("\n") == 1


def test_another_protocol_is_refused_with_the_fix(outside, logged):
    result = run_gaitlab("robot=replay", f"robot.log={logged}", "protocol.cycles=3", "budget=2", "hydra.run.dir=r",
                         cwd=outside)
    assert result.code == 2 and "replay it with protocol.steps=200 protocol.cycles=1" in result.stderr


def test_the_log_alone_reproduces_the_run_with_its_rules_detector_and_retests(outside):
    """``robot=replay robot.log=RUN/trials.mcap`` and nothing else: the log's gait, optimiser, budget,
    seed, fitness, outcome rules and detector settings, so every decision comes out the same."""
    rules = ("exploits.threshold=0.0001", "outcomes.suspect.penalty=-5",
             "outcomes.suspect.retries=1", "retest.top=1", "retest.repeats=2")
    original_run = run_gaitlab("budget=8", "seed=4", "optimiser=hillclimb", "gait=osc", *SHORT, *rules,
                               "hydra.run.dir=orig", cwd=outside)
    assert original_run.code == 0, original_run.stderr
    log = outside / "orig" / "trials.mcap"
    result = run_gaitlab("robot=replay", f"robot.log={log}", "hydra.run.dir=again", cwd=outside)
    assert result.code == 0, result.stderr
    original, again = read_record(log), read_record(outside / "again" / "trials.mcap")

    def decisions(record):
        return [(e.event.kind, e.event.number, e.event.attempt, e.event.policy, e.event.fitness, e.event.outcome,
                 e.event.reason, e.event.action, e.event.told) for e in record.events]

    assert decisions(again) == decisions(original)
    assert any(e.event.outcome.value == "suspect" for e in original.events)  # the detector did decide things
    assert again.recommendation == original.recommendation
    attempts = len(original.events)
    assert f"replay: answers {attempts} logged, 0 repeat, 0 nearest" in result.stdout


def test_a_run_whose_trials_toppled_replays_exactly(outside):
    """On robot=mujoco a topple ends a trial early, so its attempt holds fewer commands than the
    others; the log still replays, each toppled trial answered from its own shorter attempt."""
    run = run_gaitlab("robot=mujoco", "robot.ground=slope", "optimiser=random", "budget=12", "seed=5",
                      "hydra.run.dir=orig", cwd=outside)
    assert run.code == 0, run.stderr
    log = outside / "orig" / "trials.mcap"
    original = read_record(log)
    assert {len(t.telemetry.command_deg) for t in original.trials} != {600}  # some trials were cut short
    assert any(t.event.outcome.value == "toppled" for t in original.trials)
    result = run_gaitlab("robot=replay", f"robot.log={log}", "hydra.run.dir=again", cwd=outside)
    assert result.code == 0, result.stderr
    again = read_record(outside / "again" / "trials.mcap")
    assert "replay: answers 12 logged, 0 repeat, 0 nearest" in result.stdout

    def decisions(record):
        return [(t.event.policy, t.event.fitness, t.event.outcome, t.event.reason.removeprefix("as logged: "),
                 t.event.flags, t.event.told, len(t.telemetry.command_deg)) for t in record.trials]

    assert decisions(again) == decisions(original)
    assert again.recommendation == original.recommendation
    # the detector's reasons name times, which the live check once saw unrounded (MuJoCo's summed clock)
    assert any(t.event.outcome.value == "suspect" and " t=" in t.event.reason for t in original.trials)


def test_nothing_in_a_log_is_executed(outside, logged):
    """A log carrying what looks like code (Hydra targets, pickles, Python) is just strings: in the
    trials' info it is replayed as data; as the log's config it is refused in one line."""
    marker = outside / "pwned"
    source = read_record(logged)
    payload = {"_target_": "os.system", "_args_": [f"touch {marker}"], "pickle": "cos\nsystem\n(S'touch x'\ntR.",
               "python": f"__import__('os').system('touch {marker}')"}
    hostile = outside / "hostile.mcap"
    with Recorder(hostile, source.metadata) as recorder:
        for trial in source.trials[:3]:
            trial.event.info = payload
            recorder.write(trial.event, trial.telemetry)
    again = replay(outside, hostile, *ORIGINAL, "budget=3")
    assert again.trials[0].event.info["logged_info"] == payload
    config = outside / "config.mcap"
    metadata = {**source.metadata, "config": {"yaml": f"_target_: os.system\ncommand: touch {marker}\n"}}
    with Recorder(config, metadata) as recorder:
        recorder.write(source.trials[0].event, source.trials[0].telemetry)
    result = run_gaitlab("robot=replay", f"robot.log={config}", "hydra.run.dir=c", cwd=outside)
    assert result.code == 2 and result.stderr.count("\n") == 1 and "names no gait" in result.stderr
    assert not marker.exists()


def test_a_run_that_ran_out_of_budget_minutes_replays_to_the_same_end(outside):
    """A replay takes moments, so the logged run's time limit falls where the run's fell: after as
    many attempts (a wall-clock limit would let the replay run the whole budget)."""
    run = run_gaitlab("budget=100", "budget_minutes=0.04", "robot.realtime=1", "protocol.steps=20", "protocol.cycles=1",
                      "protocol.rest_s=0", "optimiser=random", "hydra.run.dir=timed", cwd=outside)
    assert run.code == 0, run.stderr
    log = outside / "timed" / "trials.mcap"
    original = read_record(log)
    assert original.recommendation.stopped == "budget_minutes=0.04 reached" and 1 < len(original.trials) < 100
    again = replay(outside, log, folder="timed-again")
    assert [t.event.policy for t in again.trials] == [t.event.policy for t in original.trials]
    assert again.recommendation.policy == original.recommendation.policy
    assert again.recommendation.stopped == original.recommendation.stopped
