"""Joint limits (refuse or clip), budget_minutes and the incumbent re-test, in-process on the simulator."""

from __future__ import annotations

import time

import numpy as np
import pytest

from gaitlab import runner
from gaitlab.events import RETEST_ROBOT_INDEX, Outcome, Stage
from gaitlab.recording import read_record
from gaitlab.registry import Registry
from gaitlab.resume import resume

from test_outcomes import FAST, compose_run

REGISTRY = Registry.load()


def make(out, *overrides, limits=None):
    run = runner.Run(runner.plan(compose_run(*FAST, "optimiser=random", *overrides), REGISTRY), out)
    if limits is not None:
        run.robot.joint_limits = lambda: limits
    return run


def test_a_table_beyond_the_joint_limits_is_refused_before_the_robot_moves(tmp_path):
    run = make(tmp_path, "budget=3", "limits=refuse", "outcomes.refused.penalty=-9",
               limits={"left.2": (89.0, 91.0)})
    ran = []
    robot_run = run.robot.run_trial
    run.robot.run_trial = lambda *a: (ran.append(a), robot_run(*a))[1]
    run.execute()
    record = read_record(tmp_path / "trials.mcap")
    assert ran == [] and record.attempts == []  # nothing was sent, and a refusal is not retried
    assert all(t.event.outcome is Outcome.REFUSED and t.event.stage is Stage.LIMITS for t in record.trials)
    assert all(t.event.told == -9.0 for t in record.trials)
    assert "left.2 would go to" in record.trials[0].event.reason


def test_clip_mode_plays_the_table_within_the_limits(tmp_path):
    run = make(tmp_path, "budget=2", "limits=clip", limits={"left.2": (60.0, 120.0)})
    summary = run.execute()
    column = summary.trials[0].telemetry.joints.index("left.2")
    angles = np.concatenate([r.telemetry.command_deg[:, column] for r in summary.trials])
    assert angles.min() >= 60.0 and angles.max() <= 120.0
    assert all(r.event.outcome is Outcome.OK for r in summary.trials)


def test_budget_minutes_stops_starting_trials_and_still_recommends(tmp_path):
    run = make(tmp_path, "budget=1000", "budget_minutes=0.02")  # 1.2 s
    summary = run.execute()
    record = read_record(tmp_path / "trials.mcap")
    assert 1 <= len(record.trials) < 1000 and summary.elapsed_s < 5.0
    assert record.recommendation.stopped == "budget_minutes=0.02 reached"
    assert 0.0 <= run.eta_s() <= 1.2


def test_a_resume_within_budget_minutes_is_not_charged_for_re_asking_the_recorded_trials(tmp_path, monkeypatch):
    make(tmp_path, "budget=2").execute()
    slow = runner.Run.catch_up

    def catch_up(self, closed):  # type: ignore[no-untyped-def]
        slow(self, closed)
        time.sleep(1.5)   # as a model's fits for a long record take: past the whole 1.2 s allowed

    monkeypatch.setattr(runner.Run, "catch_up", catch_up)
    summary = resume(tmp_path, REGISTRY, ["budget=1000", "budget_minutes=0.02"])
    assert len(summary.trials) > 2 and summary.stopped == "budget_minutes=0.02 reached"


def test_retest_reruns_the_top_policies_untold_and_reports_mean_and_spread(tmp_path):
    run = make(tmp_path, "budget=6", "retest.top=2", "retest.repeats=3", "retest.every=4")
    told = []
    tell = run.optimiser.tell
    run.optimiser.tell = lambda p, v: (told.append(v), tell(p, v))[1]
    summary = run.execute()
    record = read_record(tmp_path / "trials.mcap")
    assert len(told) == 6  # re-tests are never told
    assert [r.event.retest.after for r in record.retests] == [4] * 6 + [6] * 6
    assert [r.event.number for r in record.retests] == list(range(1, 13))
    assert len({r.event.robot_index for r in record.retests}) == 12  # each re-test its own noise
    assert [r.source for r in summary.retests][0] == "recommendation" and len(summary.retests) == 2
    assert all(len(r.values) + r.others == 3 for r in summary.retests)
    winner = max((r for r in summary.retests if r.values), key=lambda r: r.mean)
    assert record.recommendation.policy == winner.policy
    assert record.recommendation.retest[0].std == summary.retests[0].std
    assert summary.recommendation.basis.startswith("re-tested")


def test_retests_survive_a_resume_that_extends_the_run(tmp_path):
    make(tmp_path, "budget=3", "retest.top=1", "retest.repeats=2").execute()
    resume(tmp_path, REGISTRY, ["budget=4"])
    record = read_record(tmp_path / "trials.mcap")
    assert [t.event.number for t in record.trials] == [1, 2, 3, 4]
    assert [r.event.retest.after for r in record.retests] == [3, 3, 4, 4]


