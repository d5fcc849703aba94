"""Every registered plugin of every kind passes the public conformance checks of gaitlab.checks.

The plugins come from ``Registry.load()``, so built-ins added later and third-party distributions
installed in the environment are covered without touching this file. A robot that needs hardware
declares ``conformance_config()`` (a classmethod returning a usable config, or None when none is
available); only then is it skipped, with the reason.
"""

from __future__ import annotations

import dataclasses
import re
import warnings

import numpy as np
import pytest

from gaitlab.checks import (DEFAULT_JOINTS, check_fitness, check_gait, check_optimiser, check_robot, sample_table,
                            sample_telemetry)
from gaitlab.contracts import (Fitness, Gait, JointTable, Optimiser, Parameter, Protocol, Recommendation, Robot, Score,
                               SearchSpace, Telemetry)
from gaitlab.errors import PluginError
from gaitlab.registry import Registry
from gaitlab.settings import setting

REGISTRY = Registry.load()
OWN = {"gait": ["interp3", "interp4", "osc"], "optimiser": ["random", "hillclimb"],
       "fitness": ["encoder", "distance"]}


def plugins(kind: str) -> list:
    found = [pytest.param(info, id=info.name) for info in REGISTRY.all() if info.kind == kind]
    failures = "; ".join(REGISTRY.failures) or "no load failures"
    skip = pytest.mark.skip(reason=f"no {kind} plugin is registered ({failures})")
    return found or [pytest.param(None, id=f"no-{kind}", marks=skip)]


def spaces() -> list:
    """A plain space, and the space of every registered gait with circular parameters."""
    found = [pytest.param(SearchSpace(("x1", "x2", "x3"), (None, None, None)), id="plain")]
    for info in REGISTRY.all():
        if info.kind == "gait" and any(p.period for p in info.cls().parameters):
            found.append(pytest.param(info.cls().space, id=f"periodic-{info.name}"))
    return found


# ----------------------------------------------------------------------------- the registry


@pytest.mark.parametrize("kind", sorted(OWN))
def test_built_in_plugins_are_registered(kind):
    assert set(OWN[kind]) <= set(REGISTRY.names(kind)), REGISTRY.failures


def test_load_failures_name_the_entry_point():
    for line in REGISTRY.failures:  # plugins still being written show up here, not as test errors
        warnings.warn(line)
        assert line.startswith("gaitlab plugin '") and " from distribution " in line


# ----------------------------------------------------------------------------- every plugin


@pytest.mark.parametrize("info", plugins("gait"))
def test_gait_conforms(info):
    check_gait(info.cls())


@pytest.mark.parametrize("space", spaces())
@pytest.mark.parametrize("info", plugins("optimiser"))
def test_optimiser_conforms(info, space):
    check_optimiser(info.cls, space)


@pytest.mark.parametrize("info", plugins("fitness"))
def test_fitness_conforms(info):
    check_fitness(info.cls(), sample_telemetry())


@pytest.mark.parametrize("info", plugins("robot"))
def test_robot_conforms(info):
    factory = getattr(info.cls, "conformance_config", None)
    config = factory() if factory is not None else info.cls.default_config()
    if config is None:
        pytest.skip(f"robot {info.name!r}: conformance_config() returned None (no hardware available)")
    robot = info.cls(config, seed=0)
    joints = tuple(getattr(robot, "joints", None) or DEFAULT_JOINTS)
    check_robot(robot, sample_table(joints, 20), Protocol(steps=20, cycles=1, rest_s=0.1))


# ----------------------------------------------------------------------------- the checks catch breakage
# Small plugins that each break one rule: the checks must name the plugin and that rule.


def rule(kind: str, name: str, text: str) -> str:
    return re.escape(f"{kind} '{name}' breaks the rule '{text}")


class HoldGait(Gait):
    """A correct two-parameter gait: both joints hold their angle all cycle."""

    name = "hold"

    @dataclasses.dataclass
    class Config:
        low_deg: float = setting(0.0, low=-360.0, high=360.0, help="lowest angle")
        high_deg: float = setting(180.0, low=-360.0, high=360.0, help="highest angle")

    @property
    def parameters(self):
        return (Parameter("a", 0.0, 180.0), Parameter("b", 0.0, 180.0))

    @property
    def joints(self):
        return ("j.1", "j.2")

    def table(self, physical, steps):
        return np.tile(physical, (steps, 1))


