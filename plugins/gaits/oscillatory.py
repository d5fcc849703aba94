"""Oscillatory gait (seed report section 7.2): every joint a sinusoid of one shared frequency.

    theta_j(t) = centre_j + A_j sin(omega t + phi_j)      policy = [[A_1, phi_1], ..., [A_J, phi_J]]

omega is fixed at one period per table cycle, so row r of an S-row table is at omega t = 2 pi r / S.
The seed report writes the sinusoid about zero; a servo's zero is one end of its 0..180 range, so
each joint oscillates about ``centre_deg`` (90 by default) and the result is clipped to the servo
range. Phases are circular (``period=360``), which a model may exploit.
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
class OscillatoryConfig:
    """The legs, the centre angle of each joint, the amplitude and phase ranges, the servo range."""

    joints_per_leg: int = setting(3, low=1, high=12, help="joints in one leg")
    legs: int = setting(2, choices=(1, 2), help="2: both legs, same pattern out of phase; 1: one leg")
    phase_offset: float = setting(0.5, low=0.0, high=1.0, help="fraction of a cycle the right leg lags the left")
    centre_deg: list[float] = setting([90.0, 90.0, 90.0], low=-360.0, high=360.0,
                                      help="angle each joint oscillates about, one per joint (degrees)")
    amplitude_low_deg: float = setting(0.0, low=0.0, high=180.0, help="smallest amplitude A_j (degrees)")
    amplitude_high_deg: float = setting(90.0, low=0.0, high=180.0, help="largest amplitude A_j (degrees)")
    phase_low_deg: float = setting(0.0, low=-360.0, high=360.0, help="smallest phase phi_j (degrees)")
    phase_high_deg: float = setting(180.0, low=-360.0, high=360.0, help="largest phase phi_j (degrees)")
    low_deg: float = setting(0.0, low=-360.0, high=360.0, help="lowest servo angle; angles are clipped")
    high_deg: float = setting(180.0, low=-360.0, high=360.0, help="highest servo angle; angles are clipped")


class Oscillatory(Gait[OscillatoryConfig]):
    """theta_j = centre_j + A_j sin(2 pi u + phi_j) at cycle fraction u, clipped to the servo range."""

    name = "osc"

    def __init__(self, config: OscillatoryConfig | None = None):
        super().__init__(config)
        c = self.config
        if len(c.centre_deg) != c.joints_per_leg:
            raise ConfigError(f"gait.centre_deg has {len(c.centre_deg)} entries but gait.joints_per_leg="
                              f"{c.joints_per_leg}; give one centre angle per joint")
        for low, high in (("amplitude_low_deg", "amplitude_high_deg"), ("phase_low_deg", "phase_high_deg"),
                          ("low_deg", "high_deg")):
            if not getattr(c, low) < getattr(c, high):
                raise ConfigError(f"gait.{low}={getattr(c, low)} must be below gait.{high}={getattr(c, high)}")

    def angle_range(self) -> tuple[float, float]:
        return float(self.config.low_deg), float(self.config.high_deg)

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        c = self.config
        return tuple(p for j in range(1, c.joints_per_leg + 1) for p in (
            Parameter(f"joint{j}.amplitude", c.amplitude_low_deg, c.amplitude_high_deg, "deg"),
            Parameter(f"joint{j}.phase", c.phase_low_deg, c.phase_high_deg, "deg", period=360.0)))

    @property
    def joints(self) -> tuple[str, ...]:
        return leg_joints(self.config.legs, self.config.joints_per_leg)

    def table(self, physical: np.ndarray, steps: int) -> np.ndarray:
        amplitude, phase = np.asarray(physical, dtype=float).reshape(self.config.joints_per_leg, 2).T
        centre = np.asarray(self.config.centre_deg, dtype=float)
        legs = [centre + amplitude * np.sin(2 * np.pi * u[:, None] + np.radians(phase))
                for u in leg_phases(self.config, steps)]
        table: np.ndarray = np.clip(np.hstack(legs), self.config.low_deg, self.config.high_deg)
        return table


@hookimpl
def gaitlab_gaits() -> list[type[Gait[Any]]]:
    return [Oscillatory]
