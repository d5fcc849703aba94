"""Trial outcomes and their policies: what the optimiser is told, what the record keeps, and a
resume under each policy that is the uninterrupted run, attempt for attempt."""

from __future__ import annotations

import re

import pytest
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra

from gaitlab import composition, outcomes, runner
from gaitlab.operator import Operator, Verdict
from gaitlab.recording import read_record
from gaitlab.registry import Registry
from gaitlab.resume import resume
from gaitlab.settings import OutcomesConfig, OutcomeRule

REGISTRY = Registry.load()
FAST = ("gait=interp3", "protocol.steps=40", "protocol.cycles=1", "protocol.rest_s=0", "live=false",
        "exploits.enabled=false")


def compose_run(*overrides: str):
    composition.store_schemas(REGISTRY)
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module=composition.CONFIG_MODULE, version_base=None):
        return compose(config_name=composition.CONFIG_NAME, overrides=list(overrides))


class Script(Operator):
    """Marks the listed (trial index, attempt) invalid; stops cleanly once ``stop_after`` trials are done."""

    def __init__(self, invalid: set[tuple[int, int]], stop_after: int | None = None):
        super().__init__()
        self.invalid, self.stop_after = invalid, stop_after

    def ready(self, run, index, attempt):
        if self.stop_after is not None and len(run.results) >= self.stop_after:
            self.request_stop("script")

    def review(self, run, record):
        return Verdict("toppled" if (record.index, record.attempt) in self.invalid else None,
                       note=f"note {record.index}.{record.attempt}")


def spy(run: runner.Run) -> list[tuple[list[float], float]]:
    told: list[tuple[list[float], float]] = []
    tell = run.optimiser.tell
    run.optimiser.tell = lambda policy, value: (told.append((list(policy), value)), tell(policy, value))[1]
    return told


def execute(out, operator, *overrides):
    run = runner.Run(runner.plan(compose_run(*FAST, *overrides), REGISTRY), out, operator=operator)
    told = spy(run)
    return run.execute(), told


def attempts(path):
    """Every attempt in record order: (topic, index, attempt, outcome, action, told, note)."""
    record = read_record(path)
    rows = [("/attempt", a.record) for a in record.attempts] + [("/trial", t.record) for t in record.trials]
    rows.sort(key=lambda r: (r[1].index, r[1].attempt))
    return [(topic, r.index, r.attempt, r.outcome, r.action, r.told, r.note, tuple(r.policy)) for topic, r in rows]


# ----------------------------------------------------------------------------- the decision


def test_the_default_rules_are_the_ones_the_field_would_pick():
    rules = OutcomesConfig()
    assert outcomes.decide("ok", 5.0, 0, rules) == outcomes.Decision("tell", 5.0)
    assert [outcomes.decide("invalid", 5.0, n, rules).action for n in (0, 1)] == ["retry", "penalise"]
    assert [outcomes.decide("link_fault", 5.0, n, rules).action for n in range(4)] == ["retry"] * 3 + ["stop"]
    assert outcomes.decide("aborted", 5.0, 0, rules) == outcomes.Decision("drop", None)
    assert outcomes.decide("suspect", 5.0, 0, rules) == outcomes.Decision("penalise", 0.0)
    assert outcomes.decide("invalid", 5.0, 0, rules, retry=False).action == "penalise"
    rules.suspect = OutcomeRule(0, "tell")
    assert outcomes.decide("suspect", 5.0, 0, rules) == outcomes.Decision("tell", 5.0)
    with pytest.raises(ValueError, match="unknown trial outcome"):
        outcomes.decide("toppled", 1.0, 0, rules)


# ----------------------------------------------------------------------------- each rule in a run

RULES = {
    "retry-then-penalise": (["outcomes.invalid.retries=1", "outcomes.invalid.then=penalise",
                             "outcomes.invalid.penalty=-50"], {(1, 1), (2, 1), (2, 2)}),
    "penalise": (["outcomes.invalid.retries=0", "outcomes.invalid.then=penalise", "outcomes.invalid.penalty=-7"],
                 {(1, 1), (3, 1)}),
    "drop": (["outcomes.invalid.retries=0", "outcomes.invalid.then=drop"], {(1, 1), (3, 1)}),
    "tell": (["outcomes.invalid.retries=0", "outcomes.invalid.then=tell"], {(2, 1)}),
}


@pytest.mark.parametrize("optimiser", ["random", "hillclimb"])
@pytest.mark.parametrize("rule", sorted(RULES))
def test_each_rule_tells_the_optimiser_and_keeps_every_attempt(tmp_path, rule, optimiser):
    overrides, invalid = RULES[rule]
    summary, told = execute(tmp_path, Script(invalid), f"optimiser={optimiser}", "budget=5", "seed=3", *overrides)
    rows = attempts(tmp_path / "trials.mcap")
    trials = [r for r in rows if r[0] == "/trial"]
    assert [r[1] for r in trials] == [0, 1, 2, 3, 4]  # retries do not count against the budget
    assert {(r[1], r[2]) for r in rows if r[3] == "invalid"} == invalid  # every attempt is recorded
    assert all(r[6] == f"note {r[1]}.{r[2]}" for r in rows)  # the operator's notes too
    # the optimiser was told exactly what each /trial message says it was told, in order
    assert [(list(r[7]), r[5]) for r in trials if r[5] is not None] == told
    record = read_record(tmp_path / "trials.mcap")
    by_index = {t.record.index: t.record for t in record.trials}
    if rule == "retry-then-penalise":
        assert [r[4] for r in rows if r[1] == 1] == ["retry", "tell"]       # invalid once, then ok
        assert [r[4] for r in rows if r[1] == 2] == ["retry", "penalise"]   # invalid twice: penalised
        assert by_index[2].told == -50.0 and by_index[2].fitness != -50.0
        assert all(r[7] == rows[[x[1] for x in rows].index(r[1])][7] for r in rows)  # a retry re-runs the policy
    elif rule == "penalise":
        assert by_index[1].action == by_index[3].action == "penalise" and by_index[1].told == -7.0
    elif rule == "drop":
        assert by_index[1].action == "drop" and by_index[1].told is None and len(told) == 3
    else:
        assert by_index[2].outcome == "invalid" and by_index[2].told == by_index[2].fitness
    assert summary.recommendation is not None and record.complete


