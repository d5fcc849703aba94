"""Where a run writes: a folder that can be written, a record inside it, and never over another run.

Every check runs before Hydra writes anything, so a refused run leaves the folders as they were.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from helpers import refusal, run_gaitlab, start_gaitlab
from gaitlab.recording import read_record
from gaitlab.runfolder import locked

SHORT = ("budget=1", "protocol.cycles=1", "protocol.rest_s=0", "live=false")


def snapshot(folder: Path) -> dict[str, tuple[bytes, int]]:
    """Every file under ``folder``: its bytes and modification time."""
    return {str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


# ----------------------------------------------------------------------------- odd folders


@contextlib.contextmanager
def read_only(folder: Path):
    """A folder nobody may write in: no write bits, and immutable where we are root (who ignores bits)."""
    folder.chmod(0o555)
    immutable = os.geteuid() == 0 and shutil.which("chattr") is not None
    if immutable and subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode != 0:
        folder.chmod(0o755)
        pytest.skip("running as root on a file system without the immutable attribute: no read-only folder")
    try:
        yield folder
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(folder)], check=True)
        folder.chmod(0o755)


@pytest.mark.parametrize("key", ["hydra.run.dir", "hydra.sweep.dir"])
def test_a_read_only_folder_is_refused(outside, key):
    multirun = ("-m", "seed=0,1") if key == "hydra.sweep.dir" else ()
    locked = outside / "locked"
    locked.mkdir()
    with read_only(locked):
        line = refusal(run_gaitlab(*multirun, *SHORT, f"{key}={locked / 'run'}", cwd=outside))
        assert not any(locked.iterdir())
    assert f"{key}={locked / 'run'}: cannot write in {locked} (" in line
    assert f"choose a folder you can write to, e.g. {key}=outputs/NAME" in line


@pytest.mark.parametrize("key", ["hydra.run.dir", "hydra.sweep.dir"])
def test_a_file_is_not_a_run_folder(outside, key):
    multirun = ("-m", "seed=0,1") if key == "hydra.sweep.dir" else ()
    (outside / "notes.txt").write_text("mine\n")
    line = refusal(run_gaitlab(*multirun, *SHORT, f"{key}=notes.txt", cwd=outside))
    assert f"{key}=notes.txt is a file, not a folder" in line
    line = refusal(run_gaitlab(*multirun, *SHORT, f"{key}=notes.txt/run", cwd=outside))
    assert f"{key}=notes.txt/run is inside notes.txt, which is a file" in line
    assert (outside / "notes.txt").read_text() == "mine\n"


def test_a_folder_under_proc_is_refused(outside):
    line = refusal(run_gaitlab(*SHORT, "hydra.run.dir=/proc/gaitlab-run", cwd=outside))
    assert "hydra.run.dir=/proc/gaitlab-run: cannot write in /proc (" in line


@pytest.mark.parametrize("record", ["../escaped.mcap", "sub/trials.mcap", "/tmp/gaitlab-absolute.mcap", "..", ""])
def test_the_record_is_a_plain_file_name_in_the_run_folder(outside, record):
    line = refusal(run_gaitlab(*SHORT, f"record={record}", "hydra.run.dir=run/inner", cwd=outside))
    assert f"record={record}: a record is a file name inside the run folder (e.g. record=trials.mcap)" in line
    assert not (outside / "run").exists() and not Path("/tmp/gaitlab-absolute.mcap").exists()


# ----------------------------------------------------------------------------- existing runs


def test_a_run_folder_that_holds_a_record_is_left_untouched(outside):
    assert run_gaitlab(*SHORT, "hydra.run.dir=run", cwd=outside).code == 0
    before = snapshot(outside / "run")
    line = refusal(run_gaitlab(*SHORT, "seed=4", "hydra.run.dir=run", cwd=outside))
    assert f"hydra.run.dir=run already holds a run (its record {Path('run/trials.mcap')})" in line
    assert "`gaitlab resume run`" in line
    assert snapshot(outside / "run") == before


def test_a_run_folder_that_holds_a_config_is_left_untouched(outside):
    assert run_gaitlab(*SHORT, "hydra.run.dir=run", cwd=outside).code == 0
    before = snapshot(outside / "run")
    line = refusal(run_gaitlab(*SHORT, "record=other.mcap", "hydra.run.dir=run", cwd=outside))
    assert f"hydra.run.dir=run already holds a run's config ({Path('run/.hydra')})" in line
    assert snapshot(outside / "run") == before


def _killed_before_its_record(outside: Path, folder: str) -> Path:
    """A run SIGKILLed once Hydra has written its config, before the run made its record."""
    for _ in range(5):   # the window is a few hundred ms; poll it closely
        shutil.rmtree(outside / folder, ignore_errors=True)
        proc = start_gaitlab(*SHORT, "seed=6", f"hydra.run.dir={folder}", cwd=outside)
        deadline = time.monotonic() + 60
        saved = outside / folder / ".hydra" / "overrides.yaml"
        while not (saved.exists() and saved.stat().st_size) and time.monotonic() < deadline:
            time.sleep(0.002)
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=30)
        if not (outside / folder / "trials.mcap").exists():
            return outside / folder
    pytest.skip("the run made its record before it could be killed")


def test_a_run_killed_before_it_recorded_a_trial_starts_again_in_its_folder(outside):
    run = _killed_before_its_record(outside, "run")
    resumed = run_gaitlab("resume", "run", cwd=outside)
    assert resumed.code == 2 and "Traceback" not in resumed.stderr
    line = resumed.stderr.strip().splitlines()[-1]
    assert "stopped before it recorded a trial, so nothing is lost and there is nothing to resume" in line
    again = line.split("start it again: ", 1)[1].split()
    assert again[0] == "gaitlab" and "seed=6" in again and again[-1] == "hydra.run.dir=run"
    started = run_gaitlab(*again[1:], cwd=outside)   # the command the line gives
    assert started.code == 0, started.stderr
    assert len(read_record(run / "trials.mcap").trials) == 1


def test_the_command_that_starts_a_killed_run_again_can_be_pasted_into_a_shell(outside):
    (outside / "run" / ".hydra").mkdir(parents=True)
    (outside / "run" / ".hydra" / "overrides.yaml").write_text("- budget=1\n- robot.joint_min_deg=[50, 60, 50]\n")
    line = refusal(run_gaitlab("resume", "run", cwd=outside))
    assert line.endswith("start it again: gaitlab budget=1 'robot.joint_min_deg=[50, 60, 50]' hydra.run.dir=run")


def test_a_run_folder_whose_run_has_not_recorded_yet_is_refused_while_it_lives(outside):
    (outside / "run" / ".hydra").mkdir(parents=True)
    with locked(outside / "run", "gaitlab budget=1 (connecting)"):
        line = refusal(run_gaitlab(*SHORT, "hydra.run.dir=run", cwd=outside))
    assert f"hydra.run.dir=run is in use by gaitlab process {os.getpid()} (gaitlab budget=1 (connecting)" in line
    assert not (outside / "run" / "trials.mcap").exists()


def test_a_sweep_folder_and_its_job_folders_are_left_untouched(outside):
    assert run_gaitlab("-m", "seed=0,1", *SHORT, "hydra.sweep.dir=sweep", cwd=outside).code == 0
    before = snapshot(outside / "sweep")
    line = refusal(run_gaitlab("-m", "seed=0,1", *SHORT, "hydra.sweep.dir=sweep", cwd=outside))
    assert "hydra.sweep.dir=sweep already holds a sweep" in line
    assert snapshot(outside / "sweep") == before

    (outside / "sweep" / "multirun.yaml").unlink()  # the jobs' folders still hold their runs
    before = snapshot(outside / "sweep")
    line = refusal(run_gaitlab("-m", "seed=3,4", *SHORT, "hydra.sweep.dir=sweep", cwd=outside))
    assert "job 0's folder sweep/0 already holds a run" in line
    assert snapshot(outside / "sweep") == before


def test_a_sweep_whose_jobs_would_share_a_folder_is_refused_before_any_job(outside):
    line = refusal(run_gaitlab("-m", "seed=0,1", *SHORT, "hydra.sweep.dir=sweep", "hydra.sweep.subdir=x", cwd=outside))
    assert "hydra.sweep.dir=sweep: jobs 0 and 1 would both write into" in line and "hydra.job.num" in line
    assert not (outside / "sweep").exists()


@pytest.mark.parametrize("subdir", ["../run", "ABSOLUTE"])
def test_a_new_sweep_whose_job_folder_is_a_run_elsewhere_leaves_it_untouched(outside, subdir):
    assert run_gaitlab(*SHORT, "hydra.run.dir=run", cwd=outside).code == 0
    before = snapshot(outside / "run")
    subdir = str(outside / "run") if subdir == "ABSOLUTE" else subdir
    line = refusal(run_gaitlab("-m", "seed=7", *SHORT, "hydra.sweep.dir=new", f"hydra.sweep.subdir={subdir}",
                               cwd=outside))
    assert "job 0's folder" in line and "already holds a run" in line
    assert snapshot(outside / "run") == before and not (outside / "new").exists()


def test_new_job_folders_in_an_existing_folder_run(outside):
    (outside / "sweep").mkdir()
    result = run_gaitlab("-m", "seed=0,1", *SHORT, "hydra.sweep.dir=sweep", "hydra.sweep.subdir=seed${seed}",
                         cwd=outside)
    assert result.code == 0, result.stderr
    assert (outside / "sweep" / "seed0" / "trials.mcap").is_file() and (outside / "sweep" / "seed1").is_dir()
