"""Bad command lines refused before any trial: one line, exit code 2, the thing and the fix named.

Real ``gaitlab`` processes and real Hydra composition; nothing is written for a refused run.
"""

from __future__ import annotations

import shutil

import pytest

from helpers import refusal, run_gaitlab


def assert_refused_before_any_trial(outside, *args: str) -> str:
    result = run_gaitlab(*args, "hydra.run.dir=run", "hydra.sweep.dir=sweep", cwd=outside)
    line = refusal(result)
    assert not (outside / "run").exists() and not (outside / "sweep").exists()
    return line


# ----------------------------------------------------------------------------- non-finite numbers


@pytest.mark.parametrize("args, key", [
    (("fitness.alpha=nan",), "fitness.alpha"),
    (("outcomes.suspect.penalty=nan",), "outcomes.suspect.penalty"),
    (("optimiser=cmaes", "optimiser.sigma0=nan"), "optimiser.sigma0"),
    (("budget_minutes=nan",), "budget_minutes"),
    (("robot.noise_servo=nan",), "robot.noise_servo"),
    (("protocol.step_period_s=nan",), "protocol.step_period_s"),
    (("outcomes.invalid.penalty=inf",), "outcomes.invalid.penalty"),
    (("gait=osc", "gait.centre_deg=[90,nan,90]"), "gait.centre_deg"),
])
def test_a_non_finite_number_is_refused(outside, args, key):
    line = assert_refused_before_any_trial(outside, *args)
    assert f"{key}=" in line and "is not a finite number" in line and f"set {key} to a number in [" in line


def test_a_setting_may_allow_non_finite_numbers(installed_examples, outside):
    """The example plugin's ``fitness.cap`` says ``finite=False``: inf is its 'no cap'."""
    site = [installed_examples["gaitlab-wave"]]
    common = ("gait=wave", "fitness=straight", "budget=1", "protocol.cycles=1", "protocol.rest_s=0")
    ran = run_gaitlab(*common, "fitness.cap=inf", "hydra.run.dir=capped", cwd=outside, extra_path=site)
    assert ran.code == 0, ran.stderr
    refused = run_gaitlab(*common, "fitness.weight=nan", "hydra.run.dir=run", cwd=outside, extra_path=site)
    assert "fitness.weight=nan is not a finite number" in refusal(refused)


# ----------------------------------------------------------------------------- malformed overrides


def test_an_override_without_a_key(outside):
    line = assert_refused_before_any_trial(outside, "=5")
    assert "'=5' has no key; overrides look like key=value" in line


def test_an_interpolation_of_no_setting(outside):
    line = assert_refused_before_any_trial(outside, "budget=${nosuch}")
    assert "budget=${nosuch}: ${nosuch} names no setting" in line


def test_an_interpolation_of_an_unset_environment_variable(outside, monkeypatch):
    monkeypatch.delenv("GAITLAB_TEST_UNSET", raising=False)
    line = assert_refused_before_any_trial(outside, "seed=${oc.env:GAITLAB_TEST_UNSET}")
    assert "the environment variable GAITLAB_TEST_UNSET is not set" in line
    assert "export GAITLAB_TEST_UNSET=" in line and "${oc.env:GAITLAB_TEST_UNSET,DEFAULT}" in line


def test_a_sweep_without_multirun(outside):
    line = assert_refused_before_any_trial(outside, "gait=interp3,osc")
    assert "'gait=interp3,osc' is a sweep" in line and "add -m" in line


@pytest.mark.skipif(shutil.which("srun") is not None, reason="this machine has SLURM")
def test_the_slurm_launcher_without_slurm(outside):
    line = assert_refused_before_any_trial(outside, "-m", "seed=0,1", "hydra/launcher=submitit_slurm", "budget=1")
    assert "hydra/launcher=submitit_slurm" in line and "no SLURM (no srun on PATH)" in line
    assert "login node" in line and "pip install 'gaitlab[cluster]'" in line


# ----------------------------------------------------------------------------- outcome rules


@pytest.mark.parametrize("args", [("outcomes.refused.retries=2",), ("-m", "seed=0,1", "outcomes.refused.retries=1")])
def test_retries_of_a_refused_trial_are_refused_since_a_refusal_is_never_retried(outside, args):
    line = assert_refused_before_any_trial(outside, *args)
    assert "outcomes.refused.retries=" in line and "a refused trial is never retried" in line
    assert "outcomes.refused.retries=0" in line and "out of range" not in line


