"""Adapting on the board from a map built in simulation (docs/adaptation.md), with the real parts:
``gaitlab repertoire`` on pymunk, then ``optimiser=ite`` on ``robot=serial`` against the host-built
firmware on a pseudo-terminal with the operator console, cut by Ctrl-C, ``gaitlab resume``d,
reported, played on the board again and replayed (``robot=replay``).

The map is tiny (one batch of one-cycle, 20-step trials) and built once for the module; so is the
board run, which every test reads and none changes.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from firmware_support import Scripted, Simulator
from gaitlab.events import Outcome
from gaitlab.plugins.optimisers.ite import IteConfig
from gaitlab.plugins.robots.serial.protocol import Cmd
from gaitlab.recording import read_record
from gaitlab.repertoire import load
from helpers import refusal, run_gaitlab

# the map's trials and the board's measure the same (steps, cycles, step period); the rest after a
# trial does not, so the board's may be shorter than the simulator's
MEASURING = ("protocol.steps=20", "protocol.cycles=1")
MAP = ("repertoire", "gait=interp4", "robot=pymunk", "repertoire.evaluations=32", "repertoire.workers=1",
       *MEASURING, "protocol.rest_s=0.5")
# never stopping early, so the Ctrl-C has a trial to cut and the resume trials to run
ADAPT = ("gait=interp4", "optimiser=ite", "budget=4", "optimiser.stop_fraction=0", *MEASURING, "protocol.rest_s=0",
         "console.review_s=0", "robot.backoff_s=0.1")
FIRST = "gaitlab: stopping after the trial in flight (Ctrl-C again: rest pose and stop now)"


@dataclass
class BoardRun:
    folder: Path       # the working folder: maps/interp4 (the map), run (the board run)
    map: Path
    run: Path
    cut: object        # the record as the Ctrl-C left it
    stopped: list[str]  # the cut run's stderr


@pytest.fixture(scope="module")
def board_run(sim_binary, tmp_path_factory) -> BoardRun:
    folder = tmp_path_factory.mktemp("adapt")
    built = run_gaitlab(*MAP, "hydra.run.dir=maps/interp4", cwd=folder)
    assert built.code == 0, built.stderr
    with pytest.MonkeyPatch.context() as env:
        env.setenv("XDG_CONFIG_HOME", str(folder / "config"))   # no calibrated limits from the user's home
        board = Simulator(sim_binary, folder / "ttyGAITLAB", wire=folder / "wire.log").start()
        made: list[Scripted] = []
        try:
            run = folder / "run"
            op = Scripted(["optimiser.repertoire=maps/interp4", *ADAPT, "robot=serial", f"robot.port={board.link}",
                           f"hydra.run.dir={run}"], folder, use_pty=True)
            made.append(op)
            assert "trial 1/4" in op.expect("[ready]")
            op.send("")
            assert "trial 2/4" in op.expect("[ready]")
            mark = len(board.wire_log()) - 1
            op.send("")
            board.wait_wire(lambda w: w.way == ">" and w.command in (Cmd.play, Cmd.set_servo), after=mark)
            op.interrupt()                                  # Ctrl-C while trial 2 moves
            assert op.expect_error("gaitlab: stopping") == FIRST
            assert op.finish(timeout=30) == 130
            stopped = op.drain_errors()
            cut = read_record(run / "trials.mcap")

            again = Scripted(["resume", str(run)], folder, use_pty=False)   # the operator's input is a pipe
            made.append(again)
            deadline = time.monotonic() + 60
            while again.proc.poll() is None and time.monotonic() < deadline:
                try:
                    again.expect("[ready]", timeout=2)
                except AssertionError:
                    continue
                again.send("")
            assert again.finish(timeout=30) == 0, again.drain_errors()
        finally:
            for process in made:
                process.kill()
            board.stop()
    return BoardRun(folder, folder / "maps" / "interp4", run, cut, stopped)


def events(record) -> list[tuple]:  # type: ignore[no-untyped-def]
    return [(e.event.kind, e.event.number, e.event.attempt, e.event.policy, e.event.fitness, e.event.outcome,
             e.event.told) for e in record.events]


def test_a_map_built_on_the_simulator_adapts_on_the_board_through_a_ctrl_c_and_a_resume(board_run):
    assert board_run.stopped[-1] == (f"gaitlab: stopped by Ctrl-C after 2 trials; every finished trial is in "
                                     f"{board_run.run}/trials.mcap; `gaitlab resume {board_run.run}` continues")
    assert not [line for line in board_run.stopped if "Traceback" in line]
    assert [t.event.number for t in board_run.cut.trials] == [1, 2]    # the trial in flight finished

    record = read_record(board_run.run / "trials.mcap")
    assert [t.event.number for t in record.trials] == [1, 2, 3, 4] and not record.attempts
    assert [(t.event.policy, t.event.fitness) for t in record.trials[:2]] == \
        [(t.event.policy, t.event.fitness) for t in board_run.cut.trials]   # kept as they were, none repeated
    assert all(t.event.outcome is Outcome.OK for t in record.trials)
    assert record.complete and record.metadata["resume"]["count"] == "1"
    # every trial was one of the map's elites, played on the board as a whole trial
    elites = {tuple(np.round(p, 9)) for p in load(board_run.map).policies}
    assert all(tuple(np.round(t.event.policy, 9)) in elites for t in record.trials)
    for trial in record.trials:
        info = trial.telemetry.info
        assert info["steps_played"] + info["skipped_steps"] == 20 and info["skipped_steps"] <= 2
    assert record.recommendation is not None
    assert tuple(np.round(record.recommendation.policy, 9)) in elites


def test_the_run_reports_and_its_recommendation_plays_on_the_board(board_run, board, scripted, tmp_path):
    reported = run_gaitlab("report", str(board_run.run), "--out", str(tmp_path / "report"), cwd=tmp_path)
    assert reported.code == 0, reported.stderr
    assert "| optimiser | ite |" in (tmp_path / "report" / "report.md").read_text()

    op = scripted(["play", str(board_run.run), "--repeat", "2", "robot=serial", f"robot.port={board.link}",
                   "console.review_s=0", "--out", str(tmp_path / "played")], tmp_path, use_pty=True)
    for repeat in (1, 2):
        assert f"repeat {repeat}/2" in op.expect("[ready]")
        op.send("")
    assert op.finish(timeout=30) == 0, op.drain_errors()
    played = read_record(tmp_path / "played" / "trials.mcap")
    assert [p.event.outcome for p in played.plays] == [Outcome.OK, Outcome.OK]
    recommended = read_record(board_run.run / "trials.mcap").recommendation.policy
    assert all(p.event.policy == recommended for p in played.plays)


def replay(board_run: BoardRun, folder: Path, *overrides: str):  # type: ignore[no-untyped-def]
    result = run_gaitlab("robot=replay", f"robot.log={board_run.run / 'trials.mcap'}", *overrides,
                         f"hydra.run.dir={folder}", cwd=board_run.folder)
    assert result.code == 0, result.stderr
    return read_record(folder / "trials.mcap"), result


def test_the_replay_reproduces_the_board_run_also_when_it_names_the_logged_optimiser(board_run, tmp_path):
    logged = read_record(board_run.run / "trials.mcap")
    again, result = replay(board_run, tmp_path / "plain")
    assert events(again) == events(logged)
    assert again.recommendation == logged.recommendation
    assert "replay: answers 4 logged, 0 repeat, 0 nearest" in result.stdout
    # naming the log's own optimiser keeps its logged settings (stop_fraction=0 among them)
    named, _ = replay(board_run, tmp_path / "named", "optimiser=ite")
    assert events(named) == events(logged) and named.recommendation == logged.recommendation
    assert "stop_fraction: 0.0" in named.config_yaml


def test_a_replay_sets_the_logged_optimiser_s_settings_so_a_moved_map_is_found(board_run, tmp_path):
    logged = read_record(board_run.run / "trials.mcap")
    moved = board_run.folder / "maps" / "moved"
    shutil.move(board_run.map, moved)
    try:
        gone = refusal(run_gaitlab("robot=replay", f"robot.log={board_run.run / 'trials.mcap'}",
                                   f"hydra.run.dir={tmp_path / 'gone'}", cwd=board_run.folder))
        assert str(board_run.map) in gone
        again, result = replay(board_run, tmp_path / "moved", "optimiser.repertoire=maps/moved")
    finally:
        shutil.move(moved, board_run.map)
    assert events(again) == events(logged) and again.recommendation == logged.recommendation
    assert f"repertoire: {moved}" in again.config_yaml


def test_a_sweep_of_the_replay_over_a_setting_of_the_logged_optimiser(board_run, tmp_path):
    """``gaitlab -m robot=replay robot.log=RUN optimiser.kappa=...``: each job is the logged run with
    one setting of its optimiser changed; the logged value's job reproduces the run."""
    result = run_gaitlab("-m", "robot=replay", f"robot.log={board_run.run / 'trials.mcap'}",
                         f"optimiser.kappa={IteConfig().kappa},5", f"hydra.sweep.dir={tmp_path / 'sweep'}",
                         cwd=board_run.folder)   # the run's own kappa (the default), then another
    assert result.code == 0, result.stderr
    logged = read_record(board_run.run / "trials.mcap")
    same, other = (read_record(tmp_path / "sweep" / job / "trials.mcap") for job in ("0", "1"))
    assert events(same) == events(logged) and same.recommendation == logged.recommendation
    assert "kappa: 5.0" in other.config_yaml and "stop_fraction: 0.0" in other.config_yaml
