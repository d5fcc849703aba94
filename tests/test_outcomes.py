"""Trial outcomes and their policies: what the optimiser is told, what the record keeps, and a
resume under each policy that is the uninterrupted run, attempt for attempt."""

from __future__ import annotations

import re

import pytest
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra

from gaitlab import composition, exploits, outcomes, runner
from gaitlab.events import Action, Outcome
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
    """Marks the listed (trial number, attempt) invalid; stops cleanly once ``stop_after`` trials are done."""

    def __init__(self, invalid: set[tuple[int, int]], stop_after: int | None = None):
        super().__init__()
        self.invalid, self.stop_after = invalid, stop_after

    def ready(self, upcoming):
        number = int(upcoming.label.split()[1].split("/")[0])  # "trial 4/6 attempt 2"
        if self.stop_after is not None and number - 1 >= self.stop_after:
            self.request_stop("script")

    def review(self, event):
        return Verdict("toppled" if (event.number, event.attempt) in self.invalid else None,
                       note=f"note {event.number}.{event.attempt}")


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
    """Every attempt in record order: (kind, number, attempt, outcome, action, told, note, policy)."""
    record = read_record(path)
    rows = [e.event for e in record.events if e.event.kind.value in ("trial", "attempt")]
    rows.sort(key=lambda e: (e.number, e.attempt))
    return [(e.kind.value, e.number, e.attempt, e.outcome.value, e.action.value, e.told, e.note, tuple(e.policy))
            for e in rows]


# ----------------------------------------------------------------------------- the decision


def test_the_default_rules_are_the_ones_the_field_would_pick():
    rules = OutcomesConfig()
    decide = outcomes.decide
    assert decide(Outcome.OK, 5.0, 0, rules) == outcomes.Decision(Action.TELL, 5.0)
    assert [decide(Outcome.INVALID, 5.0, n, rules).action for n in (0, 1)] == [Action.RETRY, Action.PENALISE]
    assert [decide(Outcome.LINK_FAULT, 5.0, n, rules).action for n in range(4)] == [Action.RETRY] * 3 + [Action.STOP]
    assert decide(Outcome.ABORTED, 5.0, 0, rules) == outcomes.Decision(Action.DROP, None)
    assert decide(Outcome.SUSPECT, 5.0, 0, rules) == outcomes.Decision(Action.PENALISE, 0.0)
    assert decide(Outcome.TOPPLED, 5.0, 0, rules) == outcomes.Decision(Action.PENALISE, 0.0)
    assert decide(Outcome.FAULT, float("nan"), 0, rules) == outcomes.Decision(Action.STOP, None)
    rules.refused = OutcomeRule(5, "penalise", -1.0)
    assert decide(Outcome.REFUSED, float("nan"), 0, rules) == outcomes.Decision(Action.PENALISE, -1.0)  # never retried
    rules.suspect = OutcomeRule(0, "tell")
    assert decide(Outcome.SUSPECT, 5.0, 0, rules) == outcomes.Decision(Action.TELL, 5.0)
    rules.fault = OutcomeRule(0, "tell")
    assert decide(Outcome.FAULT, float("nan"), 0, rules) == outcomes.Decision(Action.DROP, None)  # nothing to tell


# ----------------------------------------------------------------------------- each rule in a run

RULES = {
    "retry-then-penalise": (["outcomes.invalid.retries=1", "outcomes.invalid.then=penalise",
                             "outcomes.invalid.penalty=-50"], {(2, 1), (3, 1), (3, 2)}),
    "penalise": (["outcomes.invalid.retries=0", "outcomes.invalid.then=penalise", "outcomes.invalid.penalty=-7"],
                 {(2, 1), (4, 1)}),
    "drop": (["outcomes.invalid.retries=0", "outcomes.invalid.then=drop"], {(2, 1), (4, 1)}),
    "tell": (["outcomes.invalid.retries=0", "outcomes.invalid.then=tell"], {(3, 1)}),
}


