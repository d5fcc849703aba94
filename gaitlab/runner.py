"""The trial runner: the only module that knows all four plugin kinds and the recorder.

    ask -> render the joint table -> run the trial -> score -> record -> tell

A trial is recorded before the optimiser is told about it, so a trial the optimiser rejects is
still on disk; every finished trial is flushed before the next one starts.

A resumed run first tells a fresh optimiser (same config, same seed) every finished trial of
its record in order, checking that each ask is the policy the record holds; ask/tell is all
there is to an optimiser's state, so it then asks what the uninterrupted run would have asked.

Each trial is asked once and then attempted until its outcome policy (:mod:`gaitlab.outcomes`)
closes it: a retried attempt is recorded on ``/attempt`` and runs the same policy again
without a new ask; the closing attempt is the ``/trial`` message and the optimiser is told
its fitness, a penalty, or nothing (dropped). Replaying a record asks once per trial and tells
what the record says was told, so resume stays exact under every policy. An operator
(:mod:`gaitlab.operator`) is asked before each attempt whether the robot is ready and after it
whether the trial was valid.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import platform
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import orjson
from omegaconf import DictConfig, OmegaConf

import gaitlab
from gaitlab import exploits, outcomes
from gaitlab.contracts import (Fitness, Gait, JointTable, Optimiser, Protocol, Recommendation, Robot, Score,
                               Telemetry)
from gaitlab.errors import ConfigError, LinkFaultError, RecordError
from gaitlab.operator import Operator
from gaitlab.recording import Record, RecordedTrial, TrialRecord, TrialRecorder
from gaitlab.registry import KINDS, PluginInfo, Registry
from gaitlab.settings import RunConfig, check_config, check_run_config

#: a resumed ask may differ from the recorded policy by float noise (a model fitted by another BLAS)
POLICY_TOLERANCE = 1e-9
#: re-test runs are numbered from here, so their robot noise never repeats a trial's
RETEST_BASE = 1_000_000


@dataclass(frozen=True)
class Choice:
    """A plugin chosen by a config: the registered class and its checked settings."""

    info: PluginInfo
    config: Any


@dataclass
class RunPlan:
    """A composed config turned into plugin choices and run settings, all checked."""

    choices: dict[str, Choice]
    protocol: Protocol
    budget: int
    seed: int
    record: str
    live: bool
    config_yaml: str
    settings: RunConfig = dataclasses.field(default_factory=RunConfig)


@dataclass
class TrialResult:
    """One finished trial as the runner saw it."""

    record: TrialRecord
    telemetry: Telemetry
    score: Score


@dataclass
class Retested:
    """One re-tested policy: where it came from and the fitness of each ``ok`` repeat."""

    policy: list[float]
    source: str
    values: list[float]
    others: int = 0  # repeats with another outcome (not counted)

    @property
    def mean(self) -> float:
        return float(np.mean(self.values)) if self.values else float("nan")

    @property
    def std(self) -> float:
        return float(np.std(self.values, ddof=1)) if len(self.values) > 1 else 0.0


@dataclass
class RunSummary:
    """What a run reports: finished, or stopped (``stopped`` says why; ``gaitlab resume`` goes on)."""

    plan: RunPlan
    results: list[TrialResult]
    recommendation: Recommendation | None
    physical: dict[str, float]
    units: dict[str, str]
    record_path: Path
    elapsed_s: float
    stopped: str = ""
    retests: list[Retested] = dataclasses.field(default_factory=list)
    attempts: int = 0  # every attempt of this session, retries and re-tests included

    @property
    def best_observed(self) -> TrialResult:
        """The best trial the optimiser was told as measured (an ok trial, not a penalty)."""
        told = [r for r in self.results if r.record.outcome == "ok"] or self.results
        return max(told, key=lambda r: r.score.value)

    @property
    def flagged(self) -> list[TrialRecord]:
        """Trials closed with an outcome other than ok (suspect ones first)."""
        records = [r.record for r in self.results if r.record.outcome != "ok"]
        return sorted(records, key=lambda r: (r.outcome != "suspect", r.index))


# ----------------------------------------------------------------------------- planning


def plan(cfg: DictConfig, registry: Registry) -> RunPlan:
    """Check a composed config: every plugin exists and every value is in range."""
    choices = {kind: _choose(kind, cfg[kind], registry) for kind in KINDS}
    run = OmegaConf.to_object(cfg)
    check_run_config(run)
    protocol = Protocol(**dataclasses.asdict(run.protocol))
    return RunPlan(choices, protocol, run.budget, run.seed, run.record, run.live,
                   OmegaConf.to_yaml(cfg, resolve=True), run)


def _choose(kind: str, node: Any, registry: Registry) -> Choice:
    if not isinstance(node, DictConfig) or "name" not in node:
        raise ConfigError(f"no {kind} chosen; add {kind}=NAME (`gaitlab plugins` lists them)")
    info = registry.get(kind, node.name)
    config = OmegaConf.to_object(node)
    if not isinstance(config, info.cls.Config):
        raise ConfigError(f"{kind}={node.name} has no typed settings; its plugin's Config was not registered")
    check_config(config, kind)
    return Choice(info, config)


# ----------------------------------------------------------------------------- running


class _Stop(Exception):
    """Stop the run cleanly before the next attempt (the operator quit, Ctrl-C, a stop rule)."""


class Run:
    """One optimisation run: the plugins, the recorder and the loop over trials."""

    def __init__(self, run_plan: RunPlan, out_dir: Path, progress: Callable[[Run, TrialResult], None] | None = None,
                 operator: Operator | None = None):
        self.plan = run_plan
        self.out_dir = Path(out_dir)
        self.progress = progress
        self.operator = operator or Operator()
        choices = run_plan.choices
        self.gait: Gait = choices["gait"].info.cls(choices["gait"].config)
        self.optimiser: Optimiser = choices["optimiser"].info.cls(self.gait.space, choices["optimiser"].config,
                                                                  run_plan.seed)
        self.fitness: Fitness = choices["fitness"].info.cls(choices["fitness"].config)
        self.robot: Robot = choices["robot"].info.cls(choices["robot"].config, run_plan.seed)
        self.motion = self.robot.motion()
        self.results: list[TrialResult] = []
        self.resumed = 0  # trials taken from the record when the run was resumed
        self.started = time.monotonic()
        self.waited_s = 0.0  # spent waiting for the operator
        self.attempts = 0  # attempts run by this process (retries and re-tests included)
        self._earlier: list[RecordedTrial] = []  # retried attempts of the trial a resume starts with
        self._retests_done = 0
        self._retest_first = False  # a resume whose periodic re-test was cut off runs it first
        self._timed_out = False

    @property
    def settings(self) -> RunConfig:
        return self.plan.settings

    @property
    def record_path(self) -> Path:
        return self.out_dir / self.plan.record

    def execute(self) -> RunSummary:
        """Run the budget of trials, recording each; the record is finished even on error."""
        return self._execute(lambda: TrialRecorder(self.record_path, self._metadata()))

    def resume(self, record: Record, note: dict[str, str]) -> RunSummary:
        """Continue a cut-off run: tell the optimiser the record's trials, then run to the budget.

        The asks are checked before the robot or the record is touched, so a record that this
        config and seed did not make is left as it was.
        """
        done = record.trials
        self.catch_up(done)
        self._earlier = record.attempts_of(len(done))
        # A re-test block made after the last finished trial of a run that did not finish may
        # have been cut off: it is left out of the continued record and run again whole, with
        # the same robot noise numbers, so the record reads as the uninterrupted run's.
        upto = len(done) if record.recommendation is not None else len(done) - 1
        every = self.settings.retest.every
        self._retest_first = bool(every) and upto < len(done) < self.plan.budget and len(done) % every == 0

        def reopen() -> TrialRecorder:
            recorder = TrialRecorder.continuing(self.record_path, len(done), note, upto)
            self._retests_done = recorder.retests_kept   # numbered on from the re-tests the copy kept
            return recorder

        return self._execute(reopen)

    def catch_up(self, done: list[RecordedTrial]) -> None:
        """Tell the optimiser each finished trial in order, as the run told it, checking each ask."""
        for trial in done:
            recorded = np.asarray(trial.record.policy, dtype=float)
            asked = self.optimiser.ask()
            if asked.shape != recorded.shape or not np.allclose(asked, recorded, rtol=0.0, atol=POLICY_TOLERANCE):
                raise RecordError(_diverged(trial.record.index, self.plan.choices["optimiser"].info, asked, recorded))
            told = outcomes.told_value(trial.record)
            if told is not None:
                self.optimiser.tell(recorded, told)
            self.results.append(TrialResult(trial.record, trial.telemetry,
                                            Score(trial.record.fitness, dict(trial.record.terms))))
        self.resumed = len(done)

    @contextlib.contextmanager
    def _session(self, open_record: Callable[[], TrialRecorder]) -> Iterator[TrialRecorder]:
        """The robot connected and at rest, and the record open; both closed however it ends."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.robot.connect()
        try:
            with open_record() as recorder:
                self.robot.rest(0.0)
                yield recorder
        finally:
            self.robot.close()

    def _execute(self, open_record: Callable[[], TrialRecorder]) -> RunSummary:
        with self._session(open_record) as recorder:
            try:
                self._loop(recorder)
            except _Stop as stop:
                return self._summary(None, stopped=str(stop))
            except KeyboardInterrupt:
                self._record_abandoned(recorder)
                raise
            return self._finish(recorder)

    def _record_abandoned(self, recorder: TrialRecorder) -> None:
        """Keep the attempt a second Ctrl-C abandoned (``gaitlab resume`` runs its trial again)."""
        result = getattr(self, "_abandoned", None)
        if result is not None and result.record.index < RETEST_BASE:
            result.record.action = "stop"
            recorder.write_trial(result.record, result.telemetry, "/attempt")

    def _loop(self, recorder: TrialRecorder) -> None:
        every = self.settings.retest.every
        if self._retest_first:
            self._retest(recorder)
        for index in range(len(self.results), self.plan.budget):
            if self._out_of_time():
                return
            self.results.append(self._trial(index, recorder))
            if every and (index + 1) % every == 0 and index + 1 < self.plan.budget:
                self._retest(recorder)

    def play(self, policy: np.ndarray, repeats: int, note: dict[str, str]) -> list[TrialResult]:
        """Run one policy ``repeats`` times (no optimiser), recording each trial."""
        with self._session(lambda: TrialRecorder(self.record_path, {**self._metadata(), "play": note})) as recorder:
            for index in range(repeats):
                result = self._measure(index, 1, policy)
                result.record.action = "play"
                recorder.write_trial(result.record, result.telemetry)
                self.results.append(result)
                self._after(result)
            return self.results

    # ------------------------------------------------------------------ one trial, attempt by attempt

    def _trial(self, index: int, recorder: TrialRecorder) -> TrialResult:
        policy = self.optimiser.ask()
        earlier = [a.record.outcome for a in self._earlier if a.record.index == index]
        while True:
            result = self._attempt(index, len(earlier) + 1, policy)
            refused = result.record.reason.startswith("refused")
            decision = outcomes.decide(result.record.outcome, result.score.value, earlier.count(result.record.outcome),
                                       self.settings.outcomes, retry=not refused)
            self._decided(result, decision)
            recorder.write_trial(result.record, result.telemetry, "/trial" if decision.final else "/attempt")
            if decision.told is not None:
                self.optimiser.tell(policy, decision.told)
            self._after(result)
            if decision.action == "stop":
                raise _Stop(f"trial {index} ended {result.record.outcome} ({result.record.reason}) and "
                            f"outcomes.{result.record.outcome}.then=stop")
            if decision.final:
                return result
            earlier.append(result.record.outcome)

    def _attempt(self, index: int, attempt: int, policy: np.ndarray, trial_index: int | None = None) -> TrialResult:
        """Wait for the operator, run and classify one attempt; the operator may reject it after."""
        self._wait(lambda: self.operator.ready(self, index, attempt))
        if self.operator.stop_requested:
            raise _Stop(self.operator.stop_requested)
        result = self._measure(index, attempt, policy, trial_index)
        verdict = self._wait(lambda: self.operator.review(self, result.record))
        if verdict.invalid is not None and result.record.outcome == "ok":
            result.record.outcome, result.record.reason = "invalid", f"operator: {verdict.invalid or 'marked invalid'}"
        result.record.note = verdict.note
        return result

    def _measure(self, index: int, attempt: int, policy: np.ndarray, trial_index: int | None = None) -> TrialResult:
        """Render, limit, run and score one attempt, and classify its outcome."""
        table = self.gait.render(policy, self.plan.protocol.steps)
        started_at, t0 = time.time(), time.monotonic()
        self.attempts += 1
        table, refused = self._limited(table)
        if refused:
            return self._unmeasured(index, attempt, policy, table, started_at, "invalid", refused)
        try:
            telemetry = self._run_robot(table, trial_index if trial_index is not None else index)
        except LinkFaultError as fault:
            return self._unmeasured(index, attempt, policy, table, started_at, "link_fault", str(fault))
        except KeyboardInterrupt:
            self._abandoned = self._unmeasured(index, attempt, policy, table, started_at, "aborted",
                                               "abandoned by a second Ctrl-C")
            raise
        score = self.fitness.score(telemetry)
        record = self._trial_record(index, policy, score, telemetry, started_at, time.monotonic() - t0)
        record.attempt = attempt
        record.outcome, record.reason, record.flags = self._classify(telemetry)
        return TrialResult(record, telemetry, score)

    def _run_robot(self, table: JointTable, trial_index: int) -> Telemetry:
        return self.robot.run_trial(table, self.plan.protocol, trial_index)

    def _classify(self, telemetry: Telemetry) -> tuple[str, str, list[str]]:
        """The robot's own verdict (a safety stop, a topple), else the exploit detector's."""
        said = str(telemetry.info.get("outcome", "ok"))
        if said != "ok":
            return said, str(telemetry.info.get("reason", "")), []
        config = self.settings.exploits
        if not config.enabled:
            return "ok", "", []
        finding = exploits.check_trial(telemetry, self.motion, config)
        if finding is None:
            return "ok", "", []
        return "suspect", finding.reason(), [f"suspect: {finding.check}"]

    def _limited(self, table: JointTable) -> tuple[JointTable, str]:
        """The table within the robot's joint limits: clipped, or refused (the reason) as configured."""
        limits = self.robot.joint_limits()
        angles = np.array(table.angles, dtype=float)
        for column, joint in enumerate(table.joints):
            if joint not in limits:
                continue
            low, high = limits[joint]
            worst = angles[:, column].min(), angles[:, column].max()
            if worst[0] >= low and worst[1] <= high:
                continue
            if self.settings.limits == "refuse":
                bad = worst[0] if worst[0] < low else worst[1]
                return table, (f"refused: {joint} would go to {bad:.1f} deg, outside its limits [{low:g}, {high:g}] "
                               f"(limits=clip clips instead)")
            angles[:, column] = np.clip(angles[:, column], low, high)
        return JointTable(angles, table.joints), ""

    def _unmeasured(self, index: int, attempt: int, policy: np.ndarray, table: JointTable, started_at: float,
                    outcome: str, reason: str) -> TrialResult:
        telemetry = _empty_telemetry(table.joints)
        score = Score(float("nan"))
        record = self._trial_record(index, policy, score, telemetry, started_at, time.time() - started_at)
        record.attempt, record.outcome, record.reason = attempt, outcome, reason
        record.simulated_s = 0.0
        return TrialResult(record, telemetry, score)

    def _decided(self, result: TrialResult, decision: outcomes.Decision) -> None:
        record = result.record
        record.action, record.told = decision.action, decision.told
        told = [r.record.told for r in self.results if r.record.told is not None]
        record.best_so_far = max(told + ([decision.told] if decision.told is not None else []), default=float("nan"))

    def _wait(self, ask: Callable[[], Any]) -> Any:
        t0 = time.monotonic()
        try:
            return ask()
        finally:
            self.waited_s += time.monotonic() - t0

    def _after(self, result: TrialResult) -> None:
        if self.progress:
            self.progress(self, result)
        self.robot.rest(self.plan.protocol.rest_s)

    # ------------------------------------------------------------------ time

    def pace_s(self) -> float:
        """Wall time per attempt so far in this process (trial, rest and operator waits)."""
        return (time.monotonic() - self.started) / max(self.attempts, 1)

    def eta_s(self) -> float:
        """Time to the end: the remaining trials and re-tests at the pace so far, within budget_minutes."""
        retest = self.settings.retest
        remaining = self.plan.budget - len(self.results) + retest.top * retest.repeats
        eta = self.pace_s() * max(remaining, 0)
        limit = self.settings.budget_minutes * 60.0
        return min(eta, max(0.0, limit - (time.monotonic() - self.started))) if limit else eta

    def _out_of_time(self) -> bool:
        limit = self.settings.budget_minutes * 60.0
        if not limit:
            return False
        self._timed_out = time.monotonic() - self.started + (self.pace_s() if self.attempts else 0.0) > limit
        return self._timed_out

    # ------------------------------------------------------------------ re-test and the end

    def _retest(self, recorder: TrialRecorder, final: bool = False) -> list[Retested]:
        """Run the top policies ``repeats`` times each, record every run on ``/retest``, tell nothing.

        A stop during the final re-test ends the re-test; the run still finishes with what it has.
        """
        picked = self._candidates(self.settings.retest.top)
        try:
            self._retest_runs(recorder, picked)
        except _Stop:
            if not final:
                raise
        return picked

    def _retest_runs(self, recorder: TrialRecorder, picked: list[Retested]) -> None:
        config = self.settings.retest
        for candidate in picked:
            for repeat in range(config.repeats):
                number = RETEST_BASE + self._retests_done
                result = self._attempt(number, 1, np.asarray(candidate.policy), number)
                self._retests_done += 1
                result.record.action = "retest"
                result.record.retest = {"of": candidate.source, "after": len(self.results), "repeat": repeat + 1}
                recorder.write_trial(result.record, result.telemetry, "/retest")
                if result.record.outcome == "ok":
                    candidate.values.append(result.score.value)
                else:
                    candidate.others += 1
                self._after(result)

    def _candidates(self, top: int) -> list[Retested]:
        """The optimiser's pick, then the best distinct ok trials, ``top`` in all."""
        picked: list[Retested] = []
        if self.optimiser.history:
            picked.append(Retested(self.optimiser.recommend().policy.tolist(), "recommendation", []))
        for result in sorted((r for r in self.results if r.record.outcome == "ok"), key=lambda r: -r.score.value):
            if len(picked) >= top:
                break
            if all(not np.allclose(result.record.policy, p.policy) for p in picked):
                picked.append(Retested(list(result.record.policy), f"trial {result.record.index}", []))
        return picked[:top]

    def _finish(self, recorder: TrialRecorder) -> RunSummary:
        if not self.optimiser.history:
            raise RecordError(f"no trial of the run was told to the optimiser ({len(self.results)} trials, all "
                              f"dropped); nothing to recommend: check the outcomes settings and the robot")
        timed_out = self._timed_out
        retests = [] if timed_out or not self.settings.retest.top else self._retest(recorder, final=True)
        recommendation = self.optimiser.recommend()
        best = self._summary(recommendation, retests=retests).best_observed.record
        message = {
            "policy": recommendation.policy.tolist(), "physical": self.physical(recommendation.policy),
            "estimate": recommendation.estimate, "basis": recommendation.basis, "trials": len(self.results),
            "best_observed": {"index": best.index, "fitness": best.fitness, "policy": best.policy}}
        winner = max((r for r in retests if r.values), key=lambda r: r.mean, default=None)
        if winner is not None:
            message["optimiser_pick"] = {"policy": message["policy"], "estimate": recommendation.estimate}
            message.update(policy=winner.policy, physical=self.physical(np.asarray(winner.policy)),
                           estimate=winner.mean, basis=f"re-tested: mean of {len(winner.values)} repeats")
            recommendation = Recommendation(np.asarray(winner.policy), winner.mean, message["basis"])
        message["retest"] = [{"policy": r.policy, "source": r.source, "values": r.values, "mean": r.mean,
                              "std": r.std, "other_outcomes": r.others} for r in retests]
        if timed_out:
            message["stopped"] = f"budget_minutes={self.settings.budget_minutes:g} reached"
        recorder.write_recommendation(message)
        return self._summary(recommendation, retests=retests,
                             stopped=message.get("stopped", ""))

    def _summary(self, recommendation: Recommendation | None, stopped: str = "",
                 retests: list[Retested] = ()) -> RunSummary:
        units = {p.name: p.unit for p in self.gait.parameters}
        physical = self.physical(recommendation.policy) if recommendation is not None else {}
        return RunSummary(self.plan, self.results, recommendation, physical, units, self.record_path,
                          time.monotonic() - self.started, stopped, list(retests), self.attempts)

    # ------------------------------------------------------------------ the record

    def _trial_record(self, index: int, policy: np.ndarray, score: Score, telemetry: Telemetry,
                      started_at: float, duration_s: float) -> TrialRecord:
        return TrialRecord(
            index=index, policy=policy.tolist(), physical=self.physical(policy), gait=self.gait.name,
            fitness=score.value, terms=dict(score.terms), started_at=started_at,
            duration_s=duration_s, simulated_s=self.plan.protocol.gait_s,
            final_counts=list(telemetry.final_counts), info=_jsonable(telemetry.info))

    def physical(self, policy: np.ndarray) -> dict[str, float]:
        values = self.gait.to_physical(policy)
        return {name: float(v) for name, v in zip(self._parameter_names, values)}

    @functools.cached_property
    def _parameter_names(self) -> tuple[str, ...]:
        # A gait's parameters follow from its config, fixed once built (as Gait._bounds assumes).
        return tuple(p.name for p in self.gait.parameters)

    def _metadata(self) -> dict[str, dict[str, str]]:
        plugins = {kind: f"{c.info.name} ({c.info.distribution} {c.info.version})"
                   for kind, c in self.plan.choices.items()}
        parameters = [dataclasses.asdict(p) for p in self.gait.parameters]
        return {
            "gaitlab": {"version": gaitlab.__version__, "python": platform.python_version(),
                        "seed": str(self.plan.seed), "budget": str(self.plan.budget),
                        "protocol": json.dumps(dataclasses.asdict(self.plan.protocol))},
            "config": {"yaml": self.plan.config_yaml},
            "plugins": plugins,
            "gait": {"name": self.gait.name, "joints": json.dumps(list(self.gait.joints)),
                     "parameters": json.dumps(parameters)},
            "robot": {k: str(v) for k, v in self.robot.describe().items()},
        }


