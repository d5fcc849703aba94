"""The serial robot's safe default servo limits, derived from the simulator's leg geometry.

    python benchmarks/servo_limits.py      # prints the derivation as a Markdown table

The numbers go into the firmware (``default_board_config()`` in
``firmware/lib/gaitlab_core/src/board_config.cpp``) and into ``robot.servo_min_deg`` /
``servo_max_deg`` of ``robot=serial``; ``tests/firmware/test_default_limits.py`` recomputes
them here and fails when either copy differs.

The geometry is :class:`gaitlab.plugins.robots.pymunk.platform.PlatformGeometry` (the report's
Lynxmotion 3DOF legs at the front corners, 106 mm rear wheels) with the leg kinematics of
:mod:`gaitlab.plugins.robots.pymunk.leg`: with servo angles ``s1, s2, s3`` of a left leg,
``q = s1 - 90`` swings the leg forward (> 0), ``a = s2 - 90`` lifts the femur above
horizontal and ``b = s3 - 90`` turns the tibia outward from square to the femur. A right
servo at ``s`` acts as a left one at ``180 - s`` (mirror-image mounts). Per-servo limits are a
box: a joint's bound may not depend on where the other joints are, so each criterion below
holds for the worst pose of the other joints inside their own limits, or, where that would
forbid walking altogether, with them at their centre (said so in the table):

- coxa back: the leg at its longest reach (tibia straight out, femur level) must stay 10 mm in
  front of the rear wheel's front edge in the side view; forward there is nothing to meet (the
  legs at the two front corners point sideways and are parallel when both point forward);
- femur down: pressing the foot into flat ground may lift the hip at most 30 mm (a third of
  its 94 mm height), whatever the tibia does within its limits;
- tibia in: with the femur level, the foot must stay outboard of the femur joint, so the tibia
  never swings in under the coxa servo and the chassis.

Upward and outward the servos' own 0-180 range is the limit: the femur straight up and the
tibia straight out meet nothing. Bounds are rounded to whole degrees towards the safe side.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from gaitlab.plugins.robots.pymunk.platform import PlatformGeometry  # noqa: E402

#: how far the leg stays in front of the rear wheel (m)
WHEEL_CLEARANCE_M = 0.010
#: how far pressing a foot down may lift the hip (m)
MAX_LIFT_M = 0.030
#: servo ids of each joint on the board: 0-2 left.1-3, 3-5 right.1-3; 6-9 spare mounts
LEFT, RIGHT, SPARE = (0, 1, 2), (3, 4, 5), (6, 7, 8, 9)


@dataclass(frozen=True)
class Bound:
    """One derived bound: which servo, which end, the angle and the criterion behind it."""

    joint: str
    end: str
    left_deg: int
    why: str


def hip_height_m(g: PlatformGeometry) -> float:
    """Height of the coxa axis above flat ground with the robot level on its wheels."""
    return g.wheel_radius + 0.001 + g.hip_y  # the chassis centre sits at axle height (platform.Half)


def coxa_back(g: PlatformGeometry) -> Bound:
    longest = g.coxa + g.femur + g.tibia
    room = g.hip_x - (g.axle_x + g.wheel_radius) - WHEEL_CLEARANCE_M
    q = math.degrees(math.asin(min(1.0, room / longest)))
    return Bound("coxa (joint 1)", "back", math.ceil(90 - q),
                 f"longest reach {longest * 1000:.0f} mm swung back keeps {WHEEL_CLEARANCE_M * 1000:.0f} mm "
                 f"in front of the rear wheel ({room * 1000:.0f} mm of room): at most {q:.1f} deg back")


def femur_down(g: PlatformGeometry) -> Bound:
    # Deepest foot for a femur angle a: the tibia hanging straight down (a + b = 0, inside the tibia's limits).
    allowed_depth = hip_height_m(g) - g.foot_radius + MAX_LIFT_M
    a = math.degrees(math.asin(max(-1.0, (g.tibia - allowed_depth) / g.femur)))
    return Bound("femur (joint 2)", "down", math.ceil(90 + a),
                 f"foot at most {allowed_depth * 1000:.0f} mm below the hip (hip {hip_height_m(g) * 1000:.0f} mm "
                 f"up, lift <= {MAX_LIFT_M * 1000:.0f} mm) with the tibia straight down: femur at most "
                 f"{-a:.1f} deg below level")


def tibia_in(g: PlatformGeometry) -> Bound:
    # Femur level (its centre): the foot's reach past the femur joint is femur + tibia * sin(b) >= 0.
    b = math.degrees(math.asin(max(-1.0, -g.femur / g.tibia)))
    return Bound("tibia (joint 3)", "in", math.ceil(90 + b),
                 f"with the femur level the foot stays outboard of the femur joint: tibia at most "
                 f"{-b:.1f} deg in from square")


def derived_bounds(g: PlatformGeometry | None = None) -> list[Bound]:
    g = g or PlatformGeometry()
    return [coxa_back(g), femur_down(g), tibia_in(g)]


def default_limits(g: PlatformGeometry | None = None) -> tuple[list[int], list[int]]:
    """(servo_min_deg, servo_max_deg) for servo ids 0-9: left leg, mirrored right leg, spare 0-180."""
    lows = [b.left_deg for b in derived_bounds(g)]
    servo_min, servo_max = [0] * 10, [180] * 10
    for joint in range(3):
        servo_min[LEFT[joint]] = lows[joint]
        servo_max[RIGHT[joint]] = 180 - lows[joint]  # mirror-image: left s acts as right 180 - s
    return servo_min, servo_max


def main() -> None:
    g = PlatformGeometry()
    print(f"Leg geometry (PlatformGeometry): coxa {g.coxa * 1000:.0f} mm, femur {g.femur * 1000:.0f} mm, "
          f"tibia {g.tibia * 1000:.0f} mm, hip {g.hip_x * 1000:.0f} mm ahead of the chassis centre and "
          f"{hip_height_m(g) * 1000:.0f} mm above the ground, rear axle {g.axle_x * 1000:.0f} mm, "
          f"wheel radius {g.wheel_radius * 1000:.0f} mm.\n")
    print("| joint | bound | left servo | right servo | criterion |")
    print("|---|---|---|---|---|")
    for b in derived_bounds(g):
        print(f"| {b.joint} | {b.end} | >= {b.left_deg} | <= {180 - b.left_deg} | {b.why} |")
    low, high = default_limits(g)
    print(f"\nservo_min_deg = {low}\nservo_max_deg = {high}")


if __name__ == "__main__":
    main()
