"""Sweeps: parallel on local cores (joblib), on a cluster (submitit, tested locally), never for a serial robot."""

from __future__ import annotations

import pytest

from helpers import run_gaitlab
from gaitlab.recording import read_trials

SHORT = ("protocol.cycles=1", "protocol.rest_s=0.5", "live=false")


@pytest.mark.parametrize("launcher", [("hydra/launcher=joblib", "hydra.launcher.n_jobs=2"),
                                      ("hydra/launcher=submitit_local", "hydra.launcher.timeout_min=5")])
def test_parallel_launchers_write_one_record_per_job(outside, launcher):
    result = run_gaitlab("-m", "seed=0,1", "gait=interp3,osc", *launcher, "budget=2", *SHORT,
                         "hydra.sweep.dir=sweep", cwd=outside)
    assert result.code == 0, result.stderr
    records = sorted((outside / "sweep").glob("*/trials.mcap"))
    assert len(records) == 4 and all(len(read_trials(r)) == 2 for r in records)


def test_a_parallel_sweep_has_the_same_trials_as_a_sequential_one(outside):
    for folder, launcher in (("par", ["hydra/launcher=joblib"]), ("seq", [])):
        result = run_gaitlab("-m", "seed=0,1", *launcher, "budget=3", *SHORT, f"hydra.sweep.dir={folder}", cwd=outside)
        assert result.code == 0, result.stderr
    for job in ("0", "1"):
        fitness = [[t.event.fitness for t in read_trials(outside / f / job / "trials.mcap")] for f in ("par", "seq")]
        assert fitness[0] == fitness[1]


@pytest.mark.parametrize("order", ["first", "between", "last"])
def test_minus_m_anywhere_on_the_command_line_runs_the_sweep(outside, order):
    overrides = ["seed=0,1", "budget=1", "protocol.steps=20", *SHORT, "hydra.sweep.dir=sweep"]
    at = {"first": 0, "between": 1, "last": len(overrides)}[order]
    result = run_gaitlab(*overrides[:at], "-m", *overrides[at:], cwd=outside)
    assert result.code == 0, result.stderr
    assert sorted(p.parent.name for p in (outside / "sweep").glob("*/trials.mcap")) == ["0", "1"]


def test_flat_surface_preset_sweeps_the_report_comparison(outside):
    result = run_gaitlab("experiment=flat_surface", "--cfg", "hydra", cwd=outside)
    assert result.code == 0, result.stderr
    assert "optimiser: hillclimb,genetic,bayes" in result.stdout and "gait: interp3,interp4,osc" in result.stdout
    assert "seed: range(10)" in result.stdout and "JoblibLauncher" in result.stdout


@pytest.mark.parametrize("launcher", ["hydra/launcher=joblib", "hydra/launcher=submitit_local"])
def test_a_parallel_sweep_over_the_serial_robot_is_refused_before_any_job(outside, launcher):
    result = run_gaitlab("-m", "seed=0,1", "robot=serial", launcher, "budget=1", "hydra.sweep.dir=sweep", cwd=outside)
    assert result.code == 2
    assert result.stderr.count("\n") == 1 and "robot=serial cannot run in parallel (one port, one robot)" in result.stderr
    assert not (outside / "sweep").exists()


def test_a_sweeps_lines_name_their_job_and_the_sweep_ends_with_the_report_command(outside):
    result = run_gaitlab("-m", "seed=0,1", "gait=interp3", "budget=2", "protocol.cycles=1", "protocol.rest_s=0",
                         "hydra.sweep.dir=sweep", cwd=outside)
    assert result.code == 0, result.stderr
    lines = result.stdout.splitlines()
    assert [line.split("] ")[0] for line in lines if "trial 2/2" in line] == ["[#0 seed=0", "[#1 seed=1"]
    assert lines[-1].startswith("gaitlab: the sweep's records are in sweep; `gaitlab report sweep`")


def test_the_lines_of_a_preset_sweep_name_what_the_preset_sweeps(outside):
    result = run_gaitlab("-m", "experiment=flat_surface", "hydra.sweeper.params.optimiser='hillclimb,genetic'",
                         "hydra.sweeper.params.gait=interp3", "seed=0", "budget=1",   # seed: one value, no sweep
                         "protocol.cycles=1", "protocol.rest_s=0", "live=true", "hydra/launcher=basic",
                         "hydra.sweep.dir=preset", cwd=outside)
    assert result.code == 0, result.stderr
    labels = [line.split("] ")[0] for line in result.stdout.splitlines() if "trial 1/1" in line]
    assert labels == ["[#0 optimiser=hillclimb", "[#1 optimiser=genetic"]


def test_a_job_that_fails_at_connect_is_listed_and_the_sweep_goes_on(outside):
    """Job 0's serial robot has no port (a ConfigError at connect): it says so in its line, and
    job 1 still runs; the sweep ends listing the failure, exit code 2."""
    result = run_gaitlab("-m", "robot=serial,pymunk", "operator=off", "budget=1", *SHORT, "optimiser=random",
                         "hydra.sweep.dir=sweep", cwd=outside)
    assert result.code == 2 and "Traceback" not in result.stderr, result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("gaitlab: error: ")]
    assert len(errors) == 2 and "[#0 robot=serial] robot.port is empty" in errors[0]
    assert "the sweep goes on with its next job" in errors[0]
    assert errors[1].startswith("gaitlab: error: 1 of 2 jobs of the sweep failed: [#0 robot=serial] in ")
    assert "robot.port is empty" in errors[1] and "hydra.run.dir=FOLDER" in errors[1]
    assert len(read_trials(outside / "sweep" / "1" / "trials.mcap")) == 1   # the next job ran
    failed = outside / "sweep" / "0"
    assert "the job failed: robot.port is empty" in (failed / "gaitlab.log").read_text()
    assert not (failed / ".hydra").exists()   # so the mended job can run alone into its folder


def test_a_job_stopped_by_its_outcome_rule_is_listed_and_the_sweep_goes_on(installed_examples, outside):
    result = run_gaitlab("-m", "fitness.after=0,1000", "fitness=nanfit", "budget=2", *SHORT, "optimiser=random",
                         "hydra.sweep.dir=sweep", cwd=outside, extra_path=[installed_examples["gaitlab-faulty"]])
    assert result.code == 2 and "Traceback" not in result.stderr, result.stderr
    assert "1 of 2 jobs of the sweep failed: [#0 fitness.after=0] in " in result.stderr
    assert "outcomes.fault.then=stop" in result.stderr.splitlines()[-1]
    assert len(read_trials(outside / "sweep" / "1" / "trials.mcap")) == 2
    assert read_trials(outside / "sweep" / "0" / "trials.mcap") == []   # kept for `gaitlab resume`