@pytest.mark.parametrize("rule", sorted(RULES))
def test_resume_under_each_rule_is_the_uninterrupted_run(tmp_path, rule):
    overrides, invalid = RULES[rule]
    args = ("optimiser=random", "budget=6", "seed=5", *overrides)
    whole, _ = execute(tmp_path / "whole", Script(invalid), *args)
    stopped, _ = execute(tmp_path / "cut", Script(invalid, stop_after=3), *args)
    assert stopped.stopped == "script" and stopped.recommendation is None
    assert len(read_record(tmp_path / "cut" / "trials.mcap").trials) == 3

    resumed = resume(tmp_path / "cut", REGISTRY, operator=lambda plan: Script(invalid))

    assert attempts(tmp_path / "cut" / "trials.mcap") == attempts(tmp_path / "whole" / "trials.mcap")
    assert resumed.recommendation.policy.tolist() == whole.recommendation.policy.tolist()


def test_a_trial_cut_between_its_attempts_resumes_with_its_retry_count(tmp_path):
    """Stopped after trial 1's first (invalid) attempt: the resumed run sees it and penalises the second."""
    args = ("optimiser=hillclimb", "budget=4", "seed=2", "outcomes.invalid.penalty=-1")
    invalid = {(1, 1), (1, 2)}
    execute(tmp_path / "whole", Script(invalid), *args)

    class StopAfterFirstAttempt(Script):
        def review(self, run, record):
            if (record.index, record.attempt) == (1, 1):
                self.request_stop("mid-trial")
            return super().review(run, record)

    stopped, _ = execute(tmp_path / "cut", StopAfterFirstAttempt(invalid), *args)
    cut = read_record(tmp_path / "cut" / "trials.mcap")
    assert stopped.stopped == "mid-trial" and len(cut.trials) == 1 and len(cut.attempts) == 1

    resume(tmp_path / "cut", REGISTRY, operator=lambda plan: Script(invalid))

    rows = attempts(tmp_path / "cut" / "trials.mcap")
    assert rows == attempts(tmp_path / "whole" / "trials.mcap")
    assert [(r[2], r[4]) for r in rows if r[1] == 1] == [(1, "retry"), (2, "penalise")]


def test_a_stop_rule_ends_the_run_resumably(tmp_path):
    """A detector with no slack fires on the first trial that rolls: suspect=stop stops the run there."""
    args = ("optimiser=random", "budget=3", "exploits.enabled=true", "exploits.slack_m=0", "exploits.push_factor=0.1",
            "exploits.share=0", "exploits.min_m=0", "exploits.coast_slack_m_s=100", "outcomes.suspect.then=stop")
    run = runner.Run(runner.plan(compose_run(*FAST, *args), REGISTRY), tmp_path)
    summary = run.execute()
    record = read_record(tmp_path / "trials.mcap")
    stopped_at = int(re.match(r"trial (\d+) ended suspect", summary.stopped).group(1))
    assert summary.recommendation is None and record.recommendation is None and record.complete
    assert len(record.trials) == stopped_at and [a.record.action for a in record.attempts] == ["stop"]
    assert record.attempts[0].record.flags == ["suspect: wheel turned without a push"]
    assert record.attempts[0].record.index == stopped_at


def test_a_second_ctrl_c_abandons_the_trial_in_flight_and_resume_runs_it_again(tmp_path):
    args = ("optimiser=hillclimb", "budget=4", "seed=1")
    execute(tmp_path / "whole", Operator(), *args)
    run = runner.Run(runner.plan(compose_run(*FAST, *args), REGISTRY), tmp_path / "cut")
    real = run.robot.run_trial

    def interrupted(table, protocol, index):
        if index == 2:
            raise KeyboardInterrupt  # what the second Ctrl-C raises mid-trial
        return real(table, protocol, index)

    run.robot.run_trial = interrupted
    with pytest.raises(KeyboardInterrupt):
        run.execute()
    cut = read_record(tmp_path / "cut" / "trials.mcap")
    assert [t.record.index for t in cut.trials] == [0, 1] and cut.complete
    assert [(a.record.index, a.record.outcome, a.record.action) for a in cut.attempts] == [(2, "aborted", "stop")]

    resume(tmp_path / "cut", REGISTRY)

    done = read_record(tmp_path / "cut" / "trials.mcap")
    whole = read_record(tmp_path / "whole" / "trials.mcap")
    assert [(t.record.index, t.record.policy, t.record.fitness) for t in done.trials] == \
        [(t.record.index, t.record.policy, t.record.fitness) for t in whole.trials]
    assert done.trials[2].record.attempt == 2 and len(done.attempts) == 1
