"""``gaitlab report``: figures and a Markdown summary of a run and of a multirun."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from gaitlab.recording import read_record
from gaitlab.report import JUDGE_SEED
from helpers import run_gaitlab

SHORT = ("protocol.cycles=1", "protocol.rest_s=0.5")


def test_run_report_has_the_fitness_joint_and_walking_figures(outside):
    assert run_gaitlab("optimiser=hillclimb", "budget=6", *SHORT, "hydra.run.dir=run", cwd=outside).code == 0
    result = run_gaitlab("report", "run", cwd=outside)
    assert result.code == 0, result.stderr
    report = outside / "run" / "report"
    for png in ("fitness.png", "joints.png"):
        with Image.open(report / png) as image:
            assert image.format == "PNG" and image.size[0] >= 600
    with Image.open(report / "walk.gif") as gif:
        assert gif.format == "GIF" and gif.n_frames > 10
        first = np.asarray(gif.convert("RGB"), dtype=int)
        gif.seek(gif.n_frames // 2)
        middle = np.asarray(gif.convert("RGB"), dtype=int)
    # the robot moves over the axes drawn once: the frames differ, and only where the robot is
    moved = np.any(first != middle, axis=-1)
    assert 0 < moved.mean() < 0.2
    markdown = (report / "report.md").read_text()
    assert "| optimiser | hillclimb |" in markdown and "| trials | 6 of 6 |" in markdown
    assert all(f"]({name})" in markdown for name in ("fitness.png", "joints.png", "walk.gif"))
    assert "## Recommendation (best observed" in markdown


def test_multirun_report_has_the_grid_and_a_true_fitness_row_per_cell(outside):
    sweep = run_gaitlab("-m", "optimiser=random,hillclimb", "gait=interp3,osc", "seed=0,1", "budget=3", *SHORT,
                        "live=false", "hydra.sweep.dir=sweep", cwd=outside)
    assert sweep.code == 0, sweep.stderr
    result = run_gaitlab("report", "sweep", "--repeats", "3", cwd=outside)
    assert result.code == 0, result.stderr
    report = outside / "sweep" / "report"
    with Image.open(report / "grid.png") as image:
        assert image.format == "PNG"
    assert "judging job 8/8" in result.stderr  # progress, job by job
    rows = [line for line in (report / "report.md").read_text().splitlines()
            if re.match(r"\| (random|hillclimb) \| (interp3|osc) \| 2 \| -?\d", line)]
    assert len(rows) == 4
    assert all(f"mean of 3 noisy trials (seed {JUDGE_SEED})" in row for row in rows)
    truths = sorted((report / "truth").glob("*/trials.mcap"))
    assert len(truths) == 8
    for path in truths:   # each job's true fitness: three trials in the judge's worlds, recorded
        plays = read_record(path).plays
        assert [t.event.number for t in plays] == [1, 2, 3] and len({t.event.fitness for t in plays}) >= 2  # noisy
    # the table's medians are the medians of the recorded means, job by job
    means = {p.parent.name: np.mean([t.event.fitness for t in read_record(p).plays]) for p in truths}
    cells = {p.parent.name: _cell(outside / "sweep" / p.parent.name / "trials.mcap") for p in truths}
    for row in rows:
        cell = (row.split("|")[1].strip(), row.split("|")[2].strip())
        mine = [means[job] for job, c in cells.items() if c == cell]
        assert len(mine) == 2 and f"| {np.median(mine):.1f} [" in row


def test_a_sweep_over_a_setting_is_reported_a_row_per_value_not_pooled_as_seeds(outside):
    sweep = run_gaitlab("-m", "optimiser=random", "robot.friction=0.5,1.0", "gait.steps=4,6", "seed=0,1", "budget=2",
                        *SHORT, "live=false", "hydra.sweep.dir=sweep", cwd=outside)
    assert sweep.code == 0, sweep.stderr
    result = run_gaitlab("report", "sweep", "--repeats", "1", cwd=outside)
    assert result.code == 0, result.stderr
    rows = [line for line in (outside / "sweep" / "report" / "report.md").read_text().splitlines()
            if line.startswith("| random")]
    cells = sorted((row.split("|")[1].strip(), row.split("|")[2].strip(), row.split("|")[3].strip()) for row in rows)
    assert cells == [(f"random robot.friction={f}", f"interp4 gait.steps={n}", "2")
                     for f in ("0.5", "1.0") for n in (4, 6)], rows


def test_the_multirun_judge_counts_every_play_it_measured_and_says_which_were_flagged(outside):
    """roll_share=0 flags every trial as rolled on its own: the judge still measured each play in
    its worlds, so the true fitness is their mean, not "-" from leaving them out."""
    sweep = run_gaitlab("-m", "seed=0", "budget=2", "optimiser=random", *SHORT, "exploits.roll_share=0",
                        "exploits.roll_min_m=0", "live=false", "hydra.sweep.dir=sweep", cwd=outside)
    assert sweep.code == 0, sweep.stderr
    result = run_gaitlab("report", "sweep", "--repeats", "4", cwd=outside)
    assert result.code == 0, result.stderr
    plays = [t.event for t in read_record(outside / "sweep" / "report" / "truth" / "0" / "trials.mcap").plays]
    assert len(plays) == 4 and all(p.outcome.value == "suspect" and p.measured for p in plays)
    row = next(line for line in (outside / "sweep" / "report" / "report.md").read_text().splitlines()
               if line.startswith("| random | interp4 |"))
    assert f"| {np.mean([p.fitness for p in plays]):.1f} [" in row
    assert f"mean of 4 noisy trials (seed {JUDGE_SEED}); 4 suspect, counted as measured" in row


def test_the_judges_basis_says_what_it_could_not_measure():
    from gaitlab.events import Kind, Outcome, TrialEvent
    from gaitlab.report import judged

    def play(number, **fields):
        return TrialEvent(kind=Kind.PLAY, number=number, policy=[0.5], **fields)

    plays = [play(1, fitness=10.0), play(2, fitness=20.0, outcome=Outcome.TOPPLED), play(3, outcome=Outcome.REFUSED)]
    assert judged(plays, "mean of {} noisy trials") == \
        (15.0, "mean of 2 of 3 noisy trials; 1 toppled, counted as measured; 1 refused, not measured")


def test_a_sweep_with_nested_job_folders_and_its_own_record_name_is_reported_and_served(outside):
    from gaitlab.web.follow import Followed

    sweep = run_gaitlab("-m", "gait=interp3,osc", "budget=2", *SHORT, "live=false", "record=other.mcap",
                        "hydra.sweep.dir=nested", "hydra.sweep.subdir=${hydra:runtime.choices.gait}/job", cwd=outside)
    assert sweep.code == 0, sweep.stderr
    records = sorted((outside / "nested").glob("*/job/other.mcap"))
    assert len(records) == 2
    assert sorted(Followed(outside / "nested").records()) == records   # what `gaitlab serve` follows
    result = run_gaitlab("report", "nested", "--repeats", "1", cwd=outside)
    assert result.code == 0, result.stderr
    assert "judging job 2/2: osc/job" in result.stderr
    assert len(list((outside / "nested" / "report" / "truth").glob("*/job/*.mcap"))) == 2   # a judge run each
    single = run_gaitlab("report", str(records[0].parent), "--no-gif", cwd=outside)   # a job alone, by its record= name
    assert single.code == 0, single.stderr


def _cell(record_path):
    """(optimiser, gait) of a job, from its record's composed config."""
    config = yaml.safe_load(read_record(record_path).metadata["config"]["yaml"])
    return config["optimiser"]["name"], config["gait"]["name"]


