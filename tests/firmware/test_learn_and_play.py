"""Learn on the simulator, then play on the robot: ``gaitlab play RUN robot=serial`` against the
host-built firmware on a pseudo-terminal plays what the simulator learnt, and a refused play says why."""

from __future__ import annotations

import numpy as np

from gaitlab.events import Outcome
from gaitlab.recording import read_record
from gaitlab.registry import Registry
from helpers import run_gaitlab

LEARN = ("gait=interp4", "budget=10", "seed=3", "protocol.steps=40", "protocol.cycles=1", "protocol.rest_s=0",
         "protocol.step_period_s=0.02")   # a stall of the shared machine skips half as many steps as at 10 ms
ON_THE_BOARD = ("operator=off", "robot.backoff_s=0.1")


def servo_trace(path) -> list[tuple[int, int]]:  # type: ignore[no-untyped-def]
    return [tuple(int(v) for v in line.split()[1:]) for line in path.read_text().splitlines()]


def is_in_order_within(played: np.ndarray, table: np.ndarray, tolerance: float) -> bool:
    """Every played row is a row of the table, in the table's order (the board skips late steps)."""
    k = 0
    for row in played:
        while k < len(table) and np.abs(table[k] - row).max() >= tolerance:
            k += 1
        if k == len(table):
            return False
        k += 1
    return True


def test_a_gait_learnt_on_the_simulator_plays_on_the_robot(board, outside):
    learnt = run_gaitlab(*LEARN, "hydra.run.dir=run", cwd=outside)
    assert learnt.code == 0, learnt.stderr
    played = run_gaitlab("play", "run", "--repeat", "2", "robot=serial", f"robot.port={board.link}", *ON_THE_BOARD,
                         "--out", "on-robot", cwd=outside)
    assert played.code == 0, played.stdout + played.stderr
    assert "the recommendation played 2 times on robot serial" in played.stdout

    record = read_record(outside / "on-robot" / "trials.mcap")
    assert [p.event.outcome for p in record.plays] == [Outcome.OK, Outcome.OK]
    policy = np.array(read_record(outside / "run" / "trials.mcap").recommendation.policy)
    gait = Registry.load().get("gait", "interp4").cls()
    table = gait.render(policy, 40).angles
    limits = [(49, 180), (59, 180), (46, 180)] * 2  # the platform's, on the simulator as on the robot
    expected = np.column_stack([np.clip(np.round(table[:, j]), *limits[j]) for j in range(6)])
    for play in record.plays:  # what was played: the learnt table, in whole degrees, inside the limits
        skipped = int(play.telemetry.info["skipped_steps"])  # a loaded host can stall the board a step or two
        assert len(play.telemetry.command_deg) + skipped == 40 and skipped <= 4
        assert is_in_order_within(play.telemetry.command_deg, expected, tolerance=1e-6)
    # The board drove the right leg's mirror-mounted servos with 180 - angle, the left ones as they are.
    writes = servo_trace(board.trace)
    assert any(servo == 4 and degrees == int(180 - expected[0, 4]) for servo, degrees in writes)
    assert any(servo == 1 and degrees == int(expected[0, 1]) for servo, degrees in writes)


def test_a_refused_play_says_why_on_screen(board, outside):
    learnt = run_gaitlab(*LEARN, "gait.low_deg=0", "gait.high_deg=30", "hydra.run.dir=run", cwd=outside)
    assert learnt.code == 0, learnt.stderr
    played = run_gaitlab("play", "run", "--repeat", "2", "robot=serial", f"robot.port={board.link}", *ON_THE_BOARD,
                         "limits=refuse", "--out", "refused", cwd=outside)
    assert played.code == 2
    lines = [line for line in played.stdout.splitlines() if line.startswith("repeat ")]
    assert len(lines) == 2 and all("refused -> none:" in line and "outside its limits" in line for line in lines)
    assert "was not played on robot serial; 2 not ok (refused: " in played.stdout
