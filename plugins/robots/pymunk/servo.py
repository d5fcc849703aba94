"""Hobby-servo models: rated speed and stall torque as one speed- and force-limited constraint.

A hobby servo is a P position loop on a geared DC motor: far from the target it turns at its
rated speed, near it the speed falls with the error, and it pushes with at most its stall
torque. Chipmunk's limit joints do exactly this when ``min == max == target``: the solver
closes the error at ``gain * error`` (set through ``error_bias``), clipped to ``max_bias``
(the rated speed), with at most ``max_force`` (the stall torque). The loop runs inside the
solver at the physics rate, so Python only writes a new target once per 20 ms servo frame.

A DC motor's torque falls linearly from stall to zero at its no-load speed (back-EMF), so a
servo holds with its full stall torque but has little left when asked to move fast. Each
command's torque limit is set from the speed that command asks for (the change of target
over the step): ``stall * (1 - speed / rated speed)``, never below ``MIN_TORQUE_SHARE`` of
stall. Without this, whip-like kicks would get four times a real servo's power.

Limits of the model: the torque follows the commanded, not the actual, speed; no deadband,
backlash or gear friction; the rated 6 V figures stand in for the no-load speed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pymunk

KGCM_TO_NM = 0.0980665
SERVO_MIN_DEG, SERVO_MAX_DEG = 0.0, 180.0
SERVO_CENTRE_DEG = 90.0
#: the torque a servo keeps however fast it is asked to move (the motor still accelerates)
MIN_TORQUE_SHARE = 0.2


@dataclass(frozen=True)
class ServoSpec:
    """A servo's datasheet figures at 6 V: seconds per 60 degrees and stall torque in kg*cm."""

    model: str
    s_per_60deg: float
    stall_kgcm: float

    @property
    def speed_rad_s(self) -> float:
        return math.radians(60.0) / self.s_per_60deg

    @property
    def torque_nm(self) -> float:
        return self.stall_kgcm * KGCM_TO_NM

    def describe(self) -> dict[str, float | str]:
        return {"model": self.model, "s_per_60deg": self.s_per_60deg, "stall_kgcm": self.stall_kgcm}


HS422 = ServoSpec("HS-422", 0.16, 4.1)
HS645MG = ServoSpec("HS-645MG", 0.20, 9.6)


def property_setter(cls: type, name: str) -> Callable[[Any, Any], None]:
    """The setter of ``cls``'s property ``name``, to call directly: pymunk's generic
    ``__setattr__`` doubles the cost of an assignment, and a trial makes millions."""
    prop = getattr(cls, name)
    if not (isinstance(prop, property) and prop.fset is not None):
        raise TypeError(f"{cls.__name__}.{name} is not a settable property")
    return prop.fset


class Servo:
    """One servo driving one constraint. ``to_limit`` maps servo degrees (floats or arrays) to
    the constraint's min/max value: radians for a rotary joint, metres for a slide.

    ``lever_m`` converts the servo's torque and speed for a slide: force = torque / lever,
    speed = angular speed * lever (1 for a rotary joint).
    """

    def __init__(self, joint: str, constraint: pymunk.Constraint, spec: ServoSpec, *, gain_per_s: float,
                 to_limit: Callable[[np.ndarray], np.ndarray], lever_m: float = 1.0,
                 speed_scale: float = 1.0, torque_scale: float = 1.0):
        self.joints = (joint,)
        self.constraint, self.spec, self._to_limit = constraint, spec, to_limit
        self.speed = spec.speed_rad_s * speed_scale
        self.stall_force = spec.torque_nm * torque_scale / lever_m
        constraint.error_bias = math.exp(-gain_per_s)  # fraction of the error left after 1 s
        constraint.max_bias = self.speed * lever_m
        constraint.max_force = self.stall_force
        kind = type(constraint)
        self._set_min, self._set_max = property_setter(kind, "min"), property_setter(kind, "max")
        self._set_force = property_setter(kind, "max_force")

    def limits(self, servo_deg: np.ndarray) -> np.ndarray:
        """The constraint values for an array of servo angles (clipped to the servo's travel)."""
        return self._to_limit(np.clip(np.asarray(servo_deg, dtype=float), SERVO_MIN_DEG, SERVO_MAX_DEG))

    def forces(self, servo_deg: np.ndarray, step_s: float) -> np.ndarray:
        """The force limit for each of a cyclic sequence of commands ``step_s`` apart: stall
        force less what the speed asked for (from the previous command) costs."""
        travel = np.abs(np.radians(np.diff(np.asarray(servo_deg, dtype=float), prepend=servo_deg[-1])))
        share = np.clip(1.0 - travel / step_s / self.speed, MIN_TORQUE_SHARE, 1.0)
        return self.stall_force * share

    def plan(self, servo_deg: np.ndarray, step_s: float) -> list[tuple[float, float]]:
        """(limit, force) for each of a cyclic sequence of commands (n, 1), for :meth:`apply`."""
        deg = np.asarray(servo_deg, dtype=float)[:, 0]
        return list(zip(self.limits(deg).tolist(), self.forces(deg, step_s).tolist()))

    def apply(self, value: tuple[float, float]) -> None:
        """Write one planned command into the constraint."""
        limit, force = value
        self._set_min(self.constraint, limit)
        self._set_max(self.constraint, limit)
        self._set_force(self.constraint, force)

    def command(self, servo_deg: npt.ArrayLike) -> None:
        """Move the target to ``servo_deg`` and hold it with the full stall torque."""
        value = float(self.limits(np.ravel(servo_deg)[0]))
        self.constraint.min = value
        self.constraint.max = value
        self.constraint.max_force = self.stall_force