def test_report_repeats_must_be_a_positive_count(outside):
    result = run_gaitlab("report", str(outside), "--repeats", "0", cwd=outside)
    assert result.code == 2 and "--repeats" in result.stderr and "give 1 or more" in result.stderr


def test_report_of_a_folder_without_runs_is_one_line(outside):
    result = run_gaitlab("report", str(outside), cwd=outside)
    assert result.code == 2 and "holds no run" in result.stderr and result.stderr.count("\n") == 1


def test_a_run_with_penalised_and_refused_trials_reports_what_was_told(outside):
    """A penalised exploit is never the best; refused (unmeasured) trials are listed, not a crash."""
    from gaitlab import runner
    from gaitlab.events import Action, Outcome
    from gaitlab.registry import Registry
    from test_outcomes import FAST, compose_run

    registry = Registry.load()
    cfg = compose_run(*FAST, "optimiser=random", "budget=8", "seed=2", "exploits.enabled=true", "limits=refuse",
                      "exploits.threshold=0.0002", "outcomes.suspect.penalty=-5")
    run = runner.Run(runner.plan(cfg, registry), outside / "run")
    run.robot.joint_limits = lambda: {"left.1": (20.0, 160.0)}  # some random tables go past it
    run.execute()
    events = [t.event for t in read_record(outside / "run" / "trials.mcap").trials]
    refused = [e for e in events if e.outcome is Outcome.REFUSED]
    penalised = [e for e in events if e.action is Action.PENALISE and e.measured]
    assert refused and penalised
    result = run_gaitlab("report", "run", "--no-gif", cwd=outside)
    assert result.code == 0, result.stderr
    markdown = (outside / "run" / "report" / "report.md").read_text()
    told = [e for e in events if e.action is Action.TELL]
    best = max(told, key=lambda e: e.fitness)
    assert f"| best single trial | #{best.number}, fitness (encoder pulses) {best.fitness:.1f} |" in markdown
    for e in refused + penalised:
        assert f"| {e.number} | {e.outcome.value} | {e.action.value} |" in markdown
    again = run_gaitlab("report", "run", "--no-gif", cwd=outside)
    assert again.code == 2 and "already holds a report; give --force" in again.stderr
    assert run_gaitlab("report", "run", "--no-gif", "--force", cwd=outside).code == 0

    # --force replaces a report, never anything else: not the run (nor the record reported), not
    # a folder of runs, not a report a note was added to
    record = (outside / "run" / "trials.mcap").read_bytes()
    (outside / "run" / "report" / "notes.txt").write_text("kept")
    for source, out, kept in (("run", "run", "trials.mcap"), ("run/trials.mcap", "run", "trials.mcap"),
                              ("run", ".", ""), ("run", "run/report", "notes.txt")):
        refused = run_gaitlab("report", source, "--no-gif", "--force", "--out", out, cwd=outside)
        assert refused.code == 2, refused.stderr
        assert f"holds {kept}" in refused.stderr and "which no report writes" in refused.stderr
        assert "Traceback" not in refused.stderr
    assert (outside / "run" / "trials.mcap").read_bytes() == record
    assert (outside / "run" / "report" / "notes.txt").read_text() == "kept"

    # a report killed before its report.md (written last) is a report all the same: --force replaces it
    (outside / "killed").mkdir()
    (outside / "killed" / "fitness.png").write_bytes(b"\x89PNG")
    assert run_gaitlab("report", "run", "--no-gif", "--force", "--out", "killed", cwd=outside).code == 0
    assert (outside / "killed" / "report.md").exists()

    # a report being written into the folder: a second is refused, naming the first
    from gaitlab.runfolder import locked

    (outside / "run" / "report" / "notes.txt").unlink()
    with locked(outside / "run" / "report", "gaitlab report run"):
        busy = run_gaitlab("report", "run", "--no-gif", "--force", cwd=outside)
    assert busy.code == 2 and "run/report is being written by gaitlab process" in busy.stderr, busy.stderr
    assert (outside / "run" / "report" / "report.md").exists()


