"""A hand-made reference gait for the simulated platform: a sanity check that it walks.

Joint 1 swings the leg fore-aft, joint 2 lifts it in quadrature (foot up while it swings
forward, down and pressing while it sweeps back), joint 3 is held; the right leg runs half a
cycle later. With the defaults the platform walks about 0.9 m per 15 s trial on flat ground.
"""

from __future__ import annotations

import numpy as np

from gaitlab.contracts import JointTable
from gaitlab.plugins.robots.pymunk.platform import JOINTS


def walk_table(sweep: float = 60.0, lift: float = 25.0, tibia: float = 120.0, direction: float = 1.0,
               femur: float = 90.0, steps: int = 200) -> JointTable:
    """One stride per table; ``direction=-1`` lifts on the other half-stroke, so it walks backwards."""
    u = np.arange(steps) / steps
    columns = []
    for offset in (0.0, 0.5):
        phase = 2 * np.pi * (u - offset)
        columns += [90 + sweep * np.sin(phase), femur + direction * lift * np.cos(phase), np.full_like(u, tibia)]
    return JointTable(np.stack(columns, axis=1), JOINTS)
