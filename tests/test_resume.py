"""``gaitlab resume``: a cut-off run goes on as if it had never stopped, in the same record."""

from __future__ import annotations

import shutil
import signal
import subprocess
from pathlib import Path

import pytest
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra

from helpers import run_gaitlab, start_gaitlab, wait_for_trials
from gaitlab import composition, runner
from gaitlab.recording import read_record
from gaitlab.registry import Registry
from gaitlab.resume import resume

SHORT = ("protocol.cycles=1", "protocol.rest_s=0.5")
REGISTRY = Registry.load()
# Past every built-in's first batch (5 random starts, a population of 10, pycma's 11, 10 Sobol
# points), so the resumed asks come from optimiser state built by the replayed tells.
BUDGET, CUT = 16, 12


def compose_run(*overrides: str):
    composition.store_schemas(REGISTRY)
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module=composition.CONFIG_MODULE, version_base=None):
        return compose(config_name=composition.CONFIG_NAME, overrides=list(overrides))


def run_in_process(out: Path, *overrides: str) -> list[int]:
    """Run to the end; return the record's size after each trial (each trial is on disk by then)."""
    sizes: list[int] = []
    cfg = compose_run(*overrides)
    runner.run(cfg, REGISTRY, out, progress=lambda event, _: sizes.append((out / "trials.mcap").stat().st_size))
    return sizes


def trials(path: Path) -> list[tuple[int, list[float], float]]:
    return [(t.event.number, t.event.policy, t.event.fitness) for t in read_record(path).trials]


@pytest.mark.parametrize("optimiser", [name for name in REGISTRY.names("optimiser")  # ite: tests/test_repertoire.py
                                       if REGISTRY.get("optimiser", name).cls.conformance_config() is not None])
def test_resumed_run_asks_what_the_uninterrupted_run_asked(tmp_path, optimiser):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    sizes = run_in_process(whole, f"optimiser={optimiser}", "gait=interp3", f"budget={BUDGET}", "seed=4",
                           "live=false", *SHORT)
    cut.mkdir()
    middle_of_trial = (sizes[CUT - 1] + sizes[CUT]) // 2  # a power cut while trial CUT was being written
    (cut / "trials.mcap").write_bytes((whole / "trials.mcap").read_bytes()[:middle_of_trial])
    assert len(read_record(cut / "trials.mcap").trials) == CUT

    summary = resume(cut, REGISTRY)

    assert trials(cut / "trials.mcap") == trials(whole / "trials.mcap")
    assert summary.recommendation.policy.tolist() == read_record(whole / "trials.mcap").recommendation.policy
    assert read_record(cut / "trials.mcap").complete


def test_sigkill_then_resume_is_the_uninterrupted_run(outside):
    args = ("budget=30", "seed=2", *SHORT)
    proc = start_gaitlab(*args, "hydra.run.dir=killed", cwd=outside, stderr=subprocess.DEVNULL)
    wait_for_trials(proc, 8)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    kept = len(read_record(outside / "killed" / "trials.mcap").trials)
    assert 8 <= kept < 30

    resumed = run_gaitlab("resume", "killed", cwd=outside)
    whole = run_gaitlab(*args, "hydra.run.dir=whole", cwd=outside)

    assert resumed.code == 0 and whole.code == 0, resumed.stderr + whole.stderr
    assert [line.split()[1] for line in resumed.stdout.splitlines() if line.startswith("trial ")] == \
        [f"{k}/30" for k in range(kept + 1, 31)]  # only the missing trials ran
    record = read_record(outside / "killed" / "trials.mcap")
    assert record.complete and record.metadata["resume"]["count"] == "1"
    assert trials(outside / "killed" / "trials.mcap") == trials(outside / "whole" / "trials.mcap")
    assert record.recommendation == read_record(outside / "whole" / "trials.mcap").recommendation
    assert sorted(p.name for p in (outside / "killed").iterdir()) == [".hydra", "gaitlab.log", "trials.mcap"]
    assert "trial 30/30" in (outside / "killed" / "gaitlab.log").read_text()  # the resume's lines are logged too


