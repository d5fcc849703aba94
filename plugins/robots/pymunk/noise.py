"""Per-trial noise: what makes the same policy score differently from trial to trial.

Each trial's draws come from ``np.random.SeedSequence([seed, trial_index])`` alone, so a
trial's noise depends on the run seed and the trial number and on nothing that ran before
(a resumed or replayed run sees the same noise). With noise off every value is nominal and
the simulation is deterministic: the same seed and table give bit-identical telemetry.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: scale factors never go below this, however wide the configured spread
MIN_SCALE = 0.2
#: how far along the ground strip a person may put the robot down (m); matters on rough ground
PLACEMENT_SPAN_M = 4.0


@dataclass(frozen=True)
class NoiseSpread:
    """Relative standard deviations of the drawn scales, and the placement span on rough ground."""

    friction: float = 0.0
    servo: float = 0.0
    encoder: float = 0.0
    placement_span_m: float = 0.0
    cable_n: float = 0.0


@dataclass(frozen=True)
class TrialNoise:
    """The noise of one trial. Per side: ``(left, right)``; per servo: in the model's joint order."""

    friction_scale: tuple[float, float]
    servo_speed_scale: tuple[float, ...]
    servo_torque_scale: tuple[float, ...]
    encoder_scale: tuple[float, float]
    encoder_phase: tuple[float, float]
    frame_phase_steps: int
    ground_offset_m: float
    cable_n: float = 0.0

    def info(self) -> dict[str, object]:
        """The drawn values as plain lists and numbers (for ``Telemetry.info``)."""
        return {key: list(value) if isinstance(value, tuple) else value
                for key, value in asdict(self).items()}


def nominal(servos: int) -> TrialNoise:
    """No noise: every scale 1, encoders half a pulse from an edge, no frame offset."""
    return TrialNoise((1.0, 1.0), (1.0,) * servos, (1.0,) * servos, (1.0, 1.0), (0.5, 0.5), 0, 0.0)


def draw(seed: int, trial_index: int, spread: NoiseSpread, servos: int, frame_steps: int) -> TrialNoise:
    """The noise of trial ``trial_index`` of the run seeded with ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, trial_index]))
    return TrialNoise(
        friction_scale=_pair(_scales(rng, spread.friction, 2)),
        servo_speed_scale=_scales(rng, spread.servo, servos),
        servo_torque_scale=_scales(rng, spread.servo, servos),
        encoder_scale=_pair(_scales(rng, spread.encoder, 2)),
        encoder_phase=_pair(tuple(float(p) for p in rng.random(2))),
        frame_phase_steps=int(rng.integers(frame_steps)),
        ground_offset_m=float(rng.random() * spread.placement_span_m),
        cable_n=float(rng.random() * 2.0 * spread.cable_n),
    )


def _scales(rng: np.random.Generator, sd: float, n: int) -> tuple[float, ...]:
    return tuple(float(max(MIN_SCALE, 1.0 + sd * z)) for z in rng.standard_normal(n))


def _pair(values: tuple[float, ...]) -> tuple[float, float]:
    """One value per wheel (or encoder)."""
    left, right = values
    return left, right
