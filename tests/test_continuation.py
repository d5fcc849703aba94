"""Where a resumed run goes on from: a pure function of the recorded events (no MCAP, no Hydra)."""

from __future__ import annotations

import pytest

from gaitlab.continuation import continuation
from gaitlab.errors import ConfigError, RecordError
from gaitlab.events import Action, Kind, Outcome, RetestOf, TrialEvent


def trial(number: int, attempt: int = 1, told: float | None = 1.0) -> TrialEvent:
    return TrialEvent(Kind.TRIAL, number, [0.5], attempt=attempt, action=Action.TELL, told=told)


def attempt(number: int, attempt: int = 1, outcome: Outcome = Outcome.INVALID) -> TrialEvent:
    return TrialEvent(Kind.ATTEMPT, number, [0.5], attempt=attempt, outcome=outcome, action=Action.RETRY)


def retest(number: int, after: int, repeat: int = 1) -> TrialEvent:
    return TrialEvent(Kind.RETEST, number, [0.5], retest=RetestOf("recommendation", after, repeat))


def test_a_clean_cut_tells_every_trial_and_keeps_everything():
    events = [trial(1), attempt(2), trial(2, 2), trial(3)]
    cont = continuation(events, budget=5, retest_every=0, finished=False)
    assert cont.told == [0, 2, 3] and cont.keep == [0, 1, 2, 3] and cont.earlier == []
    assert cont.trials == 3 and not cont.retest_first and cont.left_out == []


def test_the_attempts_of_the_trial_that_was_cut_off_count_towards_its_rule():
    events = [trial(1), attempt(2, 1), attempt(2, 2, Outcome.LINK_FAULT)]
    cont = continuation(events, budget=3, retest_every=0, finished=False)
    assert cont.told == [0] and cont.earlier == [1, 2] and cont.keep == [0, 1, 2]


def test_a_periodic_retest_block_that_may_have_been_cut_is_left_out_and_run_again_first():
    events = [trial(1), trial(2), retest(1, 2), retest(2, 2), trial(3), trial(4), retest(3, 4)]
    cont = continuation(events, budget=6, retest_every=2, finished=False)
    assert cont.keep == [0, 1, 2, 3, 4, 5]           # the block after trial 4 is not known to be whole
    assert cont.retests_kept == 2 and cont.retest_first
    assert cont.left_out == ["re-test 3 (retest, run again)"]


def test_a_finished_run_keeps_its_final_retests_when_it_is_extended():
    events = [trial(1), trial(2), retest(1, 2), retest(2, 2)]
    cont = continuation(events, budget=4, retest_every=0, finished=True)
    assert cont.keep == [0, 1, 2, 3] and cont.retests_kept == 2 and not cont.retest_first


def test_trials_out_of_order_are_refused():
    with pytest.raises(RecordError, match=r"holds trials \[1, 3\], not 1, 2, 3"):
        continuation([trial(1), trial(3)], budget=5, retest_every=0, finished=False)


def test_nothing_to_run_says_how_to_go_on():
    with pytest.raises(ConfigError, match=r"complete \(2 of 2 trials\).*budget=52"):
        continuation([trial(1), trial(2)], budget=2, retest_every=0, finished=True)
    with pytest.raises(ConfigError, match="more than budget=1; give budget=2"):
        continuation([trial(1), trial(2)], budget=1, retest_every=0, finished=False)
    # a finished run asked for fewer trials than it has: not "complete (2 of 1 trials)"
    with pytest.raises(ConfigError, match=r"already has 2 trials, more than budget=1; to go on, give a budget "
                                          r"above 2, e.g. budget=52"):
        continuation([trial(1), trial(2)], budget=1, retest_every=0, finished=True)
