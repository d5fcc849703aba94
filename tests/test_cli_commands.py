"""``gaitlab --version``, ``--help`` (commands and the chosen plugins' settings), each command's
own ``--help``, Hydra's own flags, and what the quick commands import."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from importlib import metadata

import pytest

from helpers import refusal, run_gaitlab


def test_version(outside):
    result = run_gaitlab("--version", cwd=outside)
    assert result.code == 0, result.stderr
    assert result.stdout == f"gaitlab {metadata.version('gaitlab')}\n"


def test_help_lists_the_commands_and_the_default_plugins_settings(outside):
    result = run_gaitlab("--help", cwd=outside)
    assert result.code == 0, result.stderr
    out = result.stdout
    commands = out.split("commands:\n", 1)[1].split("\n\n", 1)[0]
    assert [line.split()[0] for line in commands.splitlines()] == ["plugins", "check", "resume", "play", "report", "serve",
                                                                   "repertoire", "calibrate"]
    assert re.search(r"^  gait\.steps=4 +key frames N per cycle  \[2, 64\]$", out, re.M)
    assert re.search(r"^  optimiser\.initial=10 +quasi-random \(Sobol\) policies .*  \[1, 10000\]$", out, re.M)
    assert re.search(r"^  robot\.model=platform +platform: .*  one of platform, crawler$", out, re.M)
    assert re.search(r"^  budget=100 +trials in the run  \[1, 1000000\]$", out, re.M)
    assert re.search(r"^  protocol\.step_period_s=0\.025 +seconds per step  \[0\.001, 10\.0\]$", out, re.M)
    assert "gait=interp4 (gaitlab " in out and "--hydra-help" in out and "--version" in out


def test_help_shows_the_settings_of_the_plugins_the_overrides_choose(outside):
    result = run_gaitlab("gait=osc", "budget=7", "--help", cwd=outside)
    assert result.code == 0, result.stderr
    assert re.search(r"^  gait\.amplitude_high_deg=90\.0 +largest amplitude A_j \(degrees\)  \[0\.0, 180\.0\]$",
                     result.stdout, re.M)
    assert "gait.steps=" not in result.stdout and re.search(r"^  budget=7 ", result.stdout, re.M)


def test_help_of_a_sweep_shows_each_plugin_it_chooses_and_each_swept_value(outside):
    result = run_gaitlab("-m", "gait=interp3,osc", "optimiser=random,cmaes", "seed=0,1", "gait.phase_offset=0.25",
                         "--help", cwd=outside)
    assert result.code == 0, result.stderr
    blocks = re.findall(r"^(gait|optimiser)=(\w+) \(", result.stdout, re.M)
    assert blocks == [("gait", "interp3"), ("gait", "osc"), ("optimiser", "random"), ("optimiser", "cmaes")]
    interp3, osc = result.stdout.split("\ngait=interp3 ")[1].split("\ngait=osc ")
    assert re.search(r"^  gait\.steps=3 ", interp3, re.M) and "gait.steps=" not in osc
    assert re.search(r"^  gait\.amplitude_high_deg=90\.0 ", osc, re.M)
    assert re.search(r"^  gait\.phase_offset=0\.25 ", osc, re.M)   # set for every job: in each block
    assert re.search(r"^  optimiser\.sigma0=", result.stdout, re.M)  # cmaes's own settings
    assert re.search(r"^  seed=0,1 ", result.stdout, re.M)


def test_help_of_a_replay_shows_the_logged_runs_plugins_with_their_logged_settings(outside):
    """A replay runs the log's gait, optimiser and fitness with their logged settings, so its help
    shows those (cmaes with sigma0=0.2 here), not the defaults' (bayes)."""
    quick = ("protocol.steps=20", "protocol.cycles=1", "protocol.rest_s=0", "budget=2")
    ran = run_gaitlab("optimiser=cmaes", "optimiser.sigma0=0.2", "gait=osc", *quick, "hydra.run.dir=run", cwd=outside)
    assert ran.code == 0, ran.stderr
    result = run_gaitlab("robot=replay", "robot.log=run/trials.mcap", "optimiser.popsize=6", "--help", cwd=outside)
    assert result.code == 0, result.stderr
    blocks = re.findall(r"^(gait|optimiser|fitness|robot)=(\w+) \(", result.stdout, re.M)
    assert blocks == [("gait", "osc"), ("optimiser", "cmaes"), ("fitness", "encoder"), ("robot", "replay")], blocks
    assert re.search(r"^  optimiser\.sigma0=0\.2 ", result.stdout, re.M)      # the log's value
    assert re.search(r"^  optimiser\.popsize=6 ", result.stdout, re.M)         # the command line's, on top
    assert re.search(r"^  budget=2 ", result.stdout, re.M) and "optimiser.kappa" not in result.stdout


