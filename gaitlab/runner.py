"""The run: the only module that knows all four plugin kinds and the recorder.

    ask -> attempt (render, limit, robot, score, classify) -> decide -> record -> tell

Each trial is asked once and attempted until its outcome rule (:mod:`gaitlab.outcomes`) closes
it: every attempt is an event (:mod:`gaitlab.events`) made by the trial executor
(:mod:`gaitlab.trials`), recorded before the optimiser is told about it, and flushed before the
next attempt starts. The operator (:mod:`gaitlab.operator`) is asked before each attempt
whether the robot is ready and after it whether it stands. Re-tests (:class:`Retester`) run the
incumbents again, told nothing. A resumed run is the same loop started from a
:class:`~gaitlab.resume.Continuation`: the optimiser told the recorded trials first, each ask
checked against the recorded policy, then on as if it had never stopped.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import os
import platform
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import gaitlab
from gaitlab import priors
from gaitlab.composition import Choice, RunPlan, plan
from gaitlab.continuation import Continuation
from gaitlab.contracts import Fitness, Gait, Optimiser, Protocol, Recommendation, Robot, check_policy
from gaitlab.errors import (ConfigError, GaitlabError, LinkFaultError, PluginError, RecordedSettingError, RecordError,
                            RobotError)
from gaitlab.events import CLOSING, Action, Kind, Outcome, RetestOf, Stage, TrialEvent
from gaitlab.operator import Operator, Stop, Upcoming
from gaitlab.outcomes import decide
from gaitlab.recording import FORMAT, BestObserved, RecommendationMessage, Recorder, RetestSummary, read_record
from gaitlab.registry import Registry
from gaitlab.settings import RunConfig, check_retest
from gaitlab.summary import Retested, RunSummary, Status, best_told
from gaitlab.trials import LiveSamples, Measured, TrialExecutor

#: a resumed ask may differ from the recorded policy by float noise (a model fitted by another BLAS)
POLICY_TOLERANCE = 1e-9

Progress = Callable[[TrialEvent, Status], None]
#: told of the run as it starts (None) and of each attempt once it is recorded (the live view)
Watch = Callable[["Run", "Measured | None"], None]
#: told once the optimiser has been told a trial's value (the live view asks for its recommendation)
Told = Callable[["Run"], None]
LOG = logging.getLogger("gaitlab")


class _Stop(Exception):
    """End the run cleanly now (the operator quit, a signal, an outcome rule); it is resumable."""

    def __init__(self, stop: Stop):
        super().__init__(stop.why)
        self.stop = stop


class Plugins:
    """The four plugins of a plan, built, and how reasons name each.

    ``asks=False`` builds no optimiser: playing a recorded policy (``gaitlab play``, the report's
    walk and judge) asks for none, and an optimiser may need files the run read when it started
    (``ite``'s map, on another machine or moved since), which a play must not depend on."""

    def __init__(self, run_plan: RunPlan, asks: bool = True):
        choices = run_plan.choices
        self.gait: Gait[Any] = _build(choices["gait"], lambda c: c.info.cls(c.config))
        self._optimiser: Optimiser[Any] | None = None
        if asks:
            self._optimiser = _build(choices["optimiser"],
                                     lambda c: c.info.cls(self.gait.space, c.config, run_plan.seed))
        self.fitness: Fitness[Any] = _build(choices["fitness"], lambda c: c.info.cls(c.config))
        self.robot: Robot[Any] = _build(choices["robot"], lambda c: c.info.cls(c.config, run_plan.seed))
        self.names = {kind: choice.label for kind, choice in choices.items()}
        _check_joints(self.gait, self.robot, self.names)
        if self._optimiser is not None:
            _check_prior_fitness(self._optimiser, self.fitness, self.names)
            _check_prior_protocol(self._optimiser, run_plan.protocol, self.names)
            priors.warm_start(self._optimiser, run_plan.priors, self.names["optimiser"])

    @property
    def optimiser(self) -> Optimiser[Any]:
        if self._optimiser is None:
            raise RuntimeError("these plugins were built to play a policy (asks=False): they have no optimiser")
        return self._optimiser


def _build(choice: Choice, make: Callable[[Choice], Any]) -> Any:
    try:
        return make(choice)
    except GaitlabError:
        raise
    except Exception as exc:
        raise PluginError(f"{choice.label} could not be built: {type(exc).__name__}: {exc}") from None


def _check_joints(gait: Gait[Any], robot: Robot[Any], names: dict[str, str]) -> None:
    driven = tuple(robot.joints)
    extra = [j for j in gait.joints if driven and j not in driven]
    if extra:
        raise ConfigError(f"{names['gait']} drives {', '.join(extra)}, which {names['robot']} does not have "
                          f"(it drives {', '.join(driven)}); choose a gait for this robot")


def _check_prior_fitness(optimiser: Optimiser[Any], fitness: Fitness[Any], names: dict[str, str]) -> None:
    scored = optimiser.scored_with()
    if scored and scored != fitness.name:
        raise ConfigError(f"the prior of {names['optimiser']} was scored with fitness={scored}, but this run's fitness is "
                          f"{fitness.name} ({fitness.unit}): its values are in other units; run with "
                          f"fitness={scored}, or make the prior with fitness={fitness.name}")


def _check_prior_protocol(optimiser: Optimiser[Any], protocol: Protocol, names: dict[str, str]) -> None:
    theirs = optimiser.scored_under() or {}
    ours = dataclasses.asdict(protocol)
    differ = Protocol.differences(ours, theirs)
    if differ:
        given = " ".join(f"protocol.{k}={theirs[k]}" for k in differ)
        now = ", ".join(f"{k}={ours[k]}" for k in differ)
        raise ConfigError(f"the prior of {names['optimiser']} was measured with {given}, but this run has {now}: its "
                          f"values measure other trials; run with {given}, or make the prior (for ite: its map) "
                          f"with this run's protocol")


class Pace:
    """Wall time: per attempt so far in this process, and what is left within ``budget_minutes``."""

    def __init__(self, budget_minutes: float, attempt_limit: int | None = None):
        self.started = time.monotonic()
        self.limit_s = budget_minutes * 60.0
        #: a replay of a run that ran out of time: its time ran out after this many attempts
        self.attempt_limit = attempt_limit
        self.attempts = 0
        self.timed_out = False

    @property
    def elapsed_s(self) -> float:
        return time.monotonic() - self.started

    def per_attempt_s(self) -> float:
        return self.elapsed_s / max(self.attempts, 1)

    def eta_s(self, attempts_left: int) -> float:
        eta = self.per_attempt_s() * max(attempts_left, 0)
        return min(eta, max(0.0, self.limit_s - self.elapsed_s)) if self.limit_s else eta

    def out_of_time(self) -> bool:
        """No attempt may start that the pace so far says would end past the limit."""
        if self.attempt_limit is not None:   # a replay takes in moments what the logged run took minutes for
            self.timed_out = self.attempts >= self.attempt_limit
            return self.timed_out
        next_one = self.per_attempt_s() if self.attempts else 0.0
        self.timed_out = bool(self.limit_s) and self.elapsed_s + next_one > self.limit_s
        return self.timed_out


class Run:
    """One optimisation run (or ``gaitlab play``): the plugins, the recorder and the loop."""

    def __init__(self, run_plan: RunPlan, out_dir: Path, progress: Progress | None = None,
                 operator: Operator | None = None, label: str = "", watch: Watch | None = None,
                 samples: LiveSamples | None = None, told: Told | None = None, asks: bool = True):
        self.plan = run_plan
        self.watch, self.told = watch, (told or None)
        self.out_dir = Path(out_dir)
        self.progress = progress
        self.operator = operator or Operator()
        self.label = label
        self.plugins = Plugins(run_plan, asks)   # asks=False: a play, which needs no optimiser
        self.executor = TrialExecutor(self.plugins.gait, self.plugins.fitness, self.plugins.robot,
                                      run_plan.protocol, run_plan.settings, self.plugins.names)
        self.executor.live = _guarded(samples) if samples else None  # a hook may be false: nobody watches
        self._replayed_attempts = self._attempts_before_time_ran_out()
        self.pace = self._new_pace()
        self.trials: list[Measured] = []
        #: every event the record held when this process took the run over (a resume's: closed
        #: trials, their earlier attempts, kept re-tests), in the record's order; empty for a new run
        self.recorded: list[Measured] = []
        self.retester = Retester(self)
        #: attempts still to come, the one in progress included: a run's trials and re-tests,
        #: or (set by play) the repeats left
        self._attempts_left: Callable[[], int] = self._trials_left
        self._earlier: list[TrialEvent] = []  # attempts of the trial a resume starts with
        self.optimiser_stopped = ""  # why the optimiser ended the search before the budget ('' if it did not)

    def _new_pace(self) -> Pace:
        """The run's clock (a resume's starts when its loop does)."""
        return Pace(self.settings.budget_minutes, self._replayed_attempts)

    def _attempts_before_time_ran_out(self) -> int | None:
        """On a robot replaying a run that ran out of budget_minutes (the same limit), the attempts
        the logged run made: the replay's limit falls there, so it stops where the run did."""
        log = type(self.robot).replays(self.plan.choices["robot"].config) if self.settings.budget_minutes else ""
        if not (log and os.path.isfile(log)):
            return None
        logged = read_record(log)
        stopped = logged.recommendation.stopped if logged.recommendation else ""
        if stopped != f"budget_minutes={self.settings.budget_minutes:g} reached":
            return None
        return len([e for e in logged.events if e.event.kind is not Kind.PLAY])

    @property
    def settings(self) -> RunConfig:
        return self.plan.settings

    @property
    def robot(self) -> Robot[Any]:
        return self.plugins.robot

    @property
    def optimiser(self) -> Optimiser[Any]:
        return self.plugins.optimiser

    @property
    def gait(self) -> Gait[Any]:
        return self.plugins.gait

    @property
    def record_path(self) -> Path:
        return self.out_dir / self.plan.record

    # ------------------------------------------------------------------ the three ways in

    def execute(self) -> RunSummary:
        """Run the budget of trials, recording each; the record is finished however it ends."""
        check_retest(self.settings.retest)
        return self._go(lambda: Recorder(self.record_path, self.metadata()), retest_first=False)

    def resume(self, events: list[Any], cont: Continuation, reopen: Callable[[], Recorder],
               finished: bool = False) -> RunSummary:
        """Continue a run from its recorded ``events`` (each with its telemetry) as ``cont`` says:
        the optimiser is told the recorded trials (each ask checked), then the loop goes on in the
        record ``reopen()`` makes. ``finished``: the run had ended (its record holds the
        recommendation), so an optimiser that still says its search is done is refused."""
        check_retest(self.settings.retest)
        self.catch_up([events[i] for i in cont.told])
        if finished:
            self._refuse_a_search_still_finished()
        # the run's clock starts now: re-asking the recorded trials (a GP's fits, for bayes) is not
        # robot time, and within budget_minutes it could leave none for a new trial
        self.pace = self._new_pace()
        self._earlier = [events[i].event for i in cont.earlier]
        self.recorded = [Measured(events[i].event, events[i].telemetry) for i in cont.keep]
        self.retester.done = cont.retests_kept
        return self._go(reopen, cont.retest_first)

    def _refuse_a_search_still_finished(self) -> None:
        """A finished run that its optimiser's stopping rule ended, resumed with that rule still
        saying so, would stop again at once having done nothing: refused in a line naming the
        settings that turn the rule off (before the record is touched)."""
        trials = len(self.trials)
        if trials >= self.plan.budget or not self._optimiser_finished():
            return
        name = self.plugins.names["optimiser"]
        off = " ".join(f"optimiser.{key}={value}" for key, value in type(self.optimiser).stop_off.items())
        go_on = (f"`gaitlab resume {self.out_dir} {off} budget={self.plan.budget}` goes on with it off" if off else
                 f"turn it off (`gaitlab optimiser={self.plan.choices['optimiser'].info.name} --help` lists its "
                 f"settings) to go on")
        plural = "s" if trials != 1 else ""
        raise ConfigError(f"{self.out_dir}: the stopping rule of {name} ended the run after {trials} trial{plural} "
                          f"and still does ({self.optimiser_stopped}); {go_on}")

    def catch_up(self, closed: list[Any]) -> None:
        """Tell a fresh optimiser each recorded trial in order, as the run told it, checking each ask."""
        for recorded_event in closed:
            event = recorded_event.event
            recorded = np.asarray(event.policy, dtype=float)
            asked = self._ask()
            if asked.shape != recorded.shape or not np.allclose(asked, recorded, rtol=0.0, atol=POLICY_TOLERANCE):
                raise RecordError(_diverged(event.number, self.plugins.names["optimiser"], asked, recorded))
            if event.told is not None:
                self._tell(recorded, event.told)
            self.trials.append(Measured(event, recorded_event.telemetry))

    def play(self, policy: np.ndarray, repeats: int, note: dict[str, str]) -> list[Measured]:
        """Play one policy ``repeats`` times (no optimiser), recording each repetition."""
        played: list[Measured] = []
        self._attempts_left = lambda: repeats - len(played)
        # the metadata once connected, as a run's: the robot's facts (its calibrated limits) are its board's
        with self._session(lambda: Recorder(self.record_path, {**self.metadata(), "play": note})) as recorder:
            try:
                for number in range(1, repeats + 1):
                    measured = self._attempt(Kind.PLAY, number, 1, policy, f"repeat {number}/{repeats}")
                    self._record(recorder, measured)
                    played.append(measured)
                    if measured.interrupted:
                        raise KeyboardInterrupt
            except _Stop:
                pass
        return played

    # ------------------------------------------------------------------ the loop

    @contextlib.contextmanager
    def _session(self, open_record: Callable[[], Recorder]) -> Iterator[Recorder]:
        """The robot connected and at rest, and the record open; both closed however it ends."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.robot.connect()
        try:
            with open_record() as recorder:
                self._rest(0.0)
                self._watched(None)
                yield recorder
        finally:
            self.robot.close()

    def _go(self, open_record: Callable[[], Recorder], retest_first: bool) -> RunSummary:
        with self._session(open_record) as recorder:
            try:
                if retest_first:
                    self.retester.run(recorder)
                self._loop(recorder)
            except _Stop as stop:
                return self._summary(None, stop.stop)
            return self._finish(recorder)

    def _loop(self, recorder: Recorder) -> None:
        every, budget = self.settings.retest.every, self.plan.budget
        for number in range(len(self.trials) + 1, budget + 1):
            if self.pace.out_of_time() or self._optimiser_finished():
                return
            self.trials.append(self._trial(number, recorder))
            if every and number % every == 0 and number < budget:
                self.retester.run(recorder)

    def _optimiser_finished(self) -> bool:
        """Whether the optimiser says its search is done (``Optimiser.stop``); the reason is kept."""
        try:
            why = self.optimiser.stop()
        except Exception as exc:
            raise PluginError(f"{self.plugins.names['optimiser']} raised in stop(): {type(exc).__name__}: {exc}; "
                              f"every finished trial is in the record") from None
        self.optimiser_stopped = str(why or "")
        return bool(self.optimiser_stopped)

    def _trial(self, number: int, recorder: Recorder) -> Measured:
        """Ask once, then attempt until the outcome rule closes the trial."""
        policy = self._ask()
        earlier = [e for e in self._earlier if e.number == number]
        while True:
            attempt = len(earlier) + 1
            retry_after = f"{earlier[-1].outcome.value} ({earlier[-1].reason})" if earlier else ""
            measured = self._attempt(Kind.TRIAL, number, attempt, policy,
                                     f"trial {number}/{self.plan.budget}", retry_after)
            event = measured.event
            decision = decide(event.outcome, event.fitness, sum(e.outcome is event.outcome for e in earlier),
                              self.settings.outcomes)
            event.action, event.told = decision.action, decision.told
            if measured.interrupted:
                event.action, event.told = Action.STOP, None  # resume runs it again
            event.kind = Kind.TRIAL if event.action in CLOSING else Kind.ATTEMPT
            event.best_so_far = self._best_measured(event)
            self._record(recorder, measured)
            if measured.interrupted:
                raise KeyboardInterrupt
            if event.told is not None:
                self._tell(policy, event.told)
                self._watched_tell()
            if event.action is Action.STOP:
                raise _Stop(Stop(f"{event.label} ended {event.outcome.value} ({event.reason}) and "
                                 f"outcomes.{event.outcome.value}.then=stop", exit_code=2))
            if event.kind is Kind.TRIAL:
                return measured
            earlier.append(event)

    def _attempt(self, kind: Kind, number: int, attempt: int, policy: np.ndarray, label: str,
                 retry_after: str = "") -> Measured:
        """Wait for the operator, run one attempt, and let the operator reject it after."""
        if attempt > 1:
            label += f" attempt {attempt}"
        waited = 0.0
        if attempt == 1 or self.settings.console.confirm_retries:
            best = self._best_measured()   # nan until a trial is told as measured: the prompt says "best -"
            upcoming = Upcoming(label, best if math.isfinite(best) else None, self.eta_s(), retry_after,
                                self.robot.button)
            waited = self._timed(lambda: self.operator.ready(upcoming))
        if self.operator.stop is not None:
            raise _Stop(self.operator.stop)
        measured = self.executor.attempt(kind, number, attempt, policy)
        self.pace.attempts += 1
        measured.event.waited_s = waited
        if measured.interrupted:
            return measured
        verdict = self.operator.review(measured.event)
        if verdict.invalid is not None and measured.event.outcome is Outcome.OK:
            measured.event.outcome, measured.event.stage = Outcome.INVALID, Stage.OPERATOR
            measured.event.reason = f"operator: {verdict.invalid or 'marked invalid'}"
        measured.event.note = verdict.note
        return measured

    def _record(self, recorder: Recorder, measured: Measured) -> None:
        """Write the attempt, show it, and rest the robot before the next one."""
        if math.isnan(measured.event.best_so_far):
            measured.event.best_so_far = self._best_measured()
        recorder.write(measured.event, measured.telemetry)
        if self.progress:
            closed = measured.event.kind in (Kind.TRIAL, Kind.PLAY)  # not yet in trials/played
            self.progress(measured.event, self.status(finished_now=1 if closed else 0))
        self._watched(measured)
        if not measured.interrupted:
            self._rest(self.plan.protocol.rest_s)

    def _watched(self, measured: Measured | None) -> None:
        """Tell the watcher of the run's start (None) or of an attempt just recorded."""
        _notify(self.watch, measured.event.label if measured else "the run's start", self, measured)

    def _watched_tell(self) -> None:
        """Tell the watcher the optimiser learnt a value (it may ask for the recommendation)."""
        _notify(self.told, "the optimiser's recommendation", self)

    def _rest(self, seconds: float) -> None:
        try:
            self.robot.rest(seconds)
        except (LinkFaultError, RobotError) as exc:
            raise _Stop(Stop(f"the robot could not rest ({exc}); check it, then `gaitlab resume "
                             f"{self.out_dir}` continues", exit_code=2)) from None

    # ------------------------------------------------------------------ the optimiser

    def _ask(self) -> np.ndarray:
        name = self.plugins.names["optimiser"]
        try:
            asked = self.optimiser.ask()
        except GaitlabError:
            raise
        except Exception as exc:
            raise PluginError(f"{name} raised in ask(): {type(exc).__name__}: {exc}; every finished trial is in "
                              f"the record, and `gaitlab resume {self.out_dir}` continues once it is fixed") from None
        try:
            return check_policy(asked, self.gait.dimension)
        except GaitlabError as exc:
            raise PluginError(f"{name} asked a bad policy: {exc}; every finished trial is in the record") from None

    def _tell(self, policy: np.ndarray, value: float) -> None:
        try:
            self.optimiser.tell(policy, value)
        except GaitlabError:
            raise
        except Exception as exc:
            raise PluginError(f"{self.plugins.names['optimiser']} raised in tell(): {type(exc).__name__}: {exc}; "
                              f"the trial is in the record") from None

    def recommendation_now(self) -> tuple[Recommendation, dict[str, float]] | None:
        """The optimiser's pick so far and its policy in physical units (None before any tell).
        ``recommend()`` leaves the optimiser as it was (its contract), so asking changes no run."""
        if not self.optimiser.history:
            return None
        rec = self.optimiser.recommend()
        return rec, self.executor.physical(rec.policy)

    def _best_measured(self, closing: TrialEvent | None = None) -> float:
        """The best fitness told as measured so far (``closing``: the trial being closed too), as
        the summary's best single trial: a penalty told for a flagged trial is no trial's best."""
        events = [m.event for m in self.trials] + ([closing] if closing is not None else [])
        best = best_told(events)
        return best.fitness if best is not None else math.nan

    # ------------------------------------------------------------------ time

    def _timed(self, wait: Callable[[], None]) -> float:
        t0 = time.monotonic()
        wait()
        return time.monotonic() - t0

    def eta_s(self, finished_now: int = 0) -> float:
        """Time to the end: the attempts still to come at the pace so far, within budget_minutes
        (``finished_now``: attempts just finished that the count does not hold yet)."""
        return self.pace.eta_s(self._attempts_left() - finished_now)

    def _trials_left(self) -> int:
        """Trials and re-tests still to run: the budget's, each periodic re-test block's and the
        final block's, less the re-tests done (a block may re-test fewer policies than ``top``)."""
        retest, budget = self.settings.retest, self.plan.budget
        blocks = (len(range(retest.every, budget, retest.every)) if retest.every else 0) + 1
        retests = blocks * retest.top * retest.repeats if retest.top else 0
        return budget - len(self.trials) + max(retests - self.retester.done, 0)

    def status(self, finished_now: int = 0) -> Status:
        return Status(self.plan.budget, self.pace.elapsed_s, self.eta_s(finished_now), self.label)

    # ------------------------------------------------------------------ the end

    def _finish(self, recorder: Recorder) -> RunSummary:
        if not self.optimiser.history:
            raise RecordError(f"no trial of the run was told to the optimiser ({len(self.trials)} trials, all "
                              f"dropped); nothing to recommend: check the outcomes settings and the robot")
        retests: list[Retested] = []
        if not self.pace.timed_out and self.settings.retest.top:
            with contextlib.suppress(_Stop):  # a stop in the final re-test ends it; the run still finishes
                retests = self.retester.run(recorder)
        recommendation = self.optimiser.recommend()
        message = self._recommendation_message(recommendation, retests)
        recorder.write_recommendation(message)
        final = Recommendation(np.asarray(message.policy), message.estimate, message.basis)
        return self._summary(final, Stop(message.stopped) if message.stopped else None, retests)

    def _recommendation_message(self, rec: Recommendation, retests: list[Retested]) -> RecommendationMessage:
        best = best_told([m.event for m in self.trials])
        message = RecommendationMessage(
            policy=rec.policy.tolist(), physical=self.executor.physical(rec.policy), estimate=float(rec.estimate),
            basis=rec.basis, trials=len(self.trials),
            best_observed=BestObserved(best.number, best.fitness, best.policy) if best else None,
            retest=[RetestSummary(r.policy, r.source, r.values, r.mean, r.std, r.others) for r in retests])
        never = self._never_measured(rec.policy)
        if never and best is not None:   # e.g. a refused table told its penalty, above every measured value
            self._instead_of_pick(message, rec, best.policy, best.fitness,
                                  f"best measured trial, #{best.number}: the optimiser's pick was {never}, never measured")
        elif never:
            message.basis = f"{rec.basis}; {never}, never measured: no trial of the run was measured and told"
        winner = max((r for r in retests if r.values), key=lambda r: r.mean, default=None)
        if winner is not None:
            self._instead_of_pick(message, rec, winner.policy, winner.mean, f"re-tested: mean of {len(winner.values)} repeats")
        if self.pace.timed_out:
            message.stopped = f"budget_minutes={self.settings.budget_minutes:g} reached"
        elif self.optimiser_stopped:
            message.stopped = f"{self.plugins.names['optimiser']} finished: {self.optimiser_stopped}"
        return message

    def _instead_of_pick(self, message: RecommendationMessage, rec: Recommendation, policy: Any, estimate: float,
                         basis: str) -> None:
        """Recommend ``policy`` instead of the optimiser's pick ``rec``, which the message keeps
        beside it (the first replacement's: a later one replaces the recommendation only)."""
        message.optimiser_pick = message.optimiser_pick or {"policy": rec.policy.tolist(), "estimate": float(rec.estimate),
                                                            "basis": rec.basis}
        message.policy, message.estimate = policy, estimate
        message.physical = self.executor.physical(np.asarray(policy))
        message.basis = basis

    def _never_measured(self, policy: np.ndarray) -> str:
        """How the trials of ``policy`` went when none was measured and told as measured (''
        when one was, or when the optimiser picked a policy it never asked, as a model may)."""
        same = [m.event for m in self.trials if np.allclose(m.event.policy, policy, rtol=0.0, atol=1e-12)]
        if not same or any(e.action is Action.TELL and e.measured for e in same):
            return ""
        return " and ".join(sorted({f"{e.outcome.value} ({e.action.value})" for e in same}))

    def _summary(self, recommendation: Recommendation | None, stop: Stop | None,
                 retests: Sequence[Retested] = ()) -> RunSummary:
        units = {p.name: p.unit for p in self.gait.parameters}
        physical = self.executor.physical(recommendation.policy) if recommendation is not None else {}
        clipped = self.executor.clipped(recommendation.policy) if recommendation is not None else []
        return RunSummary(self.plan, self.trials, recommendation, physical, units, self.record_path,
                          self.pace.elapsed_s, stop, list(retests), self.pace.attempts, self.robot.summary(), clipped)

    # ------------------------------------------------------------------ the record's metadata

    def metadata(self) -> dict[str, dict[str, str]]:
        """The record's metadata records: versions, the resolved config, the plugins, gait and robot facts."""
        names = {kind: f"{c.info.name} ({c.info.distribution} {c.info.version})" for kind, c in self.plan.choices.items()}
        gait, robot = self.gait, self.robot
        motion = robot.motion()
        return {
            "gaitlab": {"version": gaitlab.__version__, "format": FORMAT, "python": platform.python_version(),
                        "samples": json.dumps(self._samples()),
                        "seed": str(self.plan.seed), "budget": str(self.plan.budget),
                        "protocol": json.dumps(dataclasses.asdict(self.plan.protocol))},
            "config": {"yaml": self.plan.config_yaml},
            "plugins": names,
            "gait": {"name": gait.name, "joints": json.dumps(list(gait.joints)),
                     "parameters": json.dumps([dataclasses.asdict(p) for p in gait.parameters]),
                     "angle_range": json.dumps(list(gait.angle_range()))},
            "robot": {**{k: str(v) for k, v in robot.describe().items()},
                      "gaitlab.simulator": json.dumps(robot.simulator),
                      "gaitlab.resolution_deg": json.dumps(robot.resolution_deg),
                      "gaitlab.joint_limits": json.dumps(robot.joint_limits()),
                      "gaitlab.motion": json.dumps(dataclasses.asdict(motion) if motion else None)},
            **({priors.PRIOR_METADATA: priors.metadata(self.plan.priors)} if self.plan.priors else {}),
        }


    def _samples(self) -> bool:
        """Whether the record gets per-sample topics for Foxglove (``foxglove.samples``)."""
        wanted = self.settings.foxglove.samples
        return wanted == "on" or (wanted == "auto" and not self.robot.simulator)


class Retester:
    """Incumbent re-tests: the ``top`` best policies (the optimiser's pick first) run ``repeats``
    times each, recorded on ``/retest`` and never told."""

    def __init__(self, owner: Run):
        self.owner = owner
        self.done = 0      # re-tests run (or kept from the record): the next is number done + 1

    def run(self, recorder: Recorder) -> list[Retested]:
        """Re-test the current incumbents; their repeats' fitness, by policy."""
        owner = self.owner
        picked = self.candidates(owner.settings.retest.top)
        for candidate in picked:
            for repeat in range(1, owner.settings.retest.repeats + 1):
                if owner.pace.out_of_time():   # budget_minutes holds for re-tests too
                    return picked
                self.done += 1
                measured = owner._attempt(Kind.RETEST, self.done, 1, np.asarray(candidate.policy),
                                          f"re-test {self.done}")
                event = measured.event
                event.retest = RetestOf(candidate.source, len(owner.trials), repeat)
                stops = decide(event.outcome, event.fitness, 0, owner.settings.outcomes).action is Action.STOP
                event.action = Action.STOP if stops or measured.interrupted else Action.NONE
                owner._record(recorder, measured)
                if measured.interrupted:
                    raise KeyboardInterrupt
                if stops:
                    raise _Stop(Stop(f"{event.label} ended {event.outcome.value} ({event.reason}) and "
                                     f"outcomes.{event.outcome.value}.then=stop", exit_code=2))
                if measured.event.outcome is Outcome.OK:
                    candidate.values.append(measured.event.fitness)
                else:
                    candidate.others += 1
        return picked

    def candidates(self, top: int) -> list[Retested]:
        """The optimiser's pick, then the best distinct ok trials, ``top`` in all."""
        run = self.owner
        picked: list[Retested] = []
        if run.optimiser.history:
            picked.append(Retested(run.optimiser.recommend().policy.tolist(), "recommendation"))
        ok = [m.event for m in run.trials if m.event.outcome is Outcome.OK and m.event.measured]
        for event in sorted(ok, key=lambda e: -e.fitness):
            if len(picked) >= top:
                break
            if all(not np.allclose(event.policy, p.policy) for p in picked):
                picked.append(Retested(list(event.policy), f"trial {event.number}"))
        return picked[:top]


def _notify(hook: Callable[..., None] | None, what: str, *args: Any) -> None:
    """Call a live-view hook, if any; one that fails is logged (naming ``what``) and the run goes on."""
    if hook is None:
        return
    try:
        hook(*args)
    except Exception:
        LOG.exception("the live view failed on %s; the run goes on", what)


def _guarded(samples: LiveSamples) -> LiveSamples:
    """The live sample hook, never raising into the robot's trial: a failure is logged once a trial."""
    failed: set[int] = set()

    def guarded(event: TrialEvent, t: np.ndarray, counts: np.ndarray) -> None:
        try:
            samples(event, t, counts)
        except Exception:
            if id(event) not in failed:
                failed.add(id(event))
                LOG.exception("the live view failed on %s's samples; the trial goes on", event.label)

    return guarded


def _diverged(number: int, name: str, asked: np.ndarray, recorded: np.ndarray) -> str:
    return (f"cannot resume: at trial {number} the {name} asks {np.round(asked, 4).tolist()} but the record has "
            f"{np.round(recorded, 4).tolist()}; the record was made by another config, seed or optimiser version, "
            f"so start a new run")


def run(cfg: Any, registry: Registry, out_dir: Path, progress: Progress | None = None,
        operator: Callable[[RunPlan], Operator] | None = None, label: str = "",
        watch: Watch | None = None, samples: LiveSamples | None = None, told: Told | None = None) -> RunSummary:
    """Plan and execute a run from a composed config (``operator`` makes its operator from the plan,
    ``watch`` is told of each recorded attempt, ``samples`` of its encoder samples as they come,
    ``told`` of each value the optimiser learns)."""
    run_plan = plan(cfg, registry)
    robot = run_plan.choices["robot"]
    with recorded_settings(bool(robot.info.cls.replays(robot.config))):
        worker = Run(run_plan, out_dir, progress, operator(run_plan) if operator else None, label, watch,
                     samples, told)
    return worker.execute()


@contextlib.contextmanager
def recorded_settings(recorded: bool = True) -> Iterator[None]:
    """Plugins built here from a run's recorded settings (a resume's, a replay's): a setting that
    asks a file for more than it now holds says the file changed since, not to change the setting."""
    try:
        yield
    except RecordedSettingError as exc:
        if not recorded:
            raise
        raise exc.as_recorded() from None
