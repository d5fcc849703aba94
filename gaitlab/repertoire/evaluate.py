"""Scoring one policy for the map: the run's own trial pipeline, in each of K perturbed worlds.

A policy is played through :class:`~gaitlab.trials.TrialExecutor` exactly as a run plays it
(gait render -> joint limits -> robot -> fitness -> outcome), once per world. World ``k`` is the
simulator's trial ``k`` of the map's seed, so its noise (friction, servo strength, encoder slip,
placement on rough ground) is drawn from ``(seed, k)``: every policy meets the same K worlds and
the map compares gaits fairly. A world whose trial is not ``ok`` (it toppled, the exploit
detector flagged it) is worth what the run's outcome rule would tell (its penalty), so the map
keeps gaits that work in every world, not lucky ones.

Workers build their :class:`Evaluator` once from the map's resolved config (:class:`Spec`), so
the same code runs in this process, in local worker processes and on a Dask cluster's workers.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gaitlab.composition import RunPlan
from gaitlab.errors import ConfigError
from gaitlab.events import Kind, Outcome
from gaitlab.outcomes import decide, rules_for
from gaitlab.contracts import Telemetry
from gaitlab.repertoire.descriptors import FEET_NAMES, NAMES, feet_descriptors, leg_reach, wheel_descriptors
from gaitlab.trials import TrialExecutor


@dataclass(frozen=True)
class Spec:
    """What a worker needs to score policies: the map's resolved config and its number of worlds."""

    config_yaml: str
    worlds: int


@dataclass
class Evaluation:
    """One policy scored in every world: the mean value, the mean descriptors, and each world's."""

    fitness: float
    descriptors: list[float]
    worlds: list[float] = field(default_factory=list)
    outcomes: list[str] = field(default_factory=list)


class Evaluator:
    """The gait, fitness and robot of a plan, and the trial executor that plays policies on them."""

    def __init__(self, run_plan: RunPlan, worlds: int):
        choices = run_plan.choices
        self.plan, self.worlds = run_plan, worlds
        self.names = {kind: choice.label for kind, choice in choices.items()}
        gait = choices["gait"].info.cls(choices["gait"].config)
        fitness = choices["fitness"].info.cls(choices["fitness"].config)
        check_simulator(choices["robot"].info.cls, self.names["robot"])  # before a real robot is even built
        self.robot = choices["robot"].info.cls(choices["robot"].config, run_plan.seed)
        self.executor = TrialExecutor(gait, fitness, self.robot, run_plan.protocol, run_plan.settings, self.names)
        self.motion = self.robot.motion()
        self.metres_per_pulse = self.motion.metres_per_pulse if self.motion is not None else 1.0
        self.by_feet = run_plan.settings.repertoire.descriptors == "feet"
        if self.by_feet and self.motion is None:
            raise ConfigError(f"{self.names['robot']} has no leg model (Robot.motion()), so its gaits' feet cannot "
                              f"be described; use repertoire.descriptors=wheels")
        self.reach = leg_reach(self.motion, self.robot.joint_limits()) if self.by_feet and self.motion else None
        self.robot.connect()

    def evaluate(self, policy: np.ndarray) -> Evaluation:
        """The policy's value and descriptors in each world, and their means."""
        values, outcomes, described = [], [], []   # described: the worlds whose gait could be placed
        for world in range(1, self.worlds + 1):
            measured = self.executor.attempt(Kind.TRIAL, world, 1, policy)
            event = measured.event
            values.append(self._told(event.outcome, event.fitness))
            outcomes.append(event.outcome.value)
            place = self.describe(measured.telemetry) if event.measured else None
            if place is not None:
                described.append(place)
        unplaced = [0.0] * len(FEET_NAMES if self.by_feet else NAMES)   # no world measured the gait
        descriptors = np.mean(described, axis=0).tolist() if described else unplaced
        return Evaluation(float(np.mean(values)), descriptors, values, outcomes)

    def describe(self, telemetry: Telemetry) -> list[float] | None:
        """Where a measured trial puts its gait in the map's grid (None: its feet cannot be told)."""
        if self.by_feet:
            assert self.motion is not None and self.reach is not None   # refused at construction
            return feet_descriptors(telemetry, self.motion, self.reach)
        return wheel_descriptors(telemetry.final_counts, self.plan.protocol.gait_s, self.metres_per_pulse)

    def _told(self, outcome: Outcome, fitness: float) -> float:
        """What the run would tell for this outcome, retries skipped (a world's noise is fixed, so a
        retry would play the same trial); a dropped or stopping outcome is worth its penalty."""
        rules = self.plan.settings.outcomes
        if outcome is Outcome.OK:
            return float(fitness)
        told = decide(outcome, fitness, 1_000_000, rules).told
        return float(told) if told is not None else float(rules_for(rules, outcome).penalty)

    def close(self) -> None:
        self.robot.close()


def check_simulator(robot_cls: Any, label: str) -> None:
    """A map is built only in simulation: thousands of trials would wear out (or break) a real robot."""
    if not getattr(robot_cls, "simulator", False):
        raise ConfigError(f"{label} is not a simulator; a map takes thousands of trials, so build it in "
                          f"simulation (robot=pymunk or robot=mujoco) and adapt on the robot with optimiser=ite")


# ----------------------------------------------------------------------------- in a worker

#: each worker thread's evaluator, built at its first task and kept for the next ones (per thread:
#: a Dask worker runs tasks in several threads, and a simulated robot plays one trial at a time)
_LOCAL = threading.local()


def evaluator_for(spec: Spec) -> Evaluator:
    """This thread's evaluator for ``spec``, built from the config on first use."""
    kept: tuple[Spec, Evaluator] | None = getattr(_LOCAL, "evaluator", None)
    if kept is not None and kept[0] == spec:
        return kept[1]
    from gaitlab import composition
    from gaitlab.registry import Registry

    registry = Registry.load()
    cfg = composition.config_from_yaml(spec.config_yaml, registry)
    evaluator = Evaluator(composition.plan(cfg, registry), spec.worlds)
    _LOCAL.evaluator = (spec, evaluator)  # one map at a time per thread: an older one is let go
    return evaluator


def evaluate_chunk(spec: Spec, policies: list[list[float]]) -> list[Evaluation]:
    """Score a chunk of a batch in this process (the task a worker runs)."""
    evaluator = evaluator_for(spec)
    return [evaluator.evaluate(np.asarray(p, dtype=float)) for p in policies]
