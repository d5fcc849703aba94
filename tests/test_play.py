"""``gaitlab play``: a run's gait played again, on any robot, and exported as a joint table."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from helpers import refusal, run_gaitlab
from gaitlab.events import Outcome
from gaitlab.recording import read_record
from gaitlab.registry import Registry

SHORT = ("protocol.cycles=1", "protocol.rest_s=0.5")


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("played")
    result = run_gaitlab("budget=8", "gait=osc", "seed=1", *SHORT, "hydra.run.dir=run", cwd=folder)
    assert result.code == 0, result.stderr
    return folder / "run"


def test_play_repeats_the_recommendation_and_reports_mean_and_spread(run_folder):
    result = run_gaitlab("play", str(run_folder), "--repeat", "3", "robot.noise=false", "--out", "p",
                         cwd=run_folder.parent)
    assert result.code == 0, result.stderr
    played = read_record(run_folder.parent / "p" / "trials.mcap")
    recommended = read_record(run_folder / "trials.mcap").recommendation.policy
    assert [(t.event.number, t.event.policy) for t in played.plays] == [(n, recommended) for n in (1, 2, 3)]
    values = {t.event.fitness for t in played.plays}
    assert len(values) == 1  # noise off: the simulator repeats itself exactly
    assert f"fitness mean {values.pop():.1f}, sd 0.0" in result.stdout


def test_play_a_trial_on_another_robot(run_folder):
    log = run_folder / "trials.mcap"
    result = run_gaitlab("play", str(run_folder), "--trial", "7", "--repeat", "2", "robot=replay",
                         f"robot.log={log}", "--out", "q", cwd=run_folder.parent)
    assert result.code == 0, result.stderr
    logged = read_record(log).trials[6].event  # trial 7, as the live lines number it
    played = read_record(run_folder.parent / "q" / "trials.mcap").plays
    assert logged.number == 7 and [t.event.fitness for t in played] == [logged.fitness] * 2
    assert "trial 7 played 2 times on robot replay" in result.stdout


def test_export_the_joint_table_without_a_robot(run_folder):
    cwd = run_folder.parent
    assert run_gaitlab("play", str(run_folder), "--repeat", "0", "--export", "g.csv", cwd=cwd).code == 0
    assert run_gaitlab("play", str(run_folder), "--repeat", "0", "--export", "g.json", cwd=cwd).code == 0
    with open(cwd / "g.csv") as stream:
        rows = list(csv.reader(stream))
    table = json.loads((cwd / "g.json").read_text())
    joints = Registry.load().get("gait", "osc").cls().joints
    assert rows[0] == ["step", "t_s", *(f"{j}_deg" for j in joints)]
    assert len(rows) == 201 and table["steps"] == 200 and table["joints"] == list(joints)
    np.testing.assert_allclose(np.array(rows[1:], dtype=float)[:, 2:], table["angles_deg"], atol=1e-4)
    assert table["policy"] == read_record(run_folder / "trials.mcap").recommendation.policy
    again = run_gaitlab("play", str(run_folder), "--repeat", "0", "--export", "g.csv", cwd=cwd)
    assert again.code == 2 and "g.csv exists; give another file name, or --force" in again.stderr
    assert run_gaitlab("play", str(run_folder), "--repeat", "0", "--export", "g.csv", "--force", cwd=cwd).code == 0


def test_the_export_is_the_table_a_repetition_sends_the_robot_clipped_to_its_limits(run_folder, tmp_path):
    """The recommended osc gait swings past the platform's joint limits: the file holds the
    clipped table the robot played (its /command), not the gait's own angles."""
    result = run_gaitlab("play", str(run_folder), "--repeat", "1", "--export", str(tmp_path / "g.csv"),
                         "--out", str(tmp_path / "p"), cwd=run_folder.parent)
    assert result.code == 0, result.stderr
    with open(tmp_path / "g.csv") as stream:
        exported = np.array(list(csv.reader(stream))[1:], dtype=float)[:, 2:]
    played = read_record(tmp_path / "p" / "trials.mcap").plays[0].telemetry.command_deg
    np.testing.assert_allclose(exported, played[:200], atol=1e-3)  # the record keeps 3 decimals
    policy = np.array(read_record(run_folder / "trials.mcap").recommendation.policy)
    own = Registry.load().get("gait", "osc").cls().render(policy, 200).angles
    assert np.abs(own - exported).max() > 1.0  # the limits changed it
    assert "as robot pymunk would play it (" in result.stdout and "clipped to [" in result.stdout