def _empty_telemetry(joints: tuple[str, ...]) -> Telemetry:
    """The telemetry of an attempt that measured nothing (refused, or lost on the link)."""
    return Telemetry(np.zeros(0), np.zeros((0, 2), dtype=np.int64), np.zeros(0), np.zeros((0, len(joints))),
                     tuple(joints))


def _diverged(index: int, info: PluginInfo, asked: np.ndarray, recorded: np.ndarray) -> str:
    return (f"cannot resume: at trial {index} the optimiser {info.name} ({info.distribution} {info.version}) "
            f"asks {np.round(asked, 4).tolist()} but the record has {np.round(recorded, 4).tolist()}; "
            f"the record was made by another config, seed or optimiser version, so start a new run")


def _jsonable(value: Any) -> Any:
    """Telemetry info as plain JSON types (numpy scalars and arrays included)."""
    return orjson.loads(orjson.dumps(value, default=str, option=orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS))


def run(cfg: DictConfig, registry: Registry, out_dir: Path,
        progress: Callable[[Run, TrialResult], None] | None = None,
        operator: Callable[[RunPlan], Operator] | None = None) -> RunSummary:
    """Plan and execute a run from a composed config (``operator`` makes its operator from the plan)."""
    run_plan = plan(cfg, registry)
    return Run(run_plan, out_dir, progress, operator(run_plan) if operator else None).execute()
