"""Encoder fitness (seed report section 7.3): far and straight, from the wheel encoders alone.

    f(c1, c2) = (c1 + c2) - alpha |c1 - c2|

c1, c2 are the left and right pulse counts at the end of the trial. With the seed robot's
400-pulse encoders alpha = 0.05 weighs straightness lightly against distance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from gaitlab.contracts import Fitness, Score, Telemetry
from gaitlab.hookspecs import hookimpl
from gaitlab.settings import setting


@dataclass
class EncoderConfig:
    alpha: float = setting(0.05, low=0.0, high=100.0, help="weight of the left/right asymmetry penalty")


class Encoder(Fitness[EncoderConfig]):
    """(c1 + c2) - alpha |c1 - c2| from the final encoder counts."""

    name = "encoder"

    @property
    def unit(self) -> str:
        return "encoder pulses"

    def score(self, telemetry: Telemetry) -> Score:
        c1, c2 = telemetry.final_counts
        distance = float(c1 + c2)
        penalty = float(self.config.alpha * abs(c1 - c2))
        return Score(distance - penalty, {"c1": float(c1), "c2": float(c2), "distance": distance,
                                          "asymmetry_penalty": penalty})


@hookimpl
def gaitlab_fitnesses() -> list[type[Fitness[Any]]]:
    return [Encoder]