def test_retries_of_a_refused_trial_at_0_are_still_accepted(outside):
    ran = run_gaitlab("outcomes.refused.retries=0", "budget=1", "protocol.cycles=1", "protocol.steps=20",
                      "protocol.rest_s=0", "optimiser=random", "hydra.run.dir=run", cwd=outside)
    assert ran.code == 0, ran.stderr


# ----------------------------------------------------------------------------- unknown keys


@pytest.mark.parametrize("args, expected", [
    (("+foo=1",), "unknown setting foo; `gaitlab --help` lists the settings"),
    (("foo=1",), "unknown setting foo; `gaitlab --help` lists the settings"),
    (("gait.foo=1",), "unknown setting gait.foo; `gaitlab gait=interp4 --help` lists the settings of gait interp4"),
    (("+gait.foo=1",), "unknown setting gait.foo; `gaitlab gait=interp4 --help`"),
    (("gait.stpes=5",), "unknown setting gait.stpes (did you mean 'gait.steps'?)"),
    (("optimiser=cmaes", "optimiser.sigma=0.2"), "unknown setting optimiser.sigma (did you mean 'optimiser.sigma0'?)"),
    (("gait=osc", "gait.steps=3"), "unknown setting gait.steps; `gaitlab gait=osc --help`"),
    (("-m", "gait=interp4,osc", "gait.steps=3"), "unknown setting gait.steps; `gaitlab gait=osc --help`"),
    (("hydra.run.dirr=x",), "unknown setting hydra.run.dirr (did you mean 'hydra.run.dir'?)"),
    (("+budget=3",), "budget is already a setting; set it without the +: budget=3"),
    (("~gait.steps",), "gait.steps cannot be removed"),
])
def test_an_unknown_key_is_refused_like_a_typo(outside, args, expected):
    line = assert_refused_before_any_trial(outside, *args)
    assert expected in line
    assert "To append" not in line and "use +" not in line


@pytest.mark.parametrize("args, expected", [
    (("robot=mujoco", "robot.weak_joints=left.2"),
     "robot.weak_joints=left.2 is not a list; write a list: robot.weak_joints=[left.2] "
     "(`gaitlab robot=mujoco --help` lists what robot.weak_joints takes)"),
    (("robot.caster=maybe",), "robot.caster=maybe is not true or false; set robot.caster=true or robot.caster=false"),
    (("gait.steps=abc",), "gait.steps=abc is not a whole number; give a whole number (`gaitlab --help`"),
    (("budget=2.5",), "budget=2.5 is not a whole number"),
    (("fitness.alpha=x",), "fitness.alpha=x is not a number; give a number"),
    (("robot.locked_joints=[a]",), "robot.locked_joints=[a] holds 'a', which is not a whole number"),
    (("robot.legs=[left]",), "robot.legs=[left] is a list, but robot.legs takes one value"),
    (("robot=serial", "robot.servo_map=[1,2]"), "robot.servo_map=[1,2] is not a map of entries; write entries:"),
    (("protocol=5",), "protocol=5 is not a map of entries; set its entries one by one: protocol.NAME=VALUE"),
])
def test_a_value_of_the_wrong_type_says_what_the_setting_takes(outside, args, expected):
    line = assert_refused_before_any_trial(outside, *args)
    assert expected in line
    assert "ListConfig" not in line and "full_key" not in line


@pytest.mark.parametrize("args", [("-m", "gait=interp3,osc", "--cfg", "job"), ("gait=interp3", "--cfg", "job", "-m"),
                                  ("--cfg=job", "-m", "seed=1,2")])
def test_a_sweep_and_a_printed_config_at_once_is_one_line(outside, args):
    line = assert_refused_before_any_trial(outside, *args)
    assert "-m and --cfg cannot go together" in line and "`gaitlab --cfg job gait=osc seed=1`" in line


def test_a_path_setting_keeps_its_own_words_whatever_the_folder_holds(tmp_path, monkeypatch):
    """robot.limits_file=off means no saved limits, even beside a folder named off."""
    from gaitlab import composition
    from gaitlab.registry import Registry
    from test_outcomes import compose_run

    (tmp_path / "off").mkdir()
    (tmp_path / "limits.json").write_text("{}")
    monkeypatch.chdir(tmp_path)
    off = composition.plan(compose_run("robot=serial", "robot.limits_file=off"), Registry.load())
    assert off.choices["robot"].config.limits_file == "off"
    named = composition.plan(compose_run("robot=serial", "robot.limits_file=limits.json"), Registry.load())
    assert named.choices["robot"].config.limits_file == str(tmp_path / "limits.json")   # a file: absolute
