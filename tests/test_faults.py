"""Faults that must become outcomes or one-line errors, never lost trials, with real ``gaitlab``
processes: plugins that misbehave mid-run (a real installed distribution), a second process on
one run folder, damaged records, resume overrides that fail, records that hold code, a full
disk, signals and a closed stdout."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import run_gaitlab, start_gaitlab, wait_for_trials
from gaitlab.events import Action, Kind, Outcome, Stage
from gaitlab.recording import Recorder, read_record

FAST = ("gait=interp3", "protocol.steps=40", "protocol.cycles=1", "protocol.rest_s=0", "optimiser=random")


@pytest.fixture
def faulty(installed_examples) -> Path:
    return installed_examples["gaitlab-faulty"]


def one_error_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("gaitlab: error: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


# ----------------------------------------------------------------------------- plugins that misbehave


@pytest.mark.parametrize("plugin, stage, words, fix", [
    ("fitness=nanfit", Stage.FITNESS, "fitness 'nanfit' (gaitlab-faulty 0.3.0) returned nan", "fitness=encoder"),
    ("gait=shortgait", Stage.RENDER, "gait 'shortgait' (gaitlab-faulty 0.3.0) rendered a table of shape (39, 6)",
     "gait.after=100"),
    ("robot=grumpy", Stage.ROBOT, "robot 'grumpy' (gaitlab-faulty 0.3.0) raised ZeroDivisionError", "robot=pymunk"),
])
def test_a_plugin_fault_mid_run_is_an_outcome_the_trials_stay_and_the_run_resumes(outside, faulty, plugin, stage,
                                                                                   words, fix):
    args = (*FAST, "gait=shortgait") if plugin == "gait=shortgait" else FAST
    result = run_gaitlab(plugin, *args, "budget=5", "hydra.run.dir=run", cwd=outside, extra_path=[faulty])
    assert result.code == 2, result.stderr
    line = one_error_line(result.stderr)
    assert words in line and "outcomes.fault.then=stop" in line and "gaitlab resume" in line
    record = read_record(outside / "run" / "trials.mcap")
    assert record.complete and [t.event.number for t in record.trials] == [1, 2]
    fault = record.attempts[0].event
    assert (fault.number, fault.outcome, fault.stage, fault.action) == (3, Outcome.FAULT, stage, Action.STOP)
    if stage is Stage.FITNESS:  # the robot moved: what it measured is kept
        assert len(record.attempts[0].telemetry.encoder_t) > 0

    resumed = run_gaitlab("resume", "run", fix, cwd=outside, extra_path=[faulty])
    assert resumed.code == 0, resumed.stderr
    done = read_record(outside / "run" / "trials.mcap")
    assert [t.event.number for t in done.trials] == [1, 2, 3, 4, 5] and done.recommendation is not None
    assert done.trials[2].event.attempt == 2
    assert [fix] in [h["overrides"] for h in __import__("json").loads(done.metadata["resume"]["history"])]


def test_an_ask_outside_the_cube_is_one_line_naming_the_optimiser(outside, faulty):
    result = run_gaitlab("optimiser=wanderer", *FAST[:-1], "budget=5", "hydra.run.dir=run", cwd=outside,
                         extra_path=[faulty])
    assert result.code == 2
    line = one_error_line(result.stderr)
    assert "optimiser 'wanderer' (gaitlab-faulty 0.3.0) asked a bad policy" in line and "outside the unit cube" in line
    record = read_record(outside / "run" / "trials.mcap")
    assert record.complete and len(record.trials) == 2
    resumed = run_gaitlab("resume", "run", "optimiser.after=100", cwd=outside, extra_path=[faulty])
    assert resumed.code == 0, resumed.stderr
    assert len(read_record(outside / "run" / "trials.mcap").trials) == 5


# ----------------------------------------------------------------------------- one process per run


def test_a_second_process_on_a_live_run_is_refused_naming_the_first(outside):
    proc = start_gaitlab(*FAST, "budget=1000", "protocol.rest_s=0.2", "hydra.run.dir=run", cwd=outside,
                         stderr=subprocess.DEVNULL)
    try:
        assert wait_for_trials(proc, 2) == 2
        before = read_record(outside / "run" / "trials.mcap")
        second = run_gaitlab("resume", "run", cwd=outside)
        assert second.code == 2
        assert f"is in use by gaitlab process {proc.pid}" in one_error_line(second.stderr)
        assert len(read_record(outside / "run" / "trials.mcap").trials) >= len(before.trials)  # not swapped
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    assert proc.returncode == 130
    kept = len(read_record(outside / "run" / "trials.mcap").trials)
    third = run_gaitlab("resume", "run", f"budget={kept + 1}", cwd=outside)  # the lock went with the process
    assert third.code == 0, third.stderr


def test_two_resumes_at_once_cannot_both_drive_the_run(outside):
    assert run_gaitlab(*FAST, "budget=2", "hydra.run.dir=run", cwd=outside).code == 0
    slow = start_gaitlab("resume", "run", "budget=1000", "protocol.rest_s=0.2", cwd=outside, stderr=subprocess.DEVNULL)
    try:
        assert wait_for_trials(slow, 1) == 1
        other = run_gaitlab("resume", "run", "budget=40", cwd=outside)
        assert other.code == 2 and "is in use by gaitlab process" in one_error_line(other.stderr)
    finally:
        slow.send_signal(signal.SIGINT)
        slow.communicate(timeout=60)
    numbers = [t.event.number for t in read_record(outside / "run" / "trials.mcap").trials]
    assert numbers == list(range(1, len(numbers) + 1)) and len(numbers) >= 3


# ----------------------------------------------------------------------------- damage and resume


def test_resume_after_a_flipped_bit_keeps_every_trial_says_so_and_keeps_the_original(outside):
    assert run_gaitlab(*FAST, "budget=10", "hydra.run.dir=run", cwd=outside).code == 0
    path = outside / "run" / "trials.mcap"
    data = bytearray(path.read_bytes())
    data[data.index(b"protocol") + 20] ^= 0x04  # inside the `gaitlab` metadata record
    path.write_bytes(bytes(data))
    damaged = bytes(data)

    result = run_gaitlab("resume", "run", "budget=12", cwd=outside)

    assert result.code == 0, result.stderr
    assert [line.split()[1] for line in result.stdout.splitlines() if line.startswith("trial ")] == ["11/12", "12/12"]
    assert "was damaged: metadata 'gaitlab'" in result.stderr and "every event that reads is kept" in result.stderr
    kept = [p for p in (outside / "run").iterdir() if p.name.startswith("trials.mcap.damaged-")]
    assert len(kept) == 1 and kept[0].read_bytes() == damaged
    assert [t.event.number for t in read_record(path).trials] == list(range(1, 13))


def test_resume_after_a_damaged_trial_chunk_keeps_the_trials_after_it(outside):
    assert run_gaitlab(*FAST, "budget=8", "hydra.run.dir=run", cwd=outside).code == 0
    path = outside / "run" / "trials.mcap"
    before = read_record(path)
    data = bytearray(path.read_bytes())
    start = data.index(b"\x06", data.index(b"gaitlab.channels"))  # the chunk of trial 2
    data[start + 200] ^= 0x20
    path.write_bytes(bytes(data))
    result = run_gaitlab("resume", "run", "budget=9", cwd=outside)
    assert result.code == 0, result.stderr
    assert "the telemetry of trial 2 attempt 1 was lost" in result.stderr
    after = read_record(path)
    assert [(t.event.number, t.event.policy, t.event.told) for t in after.trials[:8]] == \
        [(t.event.number, t.event.policy, t.event.told) for t in before.trials]
    assert len(after.trials) == 9 and len(after.trials[1].telemetry.encoder_t) == 0


def test_a_resume_override_that_fails_leaves_the_record_untouched(outside):
    assert run_gaitlab(*FAST, "budget=3", "hydra.run.dir=run", cwd=outside).code == 0
    path = outside / "run" / "trials.mcap"
    before = path.read_bytes()
    for bad in ("gait.steps=0", "budget=2", "fitness=nope", "gait.nope=1"):
        result = run_gaitlab("resume", "run", bad, cwd=outside)
        assert result.code == 2, (bad, result.stderr)
        one_error_line(result.stderr)
        assert path.read_bytes() == before
    assert run_gaitlab("resume", "run", "budget=4", cwd=outside).code == 0


def test_a_crafted_saved_config_cannot_move_the_record_out_of_the_run_folder(outside):
    assert run_gaitlab(*FAST, "budget=2", "hydra.run.dir=run", cwd=outside).code == 0
    saved = outside / "run" / ".hydra" / "config.yaml"
    saved.write_text(saved.read_text().replace("record: trials.mcap", "record: ../elsewhere.mcap"))
    result = run_gaitlab("resume", "run", "budget=3", cwd=outside)
    assert result.code == 2 and "a record is a file name inside the run folder" in one_error_line(result.stderr)
    assert not (outside / "elsewhere.mcap").exists()


# ----------------------------------------------------------------------------- a record is data


def rewritten(source: Path, target: Path, config_yaml: str) -> None:
    """``source``'s trials under another config metadata record (as someone editing a record would)."""
    record = read_record(source)
    with Recorder(target, {**record.metadata, "config": {"yaml": config_yaml}}) as recorder:
        for trial in record.trials:
            recorder.write(trial.event, trial.telemetry)


