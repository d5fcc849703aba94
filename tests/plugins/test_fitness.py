"""The encoder fitness of section 7.3 and the ground-truth distance fitness of section 4."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gaitlab.checks import check_fitness, sample_telemetry
from gaitlab.contracts import Signal, Telemetry
from gaitlab.errors import ConfigError
from gaitlab.plugins.fitness.distance import Distance
from gaitlab.plugins.fitness.encoder import Encoder


def telemetry(counts, pose_x=None) -> Telemetry:
    counts = np.asarray(counts, dtype=np.int64).reshape(-1, 2)
    t = np.arange(1, len(counts) + 1) * 0.1
    signals = {}
    if pose_x is not None:
        x = np.asarray(pose_x, dtype=float)
        signals["pose"] = Signal(np.arange(len(x)) * 0.1, np.column_stack([np.zeros_like(x), x]), ("y_m", "x_m"))
    return Telemetry(t, counts, t.copy(), np.zeros((len(t), 1)), ("leg.1",), signals)


@pytest.mark.parametrize("counts,alpha,expected", [
    ([[10, 12], [400, 380]], 0.05, 780 - 0.05 * 20),
    ([[400, 380]], 0.0, 780.0),
    ([[-100, -50]], 0.05, -150 - 2.5),  # walking backwards scores below standing still
    ([[300, 300]], 1.0, 600.0),
    ([[0, 500]], 1.0, 0.0),  # a spin in place is worth nothing at alpha = 1
])
def test_encoder_fitness_on_known_counts(counts, alpha, expected):
    score = Encoder(Encoder.Config(alpha=alpha)).score(telemetry(counts))
    assert score.value == pytest.approx(expected)
    c1, c2 = counts[-1]
    assert score.terms == pytest.approx({"c1": c1, "c2": c2, "distance": c1 + c2,
                                         "asymmetry_penalty": alpha * abs(c1 - c2)})


def test_encoder_uses_the_final_counts_only():
    assert Encoder().score(telemetry([[900, 900], [10, 10]])).value == 20.0
    assert Encoder().score(telemetry(np.zeros((0, 2)))).value == 0.0


def test_encoder_alpha_defaults_to_the_seed_reports_value():
    assert Encoder().config.alpha == 0.05


def test_distance_is_the_scaled_change_in_x():
    trial = telemetry([[1, 1]], pose_x=[0.10, 0.05, 0.30, 0.35])
    score = Distance().score(trial)
    assert score.value == pytest.approx(250.0)  # millimetres by default
    assert score.terms == pytest.approx({"x_start_m": 0.10, "x_end_m": 0.35, "distance_m": 0.25})
    assert Distance(Distance.Config(scale=1.0)).score(trial).value == pytest.approx(0.25)
    backwards = telemetry([[1, 1]], pose_x=[0.3, 0.1])
    assert Distance().score(backwards).value == pytest.approx(-200.0)


@pytest.mark.parametrize("trial", [
    telemetry([[5, 5]]),
    dataclasses.replace(telemetry([[5, 5]]), signals={"pose": Signal(np.zeros(1), np.zeros((1, 1)), ("y_m",))}),
    telemetry([[5, 5]], pose_x=[]),
], ids=["no-pose", "no-x-column", "empty-pose"])
def test_distance_without_a_pose_says_to_use_the_encoder_fitness(trial):
    with pytest.raises(ConfigError, match=r"records no pose; use fitness=encoder$"):
        Distance().score(trial)


@pytest.mark.parametrize("fitness", [Encoder(), Encoder(Encoder.Config(alpha=2.0)), Distance(),
                                     Distance(Distance.Config(scale=-1.0))], ids=["encoder", "alpha2", "distance", "neg"])
def test_fitness_configs_conform(fitness):
    check_fitness(fitness, sample_telemetry(seed=3))