def test_help_shows_a_setting_that_allows_non_finite_numbers(installed_examples, outside):
    result = run_gaitlab("fitness=straight", "--help", cwd=outside, extra_path=[installed_examples["gaitlab-wave"]])
    assert result.code == 0, result.stderr
    assert re.search(r"^  fitness\.cap=inf +largest fitness told \(inf: no cap\)  \[0\.0, inf\] \(nan and inf "
                     r"allowed\)$", result.stdout, re.M)


def test_help_with_a_typo_is_refused_in_one_line(outside):
    assert "unknown gait 'oss' (did you mean 'osc'?)" in refusal(run_gaitlab("gait=oss", "--help", cwd=outside))


@pytest.mark.parametrize("command", ["plugins", "check", "resume", "play", "report", "calibrate", "serve"])
def test_every_command_has_its_own_help(outside, command):
    result = run_gaitlab(command, "--help", cwd=outside)
    assert result.code == 0, result.stderr
    assert result.stdout.startswith(f"usage: gaitlab {command}")


def test_a_command_with_a_bad_argument_is_refused_in_one_line(outside):
    line = refusal(run_gaitlab("plugins", "everything", cwd=outside))
    assert "gaitlab plugins: unrecognized arguments: everything" in line and "`gaitlab plugins --help`" in line


def test_hydra_own_flags_still_work(outside):
    hydra_help = run_gaitlab("--hydra-help", cwd=outside)
    assert hydra_help.code == 0 and "== Flags ==" in hydra_help.stdout
    job = run_gaitlab("gait=osc", "--cfg", "job", cwd=outside)
    assert job.code == 0 and "budget: 100" in job.stdout and "name: osc" in job.stdout


HEAVY = ("scipy", "sklearn", "cma", "pymunk", "mujoco", "matplotlib", "mcap", "torch", "optuna")


def imported(result) -> set[str]:  # noqa: ANN001
    """Top-level names of the modules a run imported (Python's -X importtime lines on stderr)."""
    return {line.rsplit("|", 1)[1].strip() for line in result.stderr.splitlines() if line.startswith("import time:")}


@pytest.mark.parametrize("args, also_not", [(("plugins",), ("hydra", "omegaconf")),
                                            (("gait=intrp4",), ("hydra", "omegaconf")),
                                            (("--version",), ("hydra", "omegaconf", "gaitlab.registry"))])
def test_quick_commands_import_no_heavy_package(outside, args, also_not):
    """Registering a plugin imports its class, not the numerics or physics it uses when it runs."""
    result = run_gaitlab(*args, cwd=outside, env={"PYTHONPROFILEIMPORTTIME": "1"})
    assert result.code in (0, 2)
    modules = imported(result)
    assert "gaitlab.cli" in modules
    heavy = sorted(m for m in modules if m.split(".")[0] in HEAVY + also_not or m in HEAVY + also_not)
    assert not heavy, f"gaitlab {' '.join(args)} imports {heavy}"


def test_help_into_a_pipe_closed_early_prints_no_traceback(outside):
    """``gaitlab --help | head -1``: the reader stops after one line."""
    shell = subprocess.run(f"{shlex.quote(sys.executable)} -m gaitlab --help | head -1", shell=True, cwd=outside,
                           capture_output=True, text=True, timeout=120)
    assert shell.stdout.startswith("usage: gaitlab") and "Traceback" not in shell.stderr, shell.stderr


@pytest.mark.parametrize("flags", [["--hydra-help"], ["--cfg", "job"]])
def test_what_hydra_prints_into_a_pipe_closed_at_once_prints_no_traceback(outside, flags):
    """``gaitlab --cfg job | true``: the reader is gone before Hydra writes a line."""
    quoted = " ".join(shlex.quote(a) for a in (sys.executable, "-m", "gaitlab", *flags))
    shell = subprocess.run(f"{quoted} | true; echo status ${{PIPESTATUS[0]}} >&2", shell=True, executable="/bin/bash",
                           cwd=outside, capture_output=True, text=True, timeout=120)
    assert "Traceback" not in shell.stderr and "status 0" in shell.stderr, shell.stderr
