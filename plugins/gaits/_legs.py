"""Leg layout shared by the built-in gaits: joint names and each leg's phase in the cycle."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class LegLayout(Protocol):
    """The settings of a gait's config that place its legs in the cycle."""

    legs: int
    phase_offset: float


def leg_joints(legs: int, joints_per_leg: int) -> tuple[str, ...]:
    """``left.1..left.J, right.1..right.J`` for two legs, ``leg.1..leg.J`` for one."""
    sides = ("left", "right") if legs == 2 else ("leg",)
    return tuple(f"{side}.{j}" for side in sides for j in range(1, joints_per_leg + 1))


def leg_phases(config: LegLayout, steps: int) -> list[np.ndarray]:
    """Each leg's cycle fraction at every row: the right leg lags by ``phase_offset``."""
    u = np.arange(steps) / steps
    if config.legs == 1:
        return [u]
    return [u, np.mod(u - config.phase_offset, 1.0)]
