"""Where a cut-off run goes on from: a pure function of its recorded events.

A run stopped by Ctrl-C, a signal, a crash, SIGKILL or a power cut has a record of events (see
:mod:`gaitlab.events`). :func:`continuation` says, from those events alone, what a resumed run
tells its fresh optimiser, what the continued record keeps and what is run again:

- the closed trials (``kind=trial``) must be trials 1..k in order; the optimiser is told each
  one's ``told`` value (nothing for a dropped trial), after checking the ask is its policy;
- attempts of trials 1..k are kept as history; those of trial k+1 (cut off between its
  attempts) are kept too and count towards its outcome rule;
- re-tests are kept when the block they belong to is known to be whole: every re-test of a
  finished run, and those made after fewer than k trials otherwise. A periodic re-test block
  due after trial k that the stop may have cut off is left out and run again whole first, with
  the same numbers (so a simulator gives the same noise) as the uninterrupted run.

Nothing here reads a file or builds a plugin, so it is tested on lists of events.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from gaitlab.errors import ConfigError, RecordError
from gaitlab.events import Kind, TrialEvent


@dataclass
class Continuation:
    """What a resumed run takes from its record (indices into the record's events, in order)."""

    told: list[int]                 # the closed trials 1..k, told again in this order
    keep: list[int]                 # every event the continued record keeps
    earlier: list[int]              # the attempts of trial k+1, which count towards its rule
    retests_kept: int               # the next re-test is number retests_kept + 1
    retest_first: bool              # a periodic re-test block is run again before trial k+1
    left_out: list[str] = field(default_factory=list)  # what is not kept, and why

    @property
    def trials(self) -> int:
        return len(self.told)


def continuation(events: list[TrialEvent], budget: int, retest_every: int, finished: bool) -> Continuation:
    """The continuation of a run whose record holds ``events`` (all kinds, in record order).

    ``finished``: the record holds the run's recommendation (it ran to its end). Raises
    RecordError when the trials are not 1..k in order, ConfigError when there is nothing to run.
    """
    told = [i for i, e in enumerate(events) if e.kind is Kind.TRIAL]
    numbers = [events[i].number for i in told]
    if numbers != list(range(1, len(numbers) + 1)):
        raise RecordError(f"the record holds trials {numbers[:10]}{'...' if len(numbers) > 10 else ''}, not "
                          f"1, 2, 3, ... in order, so it cannot be resumed")
    k = len(told)
    _check_budget(k, budget, finished)
    complete_upto = k if finished else k - 1
    keep, earlier, left_out, retests = [], [], [], 0
    for i, event in enumerate(events):
        if event.kind is Kind.TRIAL:
            keep.append(i)
        elif event.kind is Kind.ATTEMPT and event.number <= k + 1:
            keep.append(i)
            if event.number == k + 1:
                earlier.append(i)
        elif event.kind is Kind.RETEST and event.retest is not None and event.retest.after <= complete_upto:
            keep.append(i)
            retests += 1
        else:
            left_out.append(f"{event.label} ({event.kind.value}, run again)")
    retest_first = bool(retest_every) and complete_upto < k < budget and k % retest_every == 0
    return Continuation(told, keep, earlier, retests, retest_first, left_out)


def _check_budget(trials: int, budget: int, finished: bool) -> None:
    if trials > budget:
        go_on = (f"to go on, give a budget above {trials}, e.g. budget={trials + 50}" if finished
                 else f"give budget={trials} or more")
        raise ConfigError(f"the run already has {trials} trials, more than budget={budget}; {go_on}")
    if trials >= budget and finished:
        raise ConfigError(f"the run is complete ({trials} of {budget} trials); to go on, give a larger budget, "
                          f"e.g. budget={trials + 50}")
