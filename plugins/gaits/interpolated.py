"""Linearly interpolated gait (seed report section 7.1): N key frames of one leg's joint angles.

    policy = [[theta_1,1 .. theta_J,1], ..., [theta_1,N .. theta_J,N]]      d = J x N

The table samples one cycle at ``steps`` evenly spaced instants; key frame s sits at cycle
fraction s/N, and between key frames the angles are interpolated linearly (the last key frame
runs back into the first). With ``interpolate=false`` each key frame is held for its share of
the cycle instead: the section-4 crawler "cycles through the pairs of joint angles".
With two legs both do the same pattern, the right leg ``phase_offset`` of a cycle behind.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.contracts import Gait, Parameter
from gaitlab.errors import ConfigError
from gaitlab.hookspecs import hookimpl
from gaitlab.plugins.gaits._legs import leg_joints, leg_phases
from gaitlab.settings import setting


@dataclass
class InterpolatedConfig:
    """The key frames' count and layout, the legs, and the servo range."""

    steps: int = setting(3, low=2, high=64, help="key frames N per cycle")
    joints_per_leg: int = setting(3, low=1, high=12, help="joints in one leg (the crawler has 2)")
    legs: int = setting(2, choices=(1, 2), help="2: both legs, same pattern out of phase; 1: one leg")
    phase_offset: float = setting(0.5, low=0.0, high=1.0, help="fraction of a cycle the right leg lags the left")
    interpolate: bool = setting(True, choices=(True, False),
                                help="interpolate between key frames; false holds each for its share")
    low_deg: float = setting(0.0, low=-360.0, high=360.0, help="lowest servo angle (degrees)")
    high_deg: float = setting(180.0, low=-360.0, high=360.0, help="highest servo angle (degrees)")


@dataclass
class Interp3Config(InterpolatedConfig):
    steps: int = setting(3, low=2, high=64, help="key frames N per cycle")


@dataclass
class Interp4Config(InterpolatedConfig):
    steps: int = setting(4, low=2, high=64, help="key frames N per cycle")


class Interpolated(Gait[InterpolatedConfig]):
    """N key frames of J joint angles, cycled in turn, linearly interpolated by default.

    Registered as ``interp`` (N from ``gait.steps``) and as the presets ``interp3``, ``interp4``.
    """

    name = "interp"

    def __init__(self, config: InterpolatedConfig | None = None):
        super().__init__(config)
        if not self.config.low_deg < self.config.high_deg:
            raise ConfigError(f"gait.low_deg={self.config.low_deg} must be below "
                              f"gait.high_deg={self.config.high_deg}")

    def angle_range(self) -> tuple[float, float]:
        return float(self.config.low_deg), float(self.config.high_deg)

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        c = self.config
        return tuple(Parameter(f"step{s}.joint{j}", c.low_deg, c.high_deg, "deg")
                     for s in range(1, c.steps + 1) for j in range(1, c.joints_per_leg + 1))

    @property
    def joints(self) -> tuple[str, ...]:
        return leg_joints(self.config.legs, self.config.joints_per_leg)

    def table(self, physical: np.ndarray, steps: int) -> np.ndarray:
        frames = np.asarray(physical, dtype=float).reshape(self.config.steps, self.config.joints_per_leg)
        table: np.ndarray = np.hstack([self._leg(frames, u) for u in leg_phases(self.config, steps)])
        return table

    def _leg(self, frames: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One leg's angles at cycle fractions ``u`` in [0, 1)."""
        position = u * len(frames)  # in key frames
        snapped = np.round(position)  # so 0.999999 key frames is held as frame 1, not frame 0
        position = np.where(np.abs(position - snapped) < 1e-9, snapped, position)
        index = np.floor(position).astype(int) % len(frames)
        held: np.ndarray = frames[index]
        if not self.config.interpolate:
            return held
        frac = (position - np.floor(position))[:, None]
        angles: np.ndarray = (1.0 - frac) * held + frac * frames[(index + 1) % len(frames)]
        return angles


class Interp3(Interpolated):
    """Three key frames per cycle (d = 9 for a three-joint leg)."""

    name = "interp3"
    Config = Interp3Config


class Interp4(Interpolated):
    """Four key frames per cycle (d = 12 for a three-joint leg)."""

    name = "interp4"
    Config = Interp4Config


@hookimpl
def gaitlab_gaits() -> list[type[Gait[Any]]]:
    return [Interpolated, Interp3, Interp4]
