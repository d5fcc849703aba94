"""What the run does with each attempt's outcome: a pure function of the outcome and the rules.

Every attempt ends with an :class:`~gaitlab.events.Outcome`. The run-level ``outcomes`` section
(:class:`gaitlab.settings.OutcomesConfig`) gives each outcome but ``ok`` a rule: run the same
policy again up to ``retries`` times (retries do not count against the budget), then ``tell``
the fitness, ``penalise`` (tell the rule's penalty), ``drop`` (tell nothing) or ``stop`` the run
cleanly so that ``gaitlab resume`` runs the trial again. A ``refused`` attempt is never retried
(the same table would be refused again), and only a measured fitness can be told: an attempt
with nothing measured whose rule says ``tell`` is dropped. The decision depends only on the
outcome and the trial's earlier attempts, so a resumed run decides as the uninterrupted one did.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from gaitlab.events import CLOSING, Action, Outcome

#: outcomes whose attempt is never run again whatever the rule says
NOT_RETRIED = (Outcome.REFUSED,)


@dataclass(frozen=True)
class Decision:
    """What to do with one attempt: the action and the value told (None: nothing told)."""

    action: Action
    told: float | None

    @property
    def closes(self) -> bool:
        """The attempt closes its trial (recorded as ``kind=trial``); otherwise it is an ``attempt``."""
        return self.action in CLOSING


def decide(outcome: Outcome, fitness: float, earlier: int, rules: Any) -> Decision:
    """The decision for an attempt with ``outcome`` after ``earlier`` attempts of the same outcome."""
    if outcome is Outcome.OK:
        return Decision(Action.TELL, fitness)
    rule = rules_for(rules, outcome)
    if outcome not in NOT_RETRIED and earlier < rule.retries:
        return Decision(Action.RETRY, None)
    then = Action(rule.then)
    if then is Action.TELL:
        return Decision(Action.TELL, fitness) if math.isfinite(fitness) else Decision(Action.DROP, None)
    if then is Action.PENALISE:
        return Decision(Action.PENALISE, float(rule.penalty))
    return Decision(then, None)


def rules_for(rules: Any, outcome: Outcome) -> Any:
    """The rule for ``outcome`` in an ``outcomes`` settings object."""
    return getattr(rules, outcome.value)
