"""Plugin discovery: real entry points of installed distributions, broken and clashing ones."""

from __future__ import annotations

import sys
from importlib import metadata

import pytest

from helpers import EXAMPLES, run_gaitlab
from gaitlab.errors import UnknownPluginError
from gaitlab.registry import Registry


def test_builtins_register_through_entry_points_of_the_gaitlab_distribution():
    registry = Registry.load()
    builtin = {(i.kind, i.name) for i in registry.all() if i.distribution == "gaitlab"}
    for expected in [("gait", "interp3"), ("gait", "interp4"), ("gait", "osc"), ("fitness", "encoder"),
                     ("optimiser", "random"), ("optimiser", "hillclimb"), ("robot", "pymunk")]:
        assert expected in builtin
    group = metadata.entry_points(group="gaitlab")
    assert {ep.value for ep in group} >= {i.entry_point.split(" = ")[1] for i in registry.all()}


def test_unknown_name_lists_the_available_and_suggests_the_closest():
    with pytest.raises(UnknownPluginError) as info:
        Registry.load().get("optimiser", "hilclimb")
    message = str(info.value)
    assert "did you mean 'hillclimb'?" in message
    assert "random" in message and "hillclimb" in message


def test_broken_plugin_is_one_line_and_the_rest_still_load(installed_examples, outside):
    result = run_gaitlab("plugins", cwd=outside, extra_path=[installed_examples["gaitlab-broken"]])
    assert result.code == 0
    failed = [line for line in result.stdout.splitlines() if line.startswith("failed:")]
    broken = [line for line in failed if "gaitlab-broken" in line]
    assert len(broken) == 1
    assert "'broken = gaitlab_broken'" in broken[0] and "0.0.1" in broken[0]
    assert "No module named 'gaitlab_missing_dependency'" in broken[0]
    assert any(line.split()[:2] == ["gait", "interp4"] for line in result.stdout.splitlines())


def test_a_run_goes_on_beside_a_broken_plugin(installed_examples, outside):
    result = run_gaitlab("budget=1", "protocol.cycles=1", "hydra.run.dir=run", cwd=outside,
                         extra_path=[installed_examples["gaitlab-broken"]])
    assert result.code == 0, result.stderr
    assert sum("gaitlab-broken" in line for line in result.stderr.splitlines()) == 1
    assert (outside / "run" / "trials.mcap").is_file()


def test_two_distributions_with_one_gait_name_is_an_error_naming_both(installed_examples, outside):
    result = run_gaitlab("gait=osc", "budget=1", cwd=outside, extra_path=[installed_examples["gaitlab-clash"]])
    assert result.code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    assert "gaitlab 0.1.0" in lines[0] and "gaitlab-clash 0.3.0" in lines[0] and "'osc'" in lines[0]


def test_a_clash_does_not_stop_runs_that_use_other_names(installed_examples, outside):
    result = run_gaitlab("gait=interp3", "budget=1", "protocol.cycles=1", "hydra.run.dir=run", cwd=outside,
                         extra_path=[installed_examples["gaitlab-clash"]])
    assert result.code == 0, result.stderr


@pytest.fixture
def inline_plugins(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLES / "inline"))
    yield
    for name in ("gaitlab_typo_plugin", "gaitlab_not_a_gait"):
        sys.modules.pop(name, None)


def entry_point(name: str, module: str) -> metadata.EntryPoint:
    return metadata.EntryPoint(name=name, value=module, group="gaitlab")


def test_hook_name_typo_is_reported_not_ignored(inline_plugins):
    registry = Registry.load([entry_point("typo", "gaitlab_typo_plugin"),
                              *metadata.entry_points(group="gaitlab")])
    assert len(registry.failures) >= 1
    typo = [f for f in registry.failures if "typo = gaitlab_typo_plugin" in f]
    assert typo and "gaitlab_gait" in typo[0]
    assert "interp4" in registry.names("gait")


def test_registering_a_non_plugin_class_is_reported(inline_plugins):
    registry = Registry.load([entry_point("fake", "gaitlab_not_a_gait")])
    assert registry.names("gait") == []
    assert "not a subclass of gaitlab.Gait" in registry.failures[0]


def test_errors_cross_a_process_boundary_with_their_message():
    """A sweep's or benchmark's worker process raises; the parent gets the same error and line
    (without __reduce__, unpickling calls the subclass's constructor with the message alone and
    the parent's result thread dies, hanging the pool)."""
    import multiprocessing
    import pickle

    from gaitlab.errors import UnknownPluginError

    error = UnknownPluginError("optimiser", "bayse", ["bayes", "cmaes"])
    again = pickle.loads(pickle.dumps(error))
    assert type(again) is UnknownPluginError and str(again) == str(error)
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        with pytest.raises(UnknownPluginError, match="did you mean 'bayes'"):
            pool.apply(_raise_unknown_optimiser, ("bayse",))


def _raise_unknown_optimiser(name: str) -> None:
    from gaitlab.errors import UnknownPluginError

    raise UnknownPluginError("optimiser", name, ["bayes", "cmaes"])
