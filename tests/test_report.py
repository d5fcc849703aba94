"""``gaitlab report``: figures and a Markdown summary of a run and of a multirun."""

from __future__ import annotations

import re

from PIL import Image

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
    markdown = (report / "report.md").read_text()
    assert "| optimiser | hillclimb |" in markdown and "| trials | 6 of 6 |" in markdown
    assert all(f"]({name})" in markdown for name in ("fitness.png", "joints.png", "walk.gif"))
    assert "## Recommendation (best observed" in markdown


def test_multirun_report_has_the_grid_and_a_true_fitness_row_per_cell(outside):
    sweep = run_gaitlab("-m", "optimiser=random,hillclimb", "gait=interp3,osc", "seed=0,1", "budget=3", *SHORT,
                        "live=false", "hydra.sweep.dir=sweep", cwd=outside)
    assert sweep.code == 0, sweep.stderr
    result = run_gaitlab("report", "sweep", cwd=outside)
    assert result.code == 0, result.stderr
    with Image.open(outside / "sweep" / "report" / "grid.png") as image:
        assert image.format == "PNG"
    rows = [line for line in (outside / "sweep" / "report" / "report.md").read_text().splitlines()
            if re.match(r"\| (random|hillclimb) \| (interp3|osc) \| 2 \| -?\d", line)]
    assert len(rows) == 4
    assert all("played again, noise off" in row for row in rows)
    assert len(list((outside / "sweep" / "report" / "truth").glob("*/trials.mcap"))) == 8


def test_report_of_a_folder_without_runs_is_one_line(outside):
    result = run_gaitlab("report", str(outside), cwd=outside)
    assert result.code == 2 and "holds no run" in result.stderr and result.stderr.count("\n") == 1