def gait_variant(name, **methods):
    return type(name, (HoldGait,), {"name": name, **methods})


BROKEN_GAITS = [
    (gait_variant("too-far", table=lambda self, x, n: np.tile(x + 10.0, (n, 1))), "angles stay in the servo range"),
    (gait_variant("extra-row", table=lambda self, x, n: np.tile(x, (n + 1, 1))), "table is steps x joints"),
    (gait_variant("noisy", table=lambda self, x, n: np.tile(x * np.random.uniform(0.5, 1.0), (n, 1))),
     "the same policy renders the same table"),
    (gait_variant("nan", table=lambda self, x, n: np.full((n, 2), np.nan)), "angles are finite"),
    (gait_variant("stretched", table=lambda self, x, n: np.linspace(0.0, 90.0, n)[:, None] + 0.0 * x),
     "the table samples one cycle"),
    (gait_variant("flat", parameters=property(lambda self: (Parameter("a", 5.0, 5.0), Parameter("b", 0, 1)))),
     "low < high"),
    (gait_variant("twins", parameters=property(lambda self: (Parameter("a", 0, 1), Parameter("a", 0, 1)))),
     "parameter names are unique"),
    (gait_variant("no-help", Config=dataclasses.make_dataclass("Config", [("k", int, dataclasses.field(default=1))])),
     "every setting has help"),
    (gait_variant("no-range", Config=dataclasses.make_dataclass(
        "Config", [("k", int, setting(1, help="a number"))])), "numeric settings have a range"),
    (gait_variant("bad-default", Config=dataclasses.make_dataclass(
        "Config", [("k", int, setting(9, low=0, high=3, help="a number"))])), "defaults respect their ranges"),
]


def test_a_correct_gait_passes():
    check_gait(HoldGait())


@pytest.mark.parametrize("cls,broken", BROKEN_GAITS, ids=[c.name for c, _ in BROKEN_GAITS])
def test_check_gait_names_the_broken_rule(cls, broken):
    with pytest.raises(PluginError, match=rule("gait", cls.name, broken)):
        check_gait(cls())


class Seeded(Optimiser):
    name = "seeded"

    @dataclasses.dataclass
    class Config:
        pass

    def ask(self):
        return self.random_policy()

    def _tell(self, policy, value):
        pass


def optimiser_variant(name, **methods):
    return type(name, (Seeded,), {"name": name, **methods})


def _worst(self):
    Seeded.recommend(self)  # raises OptimiserError while there is nothing to recommend
    policy, value = min(self.history, key=lambda pv: pv[1])
    return Recommendation(policy, value, "worst observed")


BROKEN_OPTIMISERS = [
    (optimiser_variant("unseeded", ask=lambda self: np.random.random(self.space.dimension)),
     "the same seed and tells give the same asks"),
    (optimiser_variant("outside", ask=lambda self: 2.0 * self.random_policy()), "asks stay in the unit cube"),
    (optimiser_variant("long", ask=lambda self: self.rng.random(self.space.dimension + 1)),
     "ask() returns a (d,) array"),
    (optimiser_variant("lists", ask=lambda self: self.random_policy().tolist()), "ask() returns a (d,) array"),
    (optimiser_variant("gullible", tell=lambda self, p, v: self.history.append((np.asarray(p), v))),
     "tell() rejects bad input with OptimiserError"),
    (optimiser_variant("worst", recommend=_worst), "recommend() is sensible"),
    (optimiser_variant("eager", recommend=lambda self: Recommendation(np.zeros(3), 0.0)),
     "recommend() before any tell raises OptimiserError"),
]


def test_a_correct_optimiser_passes():
    check_optimiser(Seeded)


@pytest.mark.parametrize("cls,broken", BROKEN_OPTIMISERS, ids=[c.name for c, _ in BROKEN_OPTIMISERS])
def test_check_optimiser_names_the_broken_rule(cls, broken):
    with pytest.raises(PluginError, match=rule("optimiser", cls.name, broken)):
        check_optimiser(cls)


class Constant(Fitness):
    name = "constant"

    @dataclasses.dataclass
    class Config:
        value: float = setting(1.0, low=-10.0, high=10.0, help="the score")

    def score(self, telemetry):
        return Score(float(self.config.value), {"value": float(self.config.value)})


def _mutate(self, telemetry):
    telemetry.encoder_counts[-1] = 0
    return Score(1.0)


