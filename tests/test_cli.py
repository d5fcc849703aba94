"""The ``gaitlab`` command: real Hydra composition, runs, sweeps and one-line errors."""

from __future__ import annotations

import json
import signal

import pytest
from mcap.reader import make_reader

from helpers import run_gaitlab, start_gaitlab, wait_for_trials
from gaitlab.recording import read_record, read_trials

SHORT = ("protocol.cycles=1", "protocol.rest_s=0.5")


@pytest.mark.parametrize("override, expected", [
    ("gait=intrp4", "unknown gait 'intrp4' (did you mean 'interp4'?); available: "),
    ("optimiser=nope", "unknown optimiser 'nope'"),
    ("gait.steps=five", "gait.steps"),
    ("gait.steps=0", "gait.steps=0 is out of range"),
    ("budget=0", "budget=0 is out of range"),
    ("protocol.step_period_s=-1", "protocol.step_period_s=-1.0 is out of range"),
    ("nonsense=3", "nonsense"),
    ("gait=[", "overrides look like key=value"),
])
def test_bad_input_is_one_line_exit_2_no_traceback(outside, override, expected):
    result = run_gaitlab(override, "hydra.run.dir=run", cwd=outside)
    assert result.code == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("gaitlab: error: ") and expected in lines[0]
    assert "Traceback" not in result.stderr
    assert not (outside / "run").exists()  # it failed before any trial ran


def test_a_bad_value_inside_a_sweep_fails_before_any_job(outside):
    result = run_gaitlab("-m", "gait=interp4,oss", "budget=1", cwd=outside)
    assert result.code == 2
    assert "unknown gait 'oss' (did you mean 'osc'?)" in result.stderr
    assert not (outside / "multirun").exists()


def test_traceback_on_request(outside):
    result = run_gaitlab("gait=intrp4", cwd=outside, env={"GAITLAB_TRACEBACK": "1"})
    assert result.code != 0
    assert "Traceback" in result.stderr and "UnknownPluginError" in result.stderr


def test_run_prints_a_line_per_trial_and_a_summary_in_physical_units(outside):
    result = run_gaitlab("budget=4", "gait=osc", *SHORT, "hydra.run.dir=run", cwd=outside)
    assert result.code == 0, result.stderr
    lines = result.stdout.splitlines()
    assert [line.split()[1] for line in lines if line.startswith("trial ")] == ["1/4", "2/4", "3/4", "4/4"]
    assert all("eta" in line and "best" in line for line in lines if line.startswith("trial "))
    assert any(line.split()[:1] == ["joint1.amplitude"] and line.endswith("deg") for line in lines)
    assert f"record: {outside / 'run' / 'trials.mcap'}" in result.stdout


def test_the_live_lines_best_is_the_best_trial_told_as_measured_never_a_penalty(outside):
    """A suspect trial penalised with a value above every measured one is no trial's best: each
    line's best is the summary's kind, the best fitness told as measured up to that trial."""
    result = run_gaitlab("budget=6", "optimiser=random", "protocol.cycles=1", "protocol.rest_s=0",
                         "exploits.threshold=0.05", "outcomes.suspect.penalty=1000000", "hydra.run.dir=run", cwd=outside)
    assert result.code == 0, result.stderr
    events = [t.event for t in read_record(outside / "run" / "trials.mcap").trials]
    assert any(e.told == 1e6 for e in events)   # the rule did penalise a trial
    shown = [line.split("best")[1].split()[0] for line in result.stdout.splitlines() if line.startswith("trial ")]
    expected = []
    for k in range(1, len(events) + 1):
        told = [e.fitness for e in events[:k] if e.action.value == "tell" and e.measured]
        expected.append(f"{max(told):.1f}" if told else "-")
    assert shown == expected and "1000000.0" not in "".join(shown)
    recorded = [f"{e.best_so_far:.1f}" if e.best_so_far == e.best_so_far else "-" for e in events]
    assert recorded == expected   # the record's best_so_far is the same best