def test_no_interpolation_in_a_record_is_resolved(outside):
    assert run_gaitlab(*FAST, "budget=2", "hydra.run.dir=run", cwd=outside).code == 0
    path = outside / "run" / "trials.mcap"
    config = read_record(path).config_yaml.replace("gait: interp3", "gait: interp3").replace(
        "  legs: 2\n", "  legs: 2\n", 1)
    crafted = config.replace("record: trials.mcap", "record: ${oc.env:GAITLAB_SECRET}")
    (outside / "run2").mkdir()
    rewritten(path, outside / "run2" / "trials.mcap", crafted)
    result = run_gaitlab("resume", "run2", "budget=3", cwd=outside, env={"GAITLAB_SECRET": "hunter2"})
    assert result.code == 0, result.stderr
    written = read_record(outside / "run2" / "trials.mcap").config_yaml
    assert "hunter2" not in written and "${oc.env:GAITLAB_SECRET}" in written


@pytest.mark.parametrize("yaml_text, expected", [
    ("a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
                                                     for p, c in zip("abcdefgh", "bcdefghi")),
     "uses YAML anchors or aliases"),
    ("gait: !!python/object/apply:os.system ['touch PWNED']\n", "has the YAML tag"),
])
def test_a_record_holding_code_or_an_alias_bomb_is_refused_quickly(outside, yaml_text, expected):
    assert run_gaitlab(*FAST, "budget=2", "hydra.run.dir=run", cwd=outside).code == 0
    (outside / "bad").mkdir()
    rewritten(outside / "run" / "trials.mcap", outside / "bad" / "trials.mcap", yaml_text)
    started = time.monotonic()
    result = run_gaitlab("resume", "bad", cwd=outside)
    assert result.code == 2 and expected in one_error_line(result.stderr)
    assert time.monotonic() - started < 30 and not (outside / "PWNED").exists()