def _count(self, telemetry):
    self.calls = getattr(self, "calls", 0) + 1
    return Score(float(self.calls))


BROKEN_FITNESSES = [
    (type("mutates", (Constant,), {"name": "mutates", "score": _mutate}), "score() does not change the telemetry"),
    (type("stateful", (Constant,), {"name": "stateful", "score": _count}), "scores are pure"),
    (type("integer", (Constant,), {"name": "integer", "score": lambda self, t: Score(3)}),
     "the value is a finite float"),
    (type("nan", (Constant,), {"name": "nan", "score": lambda self, t: Score(float("nan"))}),
     "the value is a finite float"),
    (type("int-terms", (Constant,), {"name": "int-terms", "score": lambda self, t: Score(1.0, {"c1": 4})}),
     "terms are finite floats"),
    (type("plain", (Constant,), {"name": "plain", "score": lambda self, t: 1.0}), "score() returns a Score"),
]


def test_a_correct_fitness_passes():
    check_fitness(Constant(), sample_telemetry())


@pytest.mark.parametrize("cls,broken", BROKEN_FITNESSES, ids=[c.name for c, _ in BROKEN_FITNESSES])
def test_check_fitness_names_the_broken_rule(cls, broken):
    with pytest.raises(PluginError, match=rule("fitness", cls.name, broken)):
        check_fitness(cls(), sample_telemetry())


class Replay(Robot):
    """A correct robot without hardware: commands the table, counts one pulse per step."""

    name = "echo"

    @dataclasses.dataclass
    class Config:
        pulses: int = setting(1, low=0, high=100, help="pulses per step")

    def rest(self, seconds):
        pass

    def _run_trial(self, table: JointTable, protocol: Protocol, trial_index: int) -> Telemetry:
        rows = table.steps * protocol.cycles
        t = (np.arange(rows) + 1) * protocol.step_period_s
        counts = np.column_stack([np.arange(1, rows + 1)] * 2).astype(np.int64) * self.config.pulses
        return Telemetry(t, counts, t.copy(), np.tile(table.angles, (protocol.cycles, 1)), table.joints)


def robot_variant(name, change):
    def _run_trial(self, table, protocol, trial_index):
        return change(Replay._run_trial(self, table, protocol, trial_index))
    return type(name, (Replay,), {"name": name, "_run_trial": _run_trial})


def _replace(**fields):
    return lambda telemetry: dataclasses.replace(telemetry, **fields)


BROKEN_ROBOTS = [
    (type("eager", (Replay,), {"name": "eager", "run_trial": lambda self, *a: self._run_trial(*a)}),
     "run_trial() before connect() raises RobotError"),
    (robot_variant("float-counts", lambda t: _replace(encoder_counts=t.encoder_counts * 1.0)(t)),
     "encoder counts are (samples, 2) integers"),
    (robot_variant("backwards", lambda t: _replace(encoder_t=t.encoder_t[::-1].copy())(t)), "times increase from 0"),
    (robot_variant("off-table", lambda t: _replace(command_deg=t.command_deg + 5.0)(t)),
     "commanded joints match the table"),
    (robot_variant("once", lambda t: _replace(command_deg=t.command_deg[:-1], command_t=t.command_t[:-1])(t)),
     "one command row per table row played"),
    (robot_variant("renamed", lambda t: _replace(joints=tuple(j.upper() for j in t.joints))(t)),
     "telemetry joints are the table's"),
]


def test_a_correct_robot_passes():
    check_robot(Replay(), sample_table(DEFAULT_JOINTS, 20), Protocol(steps=20, cycles=2, rest_s=0.1))


@pytest.mark.parametrize("cls,broken", BROKEN_ROBOTS, ids=[c.name for c, _ in BROKEN_ROBOTS])
def test_check_robot_names_the_broken_rule(cls, broken):
    with pytest.raises(PluginError, match=rule("robot", cls.name, broken)):
        check_robot(cls(), sample_table(DEFAULT_JOINTS, 20), Protocol(steps=20, cycles=1, rest_s=0.1))


def test_check_robot_closes_the_robot_after_a_failure():
    robot = BROKEN_ROBOTS[1][0]()
    with pytest.raises(PluginError):
        check_robot(robot, sample_table(DEFAULT_JOINTS, 20), Protocol(steps=20, cycles=1, rest_s=0.1))
    assert not robot.connected
