"""Trial outcomes and the policy that decides what the run does with each.

Every attempt at a trial ends with one outcome:

- ``ok``: measured and plausible; the optimiser is told its fitness;
- ``invalid``: the robot toppled, the operator rejected it, or the gait was refused by the joint limits;
- ``link_fault``: the link to the robot failed and the robot's own recovery gave up;
- ``aborted``: a safety stop (the board's watchdog), or the trial was abandoned by a second Ctrl-C;
- ``suspect``: the exploit detector (:mod:`gaitlab.exploits`) found an implausible encoder trace.

The run-level ``outcomes`` section (:class:`gaitlab.settings.OutcomesConfig`) gives each
outcome but ``ok`` a rule: run the same policy again up to ``retries`` times (retries do not
count against the budget), then ``tell`` the fitness, ``penalise`` (tell the rule's penalty),
``drop`` (tell nothing) or ``stop`` the run cleanly so that ``gaitlab resume`` runs the trial
again. The decision is a pure function of the outcome and the trial's earlier attempts, so a
resumed run decides as the uninterrupted one did.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

OUTCOMES = ("ok", "invalid", "link_fault", "aborted", "suspect")
#: actions recorded with an attempt: the rule's ``then`` values and ``retry``
ACTIONS = ("tell", "penalise", "drop", "stop", "retry")


@dataclass(frozen=True)
class Decision:
    """What to do with one attempt: the action and the value told (None: nothing told)."""

    action: str
    told: float | None

    @property
    def final(self) -> bool:
        """The attempt closes its trial (recorded on ``/trial``); otherwise it is an ``/attempt``."""
        return self.action in ("tell", "penalise", "drop")


def decide(outcome: str, fitness: float, earlier: int, rules: Any, retry: bool = True) -> Decision:
    """The decision for an attempt with ``outcome`` after ``earlier`` attempts of the same outcome.

    ``retry=False`` skips the retries (a refused gait would be refused again).
    """
    if outcome == "ok":
        return Decision("tell", fitness)
    if outcome not in OUTCOMES:
        raise ValueError(f"unknown trial outcome {outcome!r}; outcomes are {', '.join(OUTCOMES)}")
    rule = getattr(rules, outcome)
    if retry and earlier < rule.retries:
        return Decision("retry", None)
    if rule.then == "tell":
        return Decision("tell", fitness)
    if rule.then == "penalise":
        return Decision("penalise", float(rule.penalty))
    return Decision(rule.then, None)


def told_value(record: Any) -> float | None:
    """What the optimiser was told for a recorded trial (records from before outcomes: its fitness)."""
    if record.told is not None:
        return float(record.told)
    return float(record.fitness) if record.action == "tell" else None
