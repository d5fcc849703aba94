"""Records of the first format, read as events.

Format 1 (gaitlab 0.1 before the trial event) wrote ``TrialRecord`` messages on ``/trial``,
``/attempt`` and ``/retest``: trials numbered from 0, re-tests numbered from 1,000,000, a
``gaitlab play`` repetition marked by ``action: play``, a refused table as ``invalid`` with a
reason starting ``refused``, NaN as null. They are converted here so every later step sees
the one event type; nothing else reads format 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from gaitlab.events import RETEST_ROBOT_INDEX, Action, Kind, Outcome, RetestOf, Stage, TrialEvent
from gaitlab.recording.messages import BestObserved, RecommendationMessage, RetestSummary
from gaitlab.schema import DecodeError, decode

TOPICS = ("/trial", "/attempt", "/retest")
#: the first format's exploit settings, of the rule-based check the model-based detector replaced
OLD_EXPLOIT_SETTINGS = ("window_s", "coast_s", "slack_m", "push_factor")


def config_yaml(text: str) -> str:
    """A first-format record's config in today's settings: the old detector's settings left out
    (a resume, a replay and a report rebuild the run from it; the detector is today's). The text
    is edited line by line, as written (``exploits:`` then its two-space indented settings), so
    nothing in it is parsed here."""
    kept, inside = [], False
    for line in text.splitlines(keepends=True):
        if line and not line[0].isspace():
            inside = line.rstrip() == "exploits:"
        elif inside and line.strip().partition(":")[0] in OLD_EXPLOIT_SETTINGS and line.startswith("  ") \
                and not line.startswith("   "):
            continue
        kept.append(line)
    return "".join(kept)


def event(topic: str, message: Any) -> TrialEvent:
    """A format-1 trial message as an event."""
    old = decode(_OldTrial, message, f"the {topic} message")
    kind = {"/attempt": Kind.ATTEMPT, "/retest": Kind.RETEST}.get(topic, Kind.TRIAL)
    if old.action == "play":
        kind = Kind.PLAY
    number = old.index - RETEST_ROBOT_INDEX + 1 if kind is Kind.RETEST else old.index + 1
    outcome, stage = _outcome(old.outcome, old.reason)
    told = old.told
    if told is None and old.action == "tell" and math.isfinite(old.fitness):
        told = old.fitness  # written before outcome rules: every trial was told its fitness
    return TrialEvent(
        kind=kind, number=number, policy=old.policy, attempt=old.attempt, gait=old.gait, physical=old.physical,
        outcome=outcome, stage=stage, reason=old.reason, action=_action(old.action), fitness=old.fitness,
        terms=old.terms, told=told, best_so_far=old.best_so_far, note=old.note, flags=old.flags,
        retest=_retest(old.retest) if kind is Kind.RETEST else None, robot_index=old.index,
        started_at=old.started_at, duration_s=old.duration_s, robot_s=old.simulated_s,
        final_counts=old.final_counts, faults=list(old.info.get("link_faults", []) or []), info=old.info)


def recommendation(message: Any) -> RecommendationMessage:
    """A format-1 recommendation: best_observed by index, re-tests of 'trial K' from 0."""
    if not isinstance(message, dict):
        raise DecodeError("the recommendation is not an object")
    best = message.get("best_observed") or None
    retest = [RetestSummary(r.get("policy", []), _source(r.get("source", "")), list(r.get("values", [])),
                            _number(r.get("mean")), _number(r.get("std")), int(r.get("other_outcomes", 0)))
              for r in message.get("retest", [])]
    return RecommendationMessage(
        policy=list(message["policy"]), physical=dict(message.get("physical", {})),
        estimate=_number(message.get("estimate")), basis=str(message.get("basis", "")),
        trials=int(message.get("trials", 0)),
        best_observed=BestObserved(int(best["index"]) + 1, _number(best.get("fitness")), list(best["policy"]))
        if best else None,
        optimiser_pick=message.get("optimiser_pick"), retest=retest, stopped=str(message.get("stopped", "")))


def _outcome(outcome: str, reason: str) -> tuple[Outcome, Stage]:
    if outcome == "invalid" and reason.startswith("refused"):
        return Outcome.REFUSED, Stage.LIMITS
    try:
        value = Outcome(outcome)
    except ValueError:
        raise DecodeError(f"outcome {outcome!r} is not one gaitlab writes") from None
    stage = {Outcome.SUSPECT: Stage.DETECTOR, Outcome.LINK_FAULT: Stage.ROBOT,
             Outcome.INVALID: Stage.OPERATOR}.get(value, Stage.MEASURED)
    return value, (Stage.INTERRUPT if value is Outcome.ABORTED and "Ctrl-C" in reason else stage)


def _action(action: str) -> Action:
    if action in ("retest", "play"):
        return Action.NONE
    try:
        return Action(action)
    except ValueError:
        raise DecodeError(f"action {action!r} is not one gaitlab writes") from None


def _retest(retest: dict[str, Any]) -> RetestOf:
    return RetestOf(_source(str(retest.get("of", ""))), int(retest.get("after", 0)), int(retest.get("repeat", 1)))


def _source(source: str) -> str:
    """'trial K' counted from 0 becomes 'trial K+1'."""
    head, _, tail = source.partition(" ")
    return f"trial {int(tail) + 1}" if head == "trial" and tail.isdigit() else source


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)


@dataclass
class _OldTrial:
    """The fields of a format-1 trial message, with their types (for a checked decode)."""

    index: int
    policy: list[float]
    fitness: float
    outcome: str = "ok"
    physical: dict[str, float] = field(default_factory=dict)
    gait: str = ""
    terms: dict[str, float] = field(default_factory=dict)
    reason: str = ""
    attempt: int = 1
    action: str = "tell"
    told: float | None = None
    note: str = ""
    flags: list[str] = field(default_factory=list)
    retest: dict[str, Any] = field(default_factory=dict)
    best_so_far: float = math.nan
    started_at: float = 0.0
    duration_s: float = 0.0
    simulated_s: float = 0.0
    final_counts: list[int] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