# ----------------------------------------------------------------------------- the machine around the run


def small_disk(tmp_path: Path, size: str) -> Path:
    """A tmpfs of ``size`` at ``tmp_path/disk`` (the test is skipped where none can be mounted)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(disk)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here ({mounted.stderr.decode().strip()})")
    return disk


def test_a_full_disk_keeps_every_trial_before_it_and_resume_goes_on_once_there_is_room(tmp_path):
    disk = small_disk(tmp_path, "96k")
    try:
        result = run_gaitlab(*FAST, "budget=200", "hydra.run.dir=disk/run", cwd=tmp_path)
        assert result.code == 2
        assert "is full; every trial before this one is in the record" in one_error_line(result.stderr)
        kept = read_record(disk / "run" / "trials.mcap")
        assert 2 <= len(kept.trials) < 200
        before = (disk / "run" / "trials.mcap").read_bytes()
        for _ in range(2):   # resumed while the disk is still full: one line each time, nothing left behind
            still_full = run_gaitlab("resume", "disk/run", "budget=200", cwd=tmp_path)
            assert still_full.code == 2 and "Traceback" not in still_full.stderr, still_full.stderr
            assert not (disk / "run" / ".trials.mcap.partial").exists()
        assert (disk / "run" / "trials.mcap").read_bytes() == before
        subprocess.run(["mount", "-o", "remount,size=4m", str(disk)], check=True)
        resumed = run_gaitlab("resume", "disk/run", f"budget={len(kept.trials) + 2}", cwd=tmp_path)
        assert resumed.code == 0, resumed.stderr
        done = read_record(disk / "run" / "trials.mcap")
        assert [t.event.number for t in done.trials] == list(range(1, len(kept.trials) + 3))
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


@pytest.fixture
def full_disk(tmp_path) -> Path:
    """A small tmpfs at ``tmp_path/disk``, filled up by ``tmp_path/disk/filler``."""
    disk = small_disk(tmp_path, "64k")
    try:
        with open(disk / "filler", "wb", buffering=0) as filler, pytest.raises(OSError):
            while True:
                filler.write(b"\0" * 4096)
        yield disk
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


@pytest.mark.parametrize("multirun", [False, True])
def test_a_new_run_onto_a_full_disk_is_one_line_and_runs_once_there_is_room(full_disk, multirun):
    where = ["-m", "seed=0,1", "hydra.sweep.dir=disk/sweep"] if multirun else ["hydra.run.dir=disk/run"]
    command = [*where, *FAST, "budget=2", "live=false"]
    line = one_error_line(run_gaitlab(*command, cwd=full_disk.parent).stderr)
    whose = "sweep's" if multirun else "run's"
    assert f"cannot write the {whose} config in " in line and "its disk is full" in line
    assert "run the same command again" in line
    assert not list(full_disk.glob("*/.hydra")) and not list(full_disk.glob("*/multirun.yaml"))
    (full_disk / "filler").unlink()
    subprocess.run(["mount", "-o", "remount,size=8m", str(full_disk)], check=True)
    again = run_gaitlab(*command, cwd=full_disk.parent)
    assert again.code == 0, again.stderr   # the folder was left usable for the same command
    records = sorted(full_disk.glob("sweep/*/trials.mcap") if multirun else [full_disk / "run" / "trials.mcap"])
    assert len(records) == (2 if multirun else 1) and all(len(read_record(r).trials) == 2 for r in records)


@pytest.mark.parametrize("sig, code, name", [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGHUP, 129, "SIGHUP")])
def test_sigterm_and_sighup_stop_as_ctrl_c_does(outside, sig, code, name):
    proc = start_gaitlab(*FAST, "budget=1000", "hydra.run.dir=run", cwd=outside)
    assert wait_for_trials(proc, 2) == 2
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code and f"stopped by {name}" in err and "Traceback" not in err
    record = read_record(outside / "run" / "trials.mcap")
    assert record.complete and len(record.trials) >= 2


def test_a_closed_stdout_does_not_stop_the_run(outside):
    proc = subprocess.Popen([sys.executable, "-m", "gaitlab", *FAST, "budget=12", "hydra.run.dir=run"],
                            cwd=outside, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    proc.stdout.readline()
    proc.stdout.close()  # as `gaitlab ... | head -1` does
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0 and b"Traceback" not in err and b"BrokenPipe" not in err
    assert len(read_record(outside / "run" / "trials.mcap").trials) == 12


@pytest.mark.parametrize("how", ["deleted", "replaced"])
def test_a_record_deleted_or_replaced_under_the_run_is_written_out_again(outside, how):
    proc = start_gaitlab(*FAST, "budget=6", "robot.realtime=2", "hydra.run.dir=run", cwd=outside)
    assert wait_for_trials(proc, 2) == 2
    record = outside / "run" / "trials.mcap"
    record.unlink()
    if how == "replaced":
        record.write_bytes(b"someone else's file")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and "Traceback" not in err
    line = one_error_line(err)
    if how == "deleted":
        assert "was deleted while the run wrote it; it is written there again with every trial" in line
        kept = record
    else:
        assert record.read_bytes() == b"someone else's file"
        kept = Path(line.rsplit(" is ", 1)[1])
        assert kept.parent == outside / "run" and kept.name.startswith("trials.mcap.recovered-")
    saved = read_record(kept)
    assert saved.complete and [t.event.number for t in saved.trials] == [1, 2, 3, 4, 5, 6]