def test_a_periodic_retest_cut_off_by_a_crash_is_run_again_on_resume(tmp_path):
    overrides = ("budget=6", "retest.top=1", "retest.repeats=2", "retest.every=3")
    (tmp_path / "whole").mkdir()
    make(tmp_path / "whole", *overrides).execute()
    crashed = make(tmp_path, *overrides)
    robot_run = crashed.robot.run_trial
    retests = []

    def crash_in_the_second_retest(table, protocol, index):
        if index >= RETEST_ROBOT_INDEX:
            retests.append(index)
            if len(retests) == 2:
                raise SystemExit("power cut")  # not an exception a plugin raises: the process ends
        return robot_run(table, protocol, index)
    crashed.robot.run_trial = crash_in_the_second_retest
    with pytest.raises(SystemExit):  # the process dies in the middle of the re-test
        crashed.execute()
    cut = read_record(tmp_path / "trials.mcap")
    assert len(cut.trials) == 3 and len(cut.retests) == 1 and cut.recommendation is None
    resume(tmp_path, REGISTRY, [])
    record, whole = read_record(tmp_path / "trials.mcap"), read_record(tmp_path / "whole" / "trials.mcap")
    assert [r.event.retest.after for r in record.retests] == [3, 3, 6, 6]
    assert [(r.event.number, r.event.robot_index, r.event.fitness) for r in record.retests] == \
        [(r.event.number, r.event.robot_index, r.event.fitness) for r in whole.retests]
    assert [t.event.fitness for t in record.trials] == [t.event.fitness for t in whole.trials]


def test_the_live_lines_eta_counts_what_is_left_after_the_attempt_shown(tmp_path):
    """A run's last trial and a play's last repeat say eta 0; a play counts its repeats, not the
    budget of the run it plays from (it said 45 s after the one repeat of a 3-trial run's gait)."""
    seen = []
    run = runner.Run(runner.plan(compose_run(*FAST, "optimiser=random", "budget=3"), REGISTRY), tmp_path / "run",
                     progress=lambda event, status: seen.append((event.label, status.eta_s)))
    summary = run.execute()
    assert [label for label, _ in seen] == ["trial 1", "trial 2", "trial 3"]
    assert seen[0][1] > 0.0 and seen[-1][1] == 0.0
    seen.clear()
    player = runner.Run(runner.plan(compose_run(*FAST, "optimiser=random", "budget=3"), REGISTRY),
                        tmp_path / "play", progress=lambda event, status: seen.append((event.label, status.eta_s)))
    player.play(np.asarray(summary.trials[0].event.policy), 2, {"source": "test"})
    assert [label for label, _ in seen] == ["repeat 1", "repeat 2"]
    assert seen[0][1] > 0.0 and seen[1][1] == 0.0


def test_the_eta_counts_the_periodic_and_final_retests_down_to_zero(tmp_path):
    seen = []
    run = runner.Run(runner.plan(compose_run(*FAST, "optimiser=random", "budget=4", "retest.top=1", "retest.repeats=2",
                                             "retest.every=2"), REGISTRY), tmp_path / "run",
                     progress=lambda event, status: seen.append((event.label, status.eta_s)))
    run.execute()
    labels = [label for label, _ in seen]
    assert labels == ["trial 1", "trial 2", "re-test 1", "re-test 2", "trial 3", "trial 4", "re-test 3", "re-test 4"]
    per = run.pace.per_attempt_s()
    left = [round(eta / per) for _, eta in seen]   # attempts still to come after each line
    assert left[-1] == 0 and left[-2] >= 1 and left[2] >= 4   # 5 after re-test 1: it counted 2 once trials ran out


def test_periodic_retests_start_no_attempt_past_budget_minutes(tmp_path):
    # 1 s attempts (played in real time), 2.4 s allowed: a block of 6 re-tests would run 6 s past it
    run = make(tmp_path, "budget=1000", "budget_minutes=0.04", "robot.realtime=1", "retest.top=2",
               "retest.repeats=3", "retest.every=1")
    summary = run.execute()
    record = read_record(tmp_path / "trials.mcap")
    assert record.retests and summary.elapsed_s < 2.4 + 1.0 + 0.5
    assert record.recommendation.stopped == "budget_minutes=0.04 reached"


def test_periodic_retests_with_nothing_to_retest_are_refused_in_one_line(tmp_path, outside):
    """retest.every with retest.top=0 would re-test nothing: the command refuses it, for a run and a resume."""
    from helpers import run_gaitlab

    refused = run_gaitlab("budget=2", "protocol.cycles=1", "protocol.steps=20", "retest.every=1", "hydra.run.dir=run",
                          cwd=outside)
    assert refused.code == 2 and "Traceback" not in refused.stderr
    assert refused.stderr.strip() == ("gaitlab: error: retest.every=1 re-tests nothing while retest.top=0; set "
                                      "retest.top to the number of policies to re-test (e.g. retest.top=3), or leave "
                                      "retest.every at 0")
    assert not (outside / "run" / "trials.mcap").exists()
    ran = run_gaitlab("budget=2", "protocol.cycles=1", "protocol.steps=20", "hydra.run.dir=run", cwd=outside)
    assert ran.code == 0, ran.stderr
    before = (outside / "run" / "trials.mcap").read_bytes()
    again = run_gaitlab("resume", "run", "budget=3", "retest.every=1", cwd=outside)
    assert again.code == 2 and "retest.every=1 re-tests nothing while retest.top=0" in again.stderr
    assert (outside / "run" / "trials.mcap").read_bytes() == before
