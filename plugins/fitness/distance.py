"""Ground-truth distance fitness (seed report section 4: "the fitness is the distance travelled").

Needs a robot that records its pose, i.e. a simulator: ``telemetry.signals["pose"]`` with an
``x_m`` column. Real robots measure only encoders; use ``fitness=encoder`` there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.contracts import Fitness, Score, Telemetry
from gaitlab.errors import ConfigError
from gaitlab.hookspecs import hookimpl
from gaitlab.settings import setting


@dataclass
class DistanceConfig:
    scale: float = setting(1000.0, low=-1e9, high=1e9, help="multiplier on metres travelled (1000: mm)")


class Distance(Fitness[DistanceConfig]):
    """scale x (last x_m - first x_m) of the recorded pose."""

    name = "distance"

    @property
    def unit(self) -> str:
        return "mm" if self.config.scale == 1000.0 else f"m x {self.config.scale:g}"

    def score(self, telemetry: Telemetry) -> Score:
        x = _pose_x(telemetry)
        travelled = float(x[-1] - x[0])
        return Score(float(self.config.scale * travelled),
                     {"x_start_m": float(x[0]), "x_end_m": float(x[-1]), "distance_m": travelled})


def _pose_x(telemetry: Telemetry) -> np.ndarray:
    pose = telemetry.signals.get("pose")
    if pose is None or "x_m" not in pose.columns or len(pose.values) == 0:
        robot = telemetry.info.get("robot", "this robot")
        raise ConfigError(f"fitness=distance needs a pose signal with column x_m, but {robot} records no pose; "
                          f"use fitness=encoder")
    x: np.ndarray = np.asarray(pose.values, dtype=float)[:, pose.columns.index("x_m")]
    return x


@hookimpl
def gaitlab_fitnesses() -> list[type[Fitness[Any]]]:
    return [Distance]