def test_record_has_every_trial_metadata_and_hydra_output(outside):
    result = run_gaitlab("budget=3", *SHORT, "hydra.run.dir=run", cwd=outside)
    assert result.code == 0, result.stderr
    with open(outside / "run" / "trials.mcap", "rb") as f:
        reader = make_reader(f)
        trials = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/trial"])]
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert [(t["kind"], t["number"]) for t in trials] == [("trial", 1), ("trial", 2), ("trial", 3)]
    assert all(t["outcome"] == "ok" and len(t["policy"]) == 12 for t in trials)
    assert metadata["plugins"].pop("crc32")  # each metadata record carries the CRC of its entries
    assert metadata["plugins"] == {"gait": "interp4 (gaitlab 0.1.0)", "optimiser": "bayes (gaitlab 0.1.0)",
                                   "fitness": "encoder (gaitlab 0.1.0)", "robot": "pymunk (gaitlab 0.1.0)"}
    assert "budget: 3" in metadata["config"]["yaml"]
    assert (outside / "run" / ".hydra" / "config.yaml").is_file()


def test_same_seed_same_run_other_seed_other_run(outside):
    def fitnesses(seed: int, folder: str) -> list[float]:
        result = run_gaitlab("budget=3", f"seed={seed}", *SHORT, f"hydra.run.dir={folder}", cwd=outside)
        assert result.code == 0, result.stderr
        return [t.event.fitness for t in read_trials(outside / folder / "trials.mcap")]

    first, again, other = fitnesses(5, "a"), fitnesses(5, "b"), fitnesses(6, "c")
    assert first == again
    assert first != other


def test_multirun_writes_one_record_per_job(outside):
    result = run_gaitlab("-m", "seed=0,1", "gait=interp3,osc", "budget=2", *SHORT,
                         "hydra.sweep.dir=sweep", cwd=outside)
    assert result.code == 0, result.stderr
    records = sorted((outside / "sweep").glob("*/trials.mcap"))
    assert len(records) == 4
    assert all(len(read_trials(r)) == 2 for r in records)


def test_sigkill_keeps_every_finished_trial(outside):
    proc = start_gaitlab("budget=1000", *SHORT, "hydra.run.dir=run", cwd=outside)
    finished = wait_for_trials(proc, 4)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert finished >= 4
    record = read_record(outside / "run" / "trials.mcap")
    assert not record.complete
    numbers = [t.event.number for t in record.trials]
    assert numbers == list(range(1, len(numbers) + 1)) and len(numbers) >= finished
    assert all(len(t.telemetry.encoder_counts) > 0 for t in record.trials)


def test_ctrl_c_finishes_the_record(outside):
    proc = start_gaitlab("budget=1000", *SHORT, "hydra.run.dir=run", cwd=outside)
    assert wait_for_trials(proc, 2) == 2
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "stopped by Ctrl-C" in err
    record = read_record(outside / "run" / "trials.mcap")
    assert record.complete and len(record.trials) >= 2


def test_ctrl_c_as_the_command_starts_is_one_line_not_a_traceback(outside):
    """The console script imports gaitlab.cli before main() runs; that import takes no NumPy (the
    public names load when used), so a Ctrl-C in the first second lands in main() and its line."""
    import subprocess
    import sys
    import time
    from pathlib import Path

    probe = subprocess.run([sys.executable, "-c", "import sys, gaitlab.cli; "
                            "print([m for m in ('numpy', 'gaitlab.contracts') if m in sys.modules])"],
                           capture_output=True, text=True, timeout=60)
    assert probe.stdout.strip() == "[]", probe.stderr
    script = Path(sys.executable).parent / "gaitlab"   # the installed console script, as a user starts it
    command = [str(script)] if script.exists() else [sys.executable, "-m", "gaitlab"]
    proc = subprocess.Popen([*command, "budget=2", *SHORT, "hydra.run.dir=run"], cwd=outside, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert "stopped by Ctrl-C" in err.splitlines()[-1]
