"""``gaitlab calibrate``: find and save one servo's safe range, with a person watching.

    gaitlab calibrate robot=serial robot.port=/dev/ttyUSB0 --joint left.2

The robot is composed from the overrides as a run's would be (any installed robot whose class
can calibrate; others say they cannot). From the rest pose the joint moves slowly, one step at
a time, first down then up; after each step the operator answers (Enter: further, ``s``: this is
the limit, ``b``: back one step, that is the limit). At the end the limits found are shown and,
once confirmed (or with ``--yes``), saved where the robot keeps them (the serial robot: one file
per board), so later runs of that robot use them. One joint per call: calibrate each in turn.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any, TextIO

from gaitlab.errors import RobotError

if TYPE_CHECKING:
    from gaitlab.contracts import Robot

#: the exit code of a calibration stopped by Ctrl-C: 128 + SIGINT, as shells report it
INTERRUPTED = 130


def main(argv: list[str], stdin: TextIO | None = None, stdout: TextIO | None = None) -> int:
    """The ``gaitlab calibrate`` command."""
    args = _parser().parse_intermixed_args(argv)
    console = _Console(stdin or sys.stdin, stdout or sys.stdout)
    robot = build_robot(args.overrides)
    robot.calibrating = True  # a named limits file is the one this calibration writes
    saved = ""
    try:
        with robot:   # closed however it ends: the board is told to stop and rest
            low, high = robot.calibrate_joint(args.joint, console.ask, console.say)
            console.say(f"[calibrate] {args.joint}: limits [{low:g}, {high:g}] deg")
            if not args.yes and console.ask(f"[ask] save [{low:g}, {high:g}] for {args.joint}? y/n").strip().lower() != "y":
                console.say(f"[calibrate] not saved; {args.joint} keeps its limits")
                return 0
            saved = robot.save_calibration(args.joint, low, high)
    except KeyboardInterrupt:
        # a calibration has no run to resume: say what was kept, and that the robot went to rest
        kept = f"the limits were saved in {saved}" if saved else "nothing was saved"
        print(f"gaitlab calibrate: stopped by Ctrl-C; {kept} and the robot was told to rest", file=sys.stderr)
        return INTERRUPTED
    console.say(f"[calibrate] saved {args.joint} [{low:g}, {high:g}] deg in {saved}; later runs of this robot use them")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gaitlab calibrate",
                                     description="Find and save one servo's safe range, with a person watching.")
    parser.add_argument("overrides", nargs="*", help="the robot, as for a run: robot=serial robot.port=...")
    parser.add_argument("--joint", required=True, help="the joint to calibrate, e.g. left.2")
    parser.add_argument("--yes", action="store_true", help="save the limits found without asking")
    return parser


def build_robot(overrides: list[str]) -> Robot[Any]:
    """The robot the overrides choose, composed and checked as a run's is (not connected)."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    from gaitlab import composition
    from gaitlab.registry import Registry

    registry = Registry.load()
    registry.warn_failures()
    composition.store_schemas(registry)
    composition.check_overrides(overrides, registry)
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module=composition.CONFIG_MODULE, version_base=None):
        cfg = compose(config_name=composition.CONFIG_NAME, overrides=overrides)
    plan = composition.plan(cfg, registry)
    choice = plan.choices["robot"]
    robot: Robot[Any] = choice.info.cls(choice.config, plan.seed)
    return robot


class _Console:
    """The operator's side: lines out, answers in, one per line (a terminal, a pipe or a pty)."""

    def __init__(self, stdin: TextIO | None, stdout: TextIO):
        self.stdin, self.stdout = stdin, stdout

    def say(self, text: str) -> None:
        print(text, file=self.stdout, flush=True)

    def ask(self, prompt: str) -> str:
        self.say(prompt)
        # no input at all (a process started with its stdin closed) ends the calibration as an ended input does
        line = self.stdin.readline() if self.stdin is not None else ""
        if not line:
            raise RobotError("gaitlab calibrate: the operator's input ended before the calibration did; nothing "
                             "was saved and the robot is at rest")
        return line.rstrip("\n")