def test_ctrl_c_then_resume_then_extend(outside):
    proc = start_gaitlab("budget=20", *SHORT, "hydra.run.dir=run", cwd=outside)
    assert wait_for_trials(proc, 3) == 3
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    assert proc.returncode == 130

    assert run_gaitlab("resume", "run", cwd=outside).code == 0
    done = run_gaitlab("resume", "run", cwd=outside)
    assert done.code == 2 and "is complete (20 of 20 trials)" in done.stderr and "budget=" in done.stderr
    extended = run_gaitlab("resume", "run", "budget=24", cwd=outside)
    assert extended.code == 0, extended.stderr
    whole = run_gaitlab("budget=24", *SHORT, "hydra.run.dir=whole", cwd=outside)
    assert whole.code == 0
    assert trials(outside / "run" / "trials.mcap") == trials(outside / "whole" / "trials.mcap")
    assert read_record(outside / "run" / "trials.mcap").metadata["resume"]["count"] == "2"


def test_a_record_of_another_seed_is_refused_and_left_as_it_was(outside):
    assert run_gaitlab("optimiser=hillclimb", "budget=6", *SHORT, "hydra.run.dir=run", cwd=outside).code == 0
    path = outside / "run" / "trials.mcap"
    before = path.read_bytes()
    result = run_gaitlab("resume", "run", "seed=1", "budget=8", cwd=outside)
    assert result.code == 2
    assert result.stderr.count("\n") == 1 and "cannot resume: at trial 1 the optimiser 'hillclimb'" in result.stderr
    assert path.read_bytes() == before


@pytest.mark.parametrize("override, expected", [
    ("budget=abc", "budget=abc is not a whole number; give a whole number"),
    ("robot.noise=maybe", "robot.noise=maybe is not true or false; set robot.noise=true or robot.noise=false "
                          "(`gaitlab robot=pymunk --help` lists"),
    ("robot.locked_joints=1", "robot.locked_joints=1 is not a list; write a list: robot.locked_joints=[1]"),
])
def test_a_bad_override_of_a_resume_is_named_and_the_record_is_not_blamed(tmp_path, override, expected):
    run_in_process(tmp_path, "budget=2", "live=false", *SHORT)
    before = (tmp_path / "trials.mcap").read_bytes()
    result = run_gaitlab("resume", str(tmp_path), override, cwd=tmp_path)
    assert result.code == 2 and expected in result.stderr, result.stderr
    assert "the record's config" not in result.stderr
    assert (tmp_path / "trials.mcap").read_bytes() == before


def test_a_copy_cut_off_by_a_crash_is_discarded_and_the_record_is_intact(tmp_path):
    run_in_process(tmp_path, "budget=4", "live=false", *SHORT)
    path = tmp_path / "trials.mcap"
    partial = tmp_path / ".trials.mcap.partial"
    partial.write_bytes(path.read_bytes()[:500])  # as left by a crash during an earlier resume's copy
    before = trials(path)
    resume(tmp_path, REGISTRY, ["budget=5"])
    assert trials(path)[:4] == before and len(trials(path)) == 5 and not partial.exists()


def test_resume_of_a_folder_without_a_record_is_one_line(outside):
    (outside / "empty").mkdir()
    result = run_gaitlab("resume", "empty", cwd=outside)
    assert result.code == 2 and result.stderr.startswith("gaitlab: error: ") and "holds no trials.mcap" in result.stderr
    missing = run_gaitlab("resume", "empty/nothere", cwd=outside)
    assert missing.code == 2 and "is neither a run folder nor a record" in missing.stderr
    (outside / "empty" / "readme.txt").write_text("not a record")
    not_one = run_gaitlab("resume", "empty/readme.txt", cwd=outside)
    assert not_one.code == 2 and "is not a gaitlab MCAP record" in not_one.stderr
    assert [p.name for p in (outside / "empty").iterdir()] == ["readme.txt"]   # refused, and no gaitlab.log
    shutil.rmtree(outside / "empty")


def test_resume_keeps_a_quiet_run_quiet_unless_told_otherwise(tmp_path):
    runner.run(compose_run("budget=2", "live=false", *SHORT), REGISTRY, tmp_path)
    lines = []
    resume(tmp_path, REGISTRY, ["budget=3"], progress=lambda event, status: lines.append(event.number))
    assert lines == []
    resume(tmp_path, REGISTRY, ["budget=4", "live=true"], progress=lambda event, status: lines.append(event.number))
    assert lines == [4]