@pytest.mark.parametrize("optimiser", ["random", "hillclimb"])
@pytest.mark.parametrize("rule", sorted(RULES))
def test_each_rule_tells_the_optimiser_and_keeps_every_attempt(tmp_path, rule, optimiser):
    overrides, invalid = RULES[rule]
    summary, told = execute(tmp_path, Script(invalid), f"optimiser={optimiser}", "budget=5", "seed=3", *overrides)
    rows = attempts(tmp_path / "trials.mcap")
    trials = [r for r in rows if r[0] == "trial"]
    assert [r[1] for r in trials] == [1, 2, 3, 4, 5]  # retries do not count against the budget
    assert {(r[1], r[2]) for r in rows if r[3] == "invalid"} == invalid  # every attempt is recorded
    assert all(r[6] == f"note {r[1]}.{r[2]}" for r in rows)  # the operator's notes too
    # the optimiser was told exactly what each /trial message says it was told, in order
    assert [(list(r[7]), r[5]) for r in trials if r[5] is not None] == told
    record = read_record(tmp_path / "trials.mcap")
    by_number = {t.event.number: t.event for t in record.trials}
    if rule == "retry-then-penalise":
        assert [r[4] for r in rows if r[1] == 2] == ["retry", "tell"]       # invalid once, then ok
        assert [r[4] for r in rows if r[1] == 3] == ["retry", "penalise"]   # invalid twice: penalised
        assert by_number[3].told == -50.0 and by_number[3].fitness != -50.0
        assert all(r[7] == rows[[x[1] for x in rows].index(r[1])][7] for r in rows)  # a retry re-runs the policy
    elif rule == "penalise":
        assert by_number[2].action == by_number[4].action == Action.PENALISE and by_number[2].told == -7.0
    elif rule == "drop":
        assert by_number[2].action == Action.DROP and by_number[2].told is None and len(told) == 3
    else:
        assert by_number[3].outcome == Outcome.INVALID and by_number[3].told == by_number[3].fitness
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
    """Stopped after trial 2's first (invalid) attempt: the resumed run sees it and penalises the second."""
    args = ("optimiser=hillclimb", "budget=4", "seed=2", "outcomes.invalid.penalty=-1")
    invalid = {(2, 1), (2, 2)}
    execute(tmp_path / "whole", Script(invalid), *args)

    class StopAfterFirstAttempt(Script):
        def review(self, event):
            if (event.number, event.attempt) == (2, 1):
                self.request_stop("mid-trial")
            return super().review(event)

    stopped, _ = execute(tmp_path / "cut", StopAfterFirstAttempt(invalid), *args)
    cut = read_record(tmp_path / "cut" / "trials.mcap")
    assert stopped.stopped == "mid-trial" and len(cut.trials) == 1 and len(cut.attempts) == 1

    resume(tmp_path / "cut", REGISTRY, operator=lambda plan: Script(invalid))

    rows = attempts(tmp_path / "cut" / "trials.mcap")
    assert rows == attempts(tmp_path / "whole" / "trials.mcap")
    assert [(r[2], r[4]) for r in rows if r[1] == 2] == [(1, "retry"), (2, "penalise")]


def test_a_stop_rule_ends_the_run_resumably(tmp_path):
    """A detector at threshold 0 flags the first trial it can check: suspect=stop stops the run there."""
    args = ("optimiser=random", "budget=3", "exploits.enabled=true", "exploits.threshold=0",
            "outcomes.suspect.then=stop")
    run = runner.Run(runner.plan(compose_run(*FAST, *args), REGISTRY), tmp_path)
    summary = run.execute()
    record = read_record(tmp_path / "trials.mcap")
    stopped_at = int(re.match(r"trial (\d+) ended suspect", summary.stopped).group(1))
    assert summary.recommendation is None and record.recommendation is None and record.complete
    assert summary.stop.exit_code == 2  # a rule's stop is an error a script must see
    assert len(record.trials) == stopped_at - 1 and [a.event.action for a in record.attempts] == [Action.STOP]
    checks = (exploits.PUSH, exploits.COAST, exploits.LIFT, exploits.FAST)
    assert record.attempts[0].event.flags in [[f"suspect: {check}"] for check in checks]
    assert record.attempts[0].event.number == stopped_at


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
    assert [t.event.number for t in cut.trials] == [1, 2] and cut.complete
    assert [(a.event.number, a.event.outcome, a.event.action) for a in cut.attempts] == \
        [(3, Outcome.ABORTED, Action.STOP)]

    resume(tmp_path / "cut", REGISTRY)

    done = read_record(tmp_path / "cut" / "trials.mcap")
    whole = read_record(tmp_path / "whole" / "trials.mcap")
    assert [(t.event.number, t.event.policy, t.event.fitness) for t in done.trials] == \
        [(t.event.number, t.event.policy, t.event.fitness) for t in whole.trials]
    assert done.trials[2].event.attempt == 2 and len(done.attempts) == 1
