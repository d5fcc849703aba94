"""Plugins that break their contracts after a few good calls (``after`` in each config).

- fitness ``nanfit``: the encoder fitness, then NaN;
- gait ``shortgait``: a two-key-frame gait, then a table one row short;
- optimiser ``wanderer``: random asks, then one outside the unit cube;
- robot ``grumpy``: the simulator, then a ZeroDivisionError from run_trial.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab import Fitness, Gait, Optimiser, Parameter, Score, hookimpl, setting
from gaitlab.plugins.robots.pymunk import PymunkRobot


@dataclass
class AfterConfig:
    after: int = setting(2, low=0, high=1000, help="good calls before the fault")


class NanFit(Fitness):
    name = "nanfit"
    Config = AfterConfig

    def __init__(self, config=None):
        super().__init__(config)
        self.calls = 0

    def score(self, telemetry):
        self.calls += 1
        c1, c2 = telemetry.final_counts
        return Score(float(c1 + c2) if self.calls <= self.config.after else float("nan"))


class ShortGait(Gait):
    name = "shortgait"
    Config = AfterConfig

    def __init__(self, config=None):
        super().__init__(config)
        self.calls = 0

    @property
    def parameters(self):
        return tuple(Parameter(f"k{k}.j{j}", 0.0, 180.0) for k in (1, 2) for j in (1, 2, 3))

    @property
    def joints(self):
        return ("left.1", "left.2", "left.3", "right.1", "right.2", "right.3")

    def table(self, physical, steps):
        self.calls += 1
        frames = np.asarray(physical).reshape(2, 3)
        rows = np.repeat(frames, [steps - steps // 2, steps // 2], axis=0)
        table = np.hstack([rows, np.roll(rows, steps // 2, axis=0)])
        return table if self.calls <= self.config.after else table[:-1]


class Wanderer(Optimiser):
    name = "wanderer"
    Config = AfterConfig

    def ask(self):
        policy = self.random_policy()
        return policy if len(self.history) < self.config.after else policy + 2.0

    def _tell(self, policy, value):
        pass


class Grumpy(PymunkRobot):
    name = "grumpy"

    def _run_trial(self, table, protocol, trial_index):
        if trial_index >= 2:
            return 1 / 0
        return super()._run_trial(table, protocol, trial_index)


@hookimpl
def gaitlab_fitnesses():
    return [NanFit]


@hookimpl
def gaitlab_gaits():
    return [ShortGait]


@hookimpl
def gaitlab_optimisers():
    return [Wanderer]


@hookimpl
def gaitlab_robots():
    return [Grumpy]