def test_an_export_under_limits_refuse_of_a_table_beyond_the_limits_is_one_line(run_folder, tmp_path):
    result = run_gaitlab("play", str(run_folder), "--repeat", "0", "--export", str(tmp_path / "g.csv"),
                         "limits=refuse", cwd=run_folder.parent)
    line = refusal(result)
    assert "the robot would not play it: " in line and "outside its limits" in line and "limits=clip" in line
    assert not (tmp_path / "g.csv").exists()


@pytest.mark.parametrize("args, expected", [
    (["--trial", "99"], "--trial 99 is not in the record; it holds trials 1 to 8"),
    (["--export", "g.txt", "--repeat", "0"], "give a file ending in .csv or .json"),
    (["robot=nope"], "unknown robot 'nope'"),
    (["--export", "run/trials.mcap", "--repeat", "0"], "exists; give another file name"),  # never its own record
    (["--export", "nowhere/g.csv", "--repeat", "0"], "the folder nowhere does not exist"),
    (["--export", "run", "--repeat", "0"], "is a folder; give a file name"),
    (["--out", "run", "--repeat", "1"], "already holds files; give a new folder"),
])
def test_play_errors_are_one_line(run_folder, args, expected):
    result = run_gaitlab("play", str(run_folder), *args, cwd=run_folder.parent)
    assert result.code == 2 and result.stderr.startswith("gaitlab: error: ") and expected in result.stderr


def test_a_play_refused_at_connect_leaves_no_empty_play_folder(run_folder, tmp_path):
    result = run_gaitlab("play", str(run_folder), "--repeat", "1", "robot=serial", f"robot.port={tmp_path / 'nope'}",
                         cwd=run_folder.parent)
    assert result.code == 2 and "does not exist" in result.stderr, result.stderr
    assert not (run_folder / "play").exists()


def test_a_flagged_repetition_was_still_played(run_folder, tmp_path):
    """A suspect repetition was measured (the robot played it); only a play that measured nothing exits 2."""
    result = run_gaitlab("play", str(run_folder), "--repeat", "2", "exploits.threshold=0.0001", "--out",
                         str(tmp_path / "flagged"), cwd=run_folder.parent)
    plays = read_record(tmp_path / "flagged" / "trials.mcap").plays
    assert any(p.event.outcome is Outcome.SUSPECT for p in plays)
    assert result.code == 0, result.stdout + result.stderr
    assert "played 2 times on robot pymunk" in result.stdout


@pytest.mark.parametrize("stdin, played", [(None, 0), ("\n", 1)], ids=["stdin closed", "input ends after one"])
def test_a_play_the_end_of_the_consoles_input_stops_short_exits_2_in_one_line(run_folder, tmp_path, stdin, played):
    """The console asks before each repetition; with its input closed (``<&-``) or ended, the play
    stops with fewer repetitions than asked: not what was asked, so exit 2 and one line saying why
    and what to do (the repetitions played are kept in the record)."""
    import os
    import subprocess
    import sys

    out = tmp_path / "p"
    closed = {"preexec_fn": lambda: os.close(0)} if stdin is None else {"input": stdin}
    result = subprocess.run([sys.executable, "-m", "gaitlab", "play", str(run_folder), "--repeat", "3",
                             "operator=on", "console.review_s=0", *SHORT, "--out", str(out)],
                            cwd=run_folder.parent, capture_output=True, text=True, timeout=60, **closed)
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.splitlines() == [
        f"gaitlab: error: stopped (the operator's input ended) after {played} of 3 repetitions (in "
        f"{out / 'trials.mcap'}): the console asks before each one; play from a terminal that answers it, or give "
        f"operator=off when nobody needs to reset the robot"], result.stderr
    assert len(read_record(out / "trials.mcap").plays) == played
