"""The ground: friction, roughness and rolling resistance, as presets or overrides.

Chipmunk multiplies the two friction coefficients of a contact, so the ground's shapes carry
only the trial's friction *scale* (1 without noise) and every robot shape carries its own
coefficient against this ground. Rough ground is a polyline of short segments whose heights
are smoothed Gaussian noise with standard deviation ``roughness_m``; its profile depends only
on the run seed and the side, like a patch of lawn that stays put while the robot is placed
on a different part of it each trial.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pymunk is imported where shapes are made: the robot's settings need only the presets
    import pymunk

#: collision categories: each half of the robot touches only its own strip of ground
ROBOT_BITS = {"left": 0b0001, "right": 0b0010}
GROUND_BITS = {"left": 0b0100, "right": 0b1000}

#: the lawn's profile is drawn over this span; the robot is put down on its first part
TRACK_START_M, TRACK_END_M = 0.0, 16.0
#: rough ground is built only this far behind and ahead of the start line (a trial travels less);
#: beyond, the floor goes on flat for ever, so a robot can never drive off the world
BUILT_BEHIND_M, BUILT_AHEAD_M = 2.0, 5.0
FLAT_FOREVER_M = 1000.0
SEGMENT_M = 0.03
#: ground segments are this thick (and lowered by it), so a foot pressed hard into the ground
#: is pushed back up, never through a zero-thickness line to its underside
GROUND_RADIUS_M = 0.01
WAVELENGTH_M = 0.06


@dataclass(frozen=True)
class GroundSpec:
    """Contact coefficients of one surface: ``friction`` for the wheels and feet, ``roughness_m``
    the standard deviation of the height, ``rolling_resistance`` the wheels' coefficient."""

    friction: float
    roughness_m: float
    rolling_resistance: float

    def describe(self) -> dict[str, float]:
        return {"friction": self.friction, "roughness_m": self.roughness_m,
                "rolling_resistance": self.rolling_resistance}


#: flat: rubber wheels on a kitchen or lab floor. grass: high friction, bumps of a centimetre
#: or so, and wheels that sink in (report 9.3: "more torque was needed to move the wheels").
PRESETS = {
    "flat": GroundSpec(friction=0.8, roughness_m=0.0, rolling_resistance=0.015),
    "grass": GroundSpec(friction=1.1, roughness_m=0.008, rolling_resistance=0.25),
}


def resolve(preset: str, friction: float | None, roughness_m: float | None,
            rolling_resistance: float | None) -> GroundSpec:
    """The preset's coefficients with any overrides (None keeps the preset's value)."""
    base = PRESETS[preset]
    return GroundSpec(base.friction if friction is None else friction,
                      base.roughness_m if roughness_m is None else roughness_m,
                      base.rolling_resistance if rolling_resistance is None else rolling_resistance)


def robot_filter(side: str) -> pymunk.ShapeFilter:
    """Shapes of one half collide with that half's ground only (never with the other half)."""
    import pymunk

    return pymunk.ShapeFilter(categories=ROBOT_BITS[side], mask=GROUND_BITS[side])


def profile(roughness_m: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Heights of a ground strip along the track; flat when ``roughness_m`` is zero."""
    if roughness_m <= 0.0:
        return np.array([TRACK_START_M, TRACK_END_M]), np.zeros(2)
    xs = np.arange(TRACK_START_M, TRACK_END_M + SEGMENT_M, SEGMENT_M)
    heights = _smoothed_noise(rng.standard_normal(len(xs)), WAVELENGTH_M / SEGMENT_M)
    return xs, roughness_m * heights


def _smoothed_noise(white: np.ndarray, width: float) -> np.ndarray:
    """White noise through a Gaussian kernel, rescaled to unit standard deviation."""
    k = np.arange(-3 * int(width), 3 * int(width) + 1)
    kernel = np.exp(-0.5 * (k / (width / 2.0)) ** 2)
    smooth = np.convolve(white, kernel / kernel.sum(), mode="same")
    unit: np.ndarray = (smooth - smooth.mean()) / smooth.std()
    return unit


def add_strip(space: pymunk.Space, side: str, xs: np.ndarray, ys: np.ndarray,
              placed_at_m: float, shift_m: float, friction_scale: float) -> None:
    """Add one side's ground to ``space``: the profile around ``placed_at_m`` (which lands on
    the start line, then moved by ``shift_m``), with flat floor beyond it both ways."""
    import pymunk

    keep = (xs >= placed_at_m - BUILT_BEHIND_M) & (xs <= placed_at_m + BUILT_AHEAD_M)
    px, py = xs[keep] - placed_at_m + shift_m, ys[keep]
    if len(px) < 2:  # flat ground: one segment
        px, py = np.array([shift_m - 1.0, shift_m + 1.0]), np.zeros(2)
    px = np.concatenate([[px[0] - FLAT_FOREVER_M], px, [px[-1] + FLAT_FOREVER_M]])
    py = np.concatenate([[py[0]], py, [py[-1]]]) - GROUND_RADIUS_M
    ground_filter = pymunk.ShapeFilter(categories=GROUND_BITS[side], mask=ROBOT_BITS[side])
    points = list(zip(px.tolist(), py.tolist()))
    for a, b in zip(points[:-1], points[1:]):
        segment = pymunk.Segment(space.static_body, a, b, GROUND_RADIUS_M)
        segment.friction = friction_scale
        segment.filter = ground_filter
        space.add(segment)


def height_at(xs: np.ndarray, ys: np.ndarray, placed_at_m: float) -> float:
    """The ground height at the start line when the robot is put down at ``placed_at_m``."""
    return float(np.interp(placed_at_m, xs, ys))
