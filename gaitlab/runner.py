"""The trial runner: the only module that knows all four plugin kinds and the recorder.

    ask -> render the joint table -> run the trial -> score -> record -> tell

A trial is recorded before the optimiser is told about it, so a trial the optimiser rejects is
still on disk; every finished trial is flushed before the next one starts.
"""

from __future__ import annotations

import dataclasses
import json
import platform
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
from omegaconf import DictConfig, OmegaConf

import gaitlab
from gaitlab.contracts import Fitness, Gait, Optimiser, Protocol, Recommendation, Robot, Score, Telemetry
from gaitlab.errors import ConfigError
from gaitlab.recording import TrialRecord, TrialRecorder
from gaitlab.registry import KINDS, PluginInfo, Registry
from gaitlab.settings import check_config, check_run_config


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


@dataclass
class TrialResult:
    """One finished trial as the runner saw it."""

    record: TrialRecord
    telemetry: Telemetry
    score: Score


@dataclass
class RunSummary:
    """What a finished run reports."""

    plan: RunPlan
    results: list[TrialResult]
    recommendation: Recommendation
    physical: dict[str, float]
    units: dict[str, str]
    record_path: Path
    elapsed_s: float

    @property
    def best_observed(self) -> TrialResult:
        return max(self.results, key=lambda r: r.score.value)


# ----------------------------------------------------------------------------- planning


def plan(cfg: DictConfig, registry: Registry) -> RunPlan:
    """Check a composed config: every plugin exists and every value is in range."""
    choices = {kind: _choose(kind, cfg[kind], registry) for kind in KINDS}
    run = OmegaConf.to_object(cfg)
    check_run_config(run)
    protocol = Protocol(**dataclasses.asdict(run.protocol))
    return RunPlan(choices, protocol, run.budget, run.seed, run.record, run.live,
                   OmegaConf.to_yaml(cfg, resolve=True))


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


class Run:
    """One optimisation run: the plugins, the recorder and the loop over trials."""

    def __init__(self, run_plan: RunPlan, out_dir: Path, progress: Callable[[Run, TrialResult], None] | None = None):
        self.plan = run_plan
        self.out_dir = Path(out_dir)
        self.progress = progress
        choices = run_plan.choices
        self.gait: Gait = choices["gait"].info.cls(choices["gait"].config)
        self.optimiser: Optimiser = choices["optimiser"].info.cls(self.gait.space, choices["optimiser"].config,
                                                                  run_plan.seed)
        self.fitness: Fitness = choices["fitness"].info.cls(choices["fitness"].config)
        self.robot: Robot = choices["robot"].info.cls(choices["robot"].config, run_plan.seed)
        self.results: list[TrialResult] = []
        self.started = time.monotonic()

    @property
    def record_path(self) -> Path:
        return self.out_dir / self.plan.record

    def execute(self) -> RunSummary:
        """Run the budget of trials, recording each; the record is finished even on error."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.robot.connect()
        try:
            with TrialRecorder(self.record_path, self._metadata()) as recorder:
                self.robot.rest(0.0)
                for index in range(self.plan.budget):
                    self.results.append(self._trial(index, recorder))
                return self._finish(recorder)
        finally:
            self.robot.close()

    def _trial(self, index: int, recorder: TrialRecorder) -> TrialResult:
        policy = self.optimiser.ask()
        table = self.gait.render(policy, self.plan.protocol.steps)
        started_at, t0 = time.time(), time.monotonic()
        telemetry = self.robot.run_trial(table, self.plan.protocol, index)
        score = self.fitness.score(telemetry)
        record = self._trial_record(index, policy, score, telemetry, started_at, time.monotonic() - t0)
        recorder.write_trial(record, telemetry)
        self.optimiser.tell(policy, score.value)
        result = TrialResult(record, telemetry, score)
        if self.progress:
            self.progress(self, result)
        self.robot.rest(self.plan.protocol.rest_s)
        return result

    def _trial_record(self, index: int, policy: np.ndarray, score: Score, telemetry: Telemetry,
                      started_at: float, duration_s: float) -> TrialRecord:
        best = max([r.score.value for r in self.results] + [score.value])
        return TrialRecord(
            index=index, policy=policy.tolist(), physical=self.physical(policy), gait=self.gait.name,
            fitness=score.value, terms=dict(score.terms), best_so_far=best, started_at=started_at,
            duration_s=duration_s, simulated_s=self.plan.protocol.gait_s,
            final_counts=list(telemetry.final_counts), info=_jsonable(telemetry.info))

    def physical(self, policy: np.ndarray) -> dict[str, float]:
        values = self.gait.to_physical(policy)
        return {p.name: float(v) for p, v in zip(self.gait.parameters, values)}

    def _finish(self, recorder: TrialRecorder) -> RunSummary:
        recommendation = self.optimiser.recommend()
        best = max(self.results, key=lambda r: r.score.value).record
        recorder.write_recommendation({
            "policy": recommendation.policy.tolist(), "physical": self.physical(recommendation.policy),
            "estimate": recommendation.estimate, "basis": recommendation.basis, "trials": len(self.results),
            "best_observed": {"index": best.index, "fitness": best.fitness, "policy": best.policy}})
        units = {p.name: p.unit for p in self.gait.parameters}
        return RunSummary(self.plan, self.results, recommendation, self.physical(recommendation.policy), units,
                          self.record_path, time.monotonic() - self.started)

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


def _jsonable(value: Any) -> Any:
    """Telemetry info as plain JSON types (numpy scalars and arrays included)."""
    return json.loads(json.dumps(value, default=lambda v: v.tolist() if hasattr(v, "tolist") else str(v)))


def run(cfg: DictConfig, registry: Registry, out_dir: Path,
        progress: Callable[[Run, TrialResult], None] | None = None) -> RunSummary:
    """Plan and execute a run from a composed config."""
    return Run(plan(cfg, registry), out_dir, progress).execute()
