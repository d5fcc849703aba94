"""Example gaitlab plugins: the ``wave`` gait and the ``straight`` fitness.

Installed with ``pip install .``, they appear in ``gaitlab plugins`` and are chosen with
``gaitlab gait=wave fitness=straight``; gaitlab's code is not touched. Each plugin names its
settings class as the type argument (``Gait[WaveConfig]``), so ``self.config`` is a
``WaveConfig`` to a type checker: ``mypy --strict`` passes on this package.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab import Fitness, Gait, Parameter, Score, Telemetry, hookimpl, setting


@dataclass
class WaveConfig:
    lag: float = setting(0.25, low=0.0, high=1.0, help="lag between joints, fraction of a cycle")
    centre_deg: float = setting(90.0, low=0.0, high=180.0, help="mid angle of every joint")


class WaveGait(Gait[WaveConfig]):
    """Every joint follows one sine wave, each joint a fixed lag behind the one before it."""

    name = "wave"

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        return (Parameter("amplitude", 0.0, 60.0, "deg"), Parameter("phase", 0.0, 360.0, "deg", period=360.0))

    @property
    def joints(self) -> tuple[str, ...]:
        return tuple(f"{leg}.{j}" for leg in ("left", "right") for j in (1, 2, 3))

    def table(self, physical: np.ndarray, steps: int) -> np.ndarray:
        amplitude, phase = physical
        t = np.arange(steps) / steps
        columns = []
        for leg_shift in (0.0, 0.5):
            for j in range(3):
                angle = 2 * np.pi * (t + leg_shift - j * self.config.lag) + np.radians(phase)
                columns.append(self.config.centre_deg + amplitude * np.sin(angle))
        return np.stack(columns, axis=1)


@dataclass
class StraightConfig:
    weight: float = setting(1.0, low=0.0, high=10.0, help="penalty per count of difference")
    cap: float = setting(float("inf"), low=0.0, finite=False, help="largest fitness told (inf: no cap)")


class StraightFitness(Fitness[StraightConfig]):
    """Distance in encoder counts, with the difference between the wheels counted against it."""

    name = "straight"

    @property
    def unit(self) -> str:
        return "encoder pulses"

    def score(self, telemetry: Telemetry) -> Score:
        left, right = telemetry.final_counts
        penalty = self.config.weight * abs(left - right)
        value = min(float(left + right - penalty), self.config.cap)
        return Score(value, {"counts": float(left + right), "penalty": float(penalty)})


@hookimpl
def gaitlab_gaits() -> list[type[Gait[Any]]]:
    return [WaveGait]


@hookimpl
def gaitlab_fitnesses() -> list[type[Fitness[Any]]]:
    return [StraightFitness]
