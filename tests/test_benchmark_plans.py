"""The benchmarks that compose a run's plan do it through composition's public functions.

The benchmarks are not run by the suite (they take minutes to hours); the parts of them that use
gaitlab's API are, so that a change to the API cannot leave a benchmark broken unseen."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture
def benchmarks_importable(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    yield
    for name in ("adaptation", "repertoire_quality", "repertoire_speed", "ite_model", "ite_offline", "adaptation_merge"):
        sys.modules.pop(name, None)


def test_the_map_quality_benchmark_composes_a_damaged_world(benchmarks_importable):
    import repertoire_quality
    from gaitlab.registry import Registry

    plan = repertoire_quality.plan_of(Registry.load(), "gait=interp4", "robot=pymunk", "robot.locked_joints=[3]")
    assert plan.choices["robot"].config.locked_joints == [3]


def test_the_map_speed_benchmark_composes_a_build(benchmarks_importable):
    import repertoire_speed

    plan = repertoire_speed.plan_of("gait=interp4", "robot=pymunk", "repertoire.evaluations=64")
    assert plan.choices["gait"].info.name == "interp4"


def test_the_ite_model_benchmark_runs_only_settings_ite_has(benchmarks_importable):
    import ite_model
    from gaitlab.plugins.optimisers.ite import IteConfig

    keys = {o.split("=")[0].removeprefix("optimiser.") for v in ite_model.VARIANTS.values() for o in v}
    assert keys <= set(IteConfig.__dataclass_fields__), keys


def test_the_offline_ite_benchmark_sets_only_settings_ite_has_in_worlds_that_compose(benchmarks_importable):
    import ite_offline
    from gaitlab.plugins.optimisers.ite import IteConfig
    from gaitlab.registry import Registry

    keys = {k for v in ite_offline.VARIANTS.values() for k in v}
    assert keys <= set(IteConfig.__dataclass_fields__), keys
    registry = Registry.load()
    for name, engine, overrides, _ in ite_offline.CHECK_WORLDS:
        plan = ite_offline.plan_of(registry, "gait=interp4", f"robot={engine}", *overrides)
        assert plan.choices["robot"].info.name == engine, name



def test_the_judge_of_the_benchmarks_scores_a_policy_by_the_mean_of_its_told_trials(benchmarks_importable):
    import numpy as np

    import adaptation
    import repertoire_quality
    from gaitlab.registry import Registry
    from gaitlab.runner import Plugins

    plan = repertoire_quality.plan_of(Registry.load(), "gait=interp4", "robot=pymunk", "protocol.cycles=1")
    judge = adaptation.Judge(plan, 2)
    policy = np.full(Plugins(plan, asks=False).gait.space.dimension, 0.5)
    told = judge.told_values(policy)
    assert len(told) == 2 and judge(policy) == np.mean(told)
    assert judge.told_values(policy) == told   # the judge's worlds are fixed: the same trials again


def test_merging_new_ite_rows_keeps_the_bayes_rows_and_drops_a_ceiling_only_an_old_ite_pick_made(
        benchmarks_importable):
    import adaptation_merge

    def world(ceiling, origin, judged, holds=1.0):
        return {"world": "w", "ceiling": ceiling, "ceiling_from": origin, "judged": judged, "skipped": {},
                "map_holds": holds}
    saved = {"results": [world(90.0, adaptation_merge.RUN_PICK,
                               {"ite": {"15": [90.0]}, "bayes": {"100": [60.0, 70.0]}})]}
    new = {"results": [world(50.0, "long runs", {"ite": {"15": [40.0, 65.0]}}, holds=80.0)]}
    (result,) = adaptation_merge.merged(saved, new)
    assert result["judged"] == {"ite": {"15": [40.0, 65.0]}, "bayes": {"100": [60.0, 70.0]}}
    assert (result["ceiling"], result["ceiling_from"]) == (70.0, adaptation_merge.RUN_PICK)  # the kept bayes pick
    assert result["map_holds"] == 80.0
    kept = adaptation_merge.merged({"results": [world(95.0, "long runs", {})]}, new)[0]
    assert kept["ceiling"] == 95.0   # the long runs' ceiling does not depend on ite
