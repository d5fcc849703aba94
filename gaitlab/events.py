"""The trial event: one type for everything a run does with the robot.

An event is one attempt at playing a policy: a trial of the optimisation (``trial``, the attempt
that closed it; ``attempt``, an earlier one that its outcome rule ran again), a re-test of an
incumbent (``retest``) or a repetition of ``gaitlab play`` (``play``). It is made by the trial
executor (:mod:`gaitlab.trials`) from what the robot measured, decided on by the run
(:mod:`gaitlab.outcomes`), written by the recorder and read back by the reader
(:mod:`gaitlab.recording`); resume (:mod:`gaitlab.resume`) is a function of the events read.
The record's JSON Schema for these messages is generated from this class.

Numbers are for people and the same everywhere: ``number`` 1 is the first trial of the run (the
live line says ``trial 1/100``, ``gaitlab play --trial 1`` plays it, figures start at 1), the
first re-test or the first repetition. ``robot_index`` is what the robot was given as its
``trial_index`` (its per-trial randomness), recorded so a replay can answer from the same trial.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

from gaitlab.schema import doc


class Kind(str, enum.Enum):
    """What an event was run for."""

    TRIAL = "trial"       # the attempt that closed a trial of the budget
    ATTEMPT = "attempt"   # an earlier attempt of a trial, run again by its outcome rule (or cut off)
    RETEST = "retest"     # a re-run of an incumbent policy, never told to the optimiser
    PLAY = "play"         # a repetition of ``gaitlab play``


class Outcome(str, enum.Enum):
    """How an attempt went; each outcome but ``ok`` has a rule in the run's ``outcomes`` settings."""

    OK = "ok"                   # measured and plausible
    INVALID = "invalid"         # the operator marked it (or the robot said so)
    TOPPLED = "toppled"         # the robot fell over (reported by the robot)
    REFUSED = "refused"         # not played: the table broke the robot's joint limits, or the robot refused it
    LINK_FAULT = "link_fault"   # the link to the robot failed and the robot's recovery gave up
    ABORTED = "aborted"         # a safety stop, or abandoned by a second Ctrl-C
    SUSPECT = "suspect"         # the exploit detector found an encoder trace the legs cannot make
    FAULT = "fault"             # a plugin misbehaved (NaN fitness, a malformed table, an exception)


class Action(str, enum.Enum):
    """What the run did with an attempt."""

    TELL = "tell"           # told the optimiser the measured fitness
    PENALISE = "penalise"   # told the optimiser the rule's penalty
    DROP = "drop"           # told nothing; the trial counts against the budget
    RETRY = "retry"         # ran the same policy again
    STOP = "stop"           # stopped the run; ``gaitlab resume`` runs the trial again
    NONE = "none"           # nothing to decide: a re-test or a repetition of play


#: the actions that close a trial (its event is ``kind=trial``)
CLOSING = (Action.TELL, Action.PENALISE, Action.DROP)


class Stage(str, enum.Enum):
    """Where in the attempt its outcome was decided."""

    MEASURED = "measured"     # played and scored; the outcome is ok or the detector's
    RENDER = "render"         # the gait rendered its table
    LIMITS = "limits"         # the table was checked against the robot's joint limits
    ROBOT = "robot"           # the robot played it
    FITNESS = "fitness"       # the fitness scored the telemetry
    DETECTOR = "detector"     # the exploit detector checked the encoder trace
    OPERATOR = "operator"     # the person at the robot reviewed it
    INTERRUPT = "interrupt"   # Ctrl-C (or a signal) abandoned it


@dataclass
class RetestOf:
    """Where a re-tested policy came from and when it was re-tested."""

    source: str = doc("'recommendation' or 'trial N'")
    after: int = doc("trials finished when the re-test ran")
    repeat: int = doc("repeat of this policy in this re-test, from 1")


@dataclass
class TrialEvent:
    """One attempt at playing a policy on the robot: what was played, what happened, what was decided."""

    kind: Kind = doc("trial, attempt, retest or play")
    number: int = doc("trial number in the run from 1 (re-test or repetition number for those kinds)")
    policy: list[float] = doc("the policy in the unit cube")
    attempt: int = doc("attempt of this trial, from 1", default=1)
    gait: str = doc("the gait that rendered the policy", default="")
    physical: dict[str, float] = doc("parameter name -> value in its unit", default_factory=dict)
    outcome: Outcome = doc("how it went", default=Outcome.OK)
    stage: Stage = doc("where the outcome was decided", default=Stage.MEASURED)
    reason: str = doc("why the outcome is not ok (which plugin, joint, check...)", default="")
    action: Action = doc("what the run did with it", default=Action.NONE)
    fitness: float = doc("the measured fitness (null: not measured)", default=math.nan)
    terms: dict[str, float] = doc("the terms the fitness was built from", default_factory=dict)
    told: float | None = doc("the value the optimiser was told (null: nothing told)", default=None)
    best_so_far: float = doc("best fitness told as measured up to and including this event; a penalty "
                             "is never a best (null: none yet)", default=math.nan)
    note: str = doc("the operator's note", default="")
    flags: list[str] = doc("findings, e.g. 'suspect: wheel turned without a push'", default_factory=list)
    retest: RetestOf | None = doc("re-tests only", default=None)
    robot_index: int = doc("the trial_index the robot was given (its per-trial randomness)", default=0)
    started_at: float = doc("Unix time the attempt started, s", default=0.0)
    duration_s: float = doc("wall time of the attempt, s", default=0.0)
    waited_s: float = doc("wall time spent waiting for the operator before it, s", default=0.0)
    robot_s: float = doc("robot time the attempt covered (0: the robot did not move), s", default=0.0)
    final_counts: list[int] = doc("left and right encoder counts at the end", default_factory=list)
    faults: list[dict[str, Any]] = doc("link faults the robot recovered from during the attempt",
                                       default_factory=list)
    info: dict[str, Any] = doc("the robot's facts about the attempt (drawn noise, firmware...)",
                               default_factory=dict)

    @property
    def measured(self) -> bool:
        """Whether the robot played it and the fitness scored it."""
        return not math.isnan(self.fitness)

    @property
    def label(self) -> str:
        """How people see it: ``trial 7``, ``trial 7 attempt 2``, ``re-test 3``, ``repeat 2``."""
        name = {Kind.RETEST: "re-test", Kind.PLAY: "repeat"}.get(self.kind, "trial")
        return f"{name} {self.number}" + (f" attempt {self.attempt}" if self.attempt > 1 else "")

    @property
    def flagged(self) -> bool:
        return self.outcome is not Outcome.OK


#: the event kinds that are part of the optimisation (told, or counted towards a trial's rule)
OPTIMISATION = (Kind.TRIAL, Kind.ATTEMPT)
#: a re-test's robot index starts here, so its per-trial randomness never repeats a trial's
RETEST_ROBOT_INDEX = 1_000_000


def robot_index(kind: Kind, number: int) -> int:
    """The ``trial_index`` a robot is given for the event ``number`` of ``kind``."""
    base = RETEST_ROBOT_INDEX if kind is Kind.RETEST else 0
    return base + number - 1