MUJOCO_SHORT = ("robot=mujoco", "optimiser=random", "budget=2", "protocol.steps=20", "protocol.cycles=1",
                "protocol.rest_s=0.1", "hydra.run.dir=run")


@pytest.fixture(scope="module")
def mujoco_run(tmp_path_factory) -> Path:
    """One short run on robot=mujoco, reported on by the tests below (each into its own folder)."""
    folder = tmp_path_factory.mktemp("mujoco")
    assert run_gaitlab(*MUJOCO_SHORT, cwd=folder).code == 0
    return folder / "run"


def _gl_here() -> bool:
    from gaitlab.plugins.robots.mujoco.engine import headless_backend

    return bool(headless_backend() or os.environ.get("MUJOCO_GL", "").lower() in ("egl", "osmesa", "glfw"))


@pytest.mark.skipif(not _gl_here(), reason="no OpenGL library here (scripts/test installs Debian's EGL and OSMesa)")
def test_a_mujoco_runs_walk_is_drawn_by_mujocos_renderer(mujoco_run, tmp_path):
    result = run_gaitlab("report", str(mujoco_run), "--out", "drawn", cwd=tmp_path)
    assert result.code == 0, result.stderr
    with Image.open(tmp_path / "drawn" / "walk.gif") as gif:
        assert gif.format == "GIF" and gif.size == (480, 300) and gif.n_frames == 21  # every sample of the 0.5 s trial
    assert "walk picture drawn by MuJoCo's renderer" in (tmp_path / "drawn" / "report.md").read_text()


def test_without_opengl_a_mujoco_runs_walk_is_the_schematic(mujoco_run, tmp_path):
    result = run_gaitlab("report", str(mujoco_run), "--out", "schematic", cwd=tmp_path, env={"MUJOCO_GL": "disable"})
    assert result.code == 0, result.stderr
    with Image.open(tmp_path / "schematic" / "walk.gif") as gif:
        assert gif.format == "GIF" and gif.size != (480, 300)  # matplotlib's side view
        assert gif.n_frames == 20  # each command of the 0.5 s trial once
    markdown = (tmp_path / "schematic" / "report.md").read_text()
    assert "walk picture drawn as a schematic: MuJoCo cannot render here (MUJOCO_GL=disable" in markdown


def test_a_report_of_a_run_still_being_written_says_so_not_cut_off(outside):
    from gaitlab.runfolder import locked

    assert run_gaitlab("budget=3", *SHORT, "live=false", "hydra.run.dir=whole", cwd=outside).code == 0
    (outside / "live").mkdir()
    data = (outside / "whole" / "trials.mcap").read_bytes()
    (outside / "live" / "trials.mcap").write_bytes(data[:len(data) * 2 // 3])   # no summary yet, as while it runs
    with locked(outside / "live", "gaitlab budget=3"):
        result = run_gaitlab("report", "live", "--no-gif", cwd=outside)
    assert result.code == 0, result.stderr
    text = (outside / "live" / "report" / "report.md").read_text()
    assert "| record finished | no: it is being written by gaitlab process" in text and "cut off" not in text
    cut = run_gaitlab("report", "live", "--no-gif", "--force", cwd=outside)   # nobody writes it now
    assert cut.code == 0 and "the run was cut off" in (outside / "live" / "report" / "report.md").read_text()
