"""``gaitlab play RUN``: play a run's recommended gait (or one of its trials) again, on any robot.

    gaitlab play outputs/DATE/TIME                          # the recommendation, 5 times, same robot
    gaitlab play RUN --trial 37 --repeat 10 robot=serial robot.port=/dev/ttyUSB0
    gaitlab play RUN --export gait.csv --repeat 0           # the joint table only, no robot

The gait, fitness and protocol are the run's own (from its record); overrides change them or the
robot. Each repetition is an event of kind ``play`` (``RUN/play/DATE_TIME/trials.mcap``),
numbered from 1, so a simulator's per-trial noise differs between repetitions; the summary is
their mean and spread. A repetition the robot refused (a joint beyond its limits) or that went
wrong says why on its line, as in a run. The exported table is one cycle: a row per step, a
column per joint, in degrees, as the robot would be sent it: rounded to its resolution and
clipped to its joint limits (``limits=clip``; under ``limits=refuse`` a table beyond them is
refused, since nothing would be played).
"""

from __future__ import annotations

import argparse
import csv
import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab import console
from gaitlab.composition import RunPlan
from gaitlab.errors import ConfigError
from gaitlab.events import Outcome
from gaitlab.operator import INPUT_ENDED, SIGNAL_EXIT, Operator, interrupts, operator_for
from gaitlab.recording import Record
from gaitlab.registry import Registry
from gaitlab.resume import load_run
from gaitlab.runfolder import command_line, find_record, locked
from gaitlab.runner import Run
from gaitlab.summary import best_told
from gaitlab.trials import Measured


def main(argv: list[str]) -> int:
    """The ``gaitlab play`` command."""
    args = _parser().parse_intermixed_args(argv)
    registry = Registry.load()
    registry.warn_failures()
    path = find_record(args.run)
    record, plan = load_run(path, registry, args.overrides)
    policy, source = choose_policy(record, args.trial)
    plan.record = "trials.mcap"
    out_dir = Path(args.out) if args.out else path.parent / "play" / time.strftime("%Y-%m-%d_%H-%M-%S")
    if args.export:
        check_new_file(Path(args.export), args.force, "--export")
    if args.repeat:
        check_new_folder(out_dir, "--out")
    operator = operator_for(plan.settings, plan.choices["robot"].info.cls) if args.repeat else Operator()
    run = Run(plan, out_dir, progress=console.print_progress if plan.live else None, operator=operator, asks=False)
    if args.export:
        export_table(run, policy, Path(args.export))
        console.say(export_line(run, policy, source, args.export))
    if not args.repeat:
        return 0
    # Ctrl-C (SIGTERM, SIGHUP) as in a run: once, the repetition in flight finishes and is recorded;
    # twice, it is abandoned and the robot told to rest now
    with locked(out_dir, command_line()), interrupts(operator):   # refused before it wrote anything: no folder
        try:
            played = run.play(policy, args.repeat, {"source": str(path), "policy_of": source})
        except KeyboardInterrupt:
            return _abandoned(run, operator)
    console.say(summary_line(played, source, plan))
    console.say(f"record: {run.record_path}")
    if operator.stop is not None and operator.stop.exit_code:
        console.say(f"gaitlab: stopped by {operator.stop.why} after {len(played)} of {args.repeat} repetitions; "
                    f"they are in {run.record_path}", sys.stderr)
        return operator.stop.exit_code
    if operator.stop is not None and operator.stop.why == INPUT_ENDED and len(played) < args.repeat:
        # nobody answered the console (stdin closed, or at its end): the play did not do what it was
        # asked, though nothing went wrong with the robot
        console.say(f"gaitlab: error: stopped ({INPUT_ENDED}) after {len(played)} of {args.repeat} repetitions "
                    f"(in {run.record_path}): the console asks before each one; play from a terminal that "
                    f"answers it, or give operator=off when nobody needs to reset the robot", sys.stderr)
        return 2
    return 0 if measured_any(played) else 2


def _abandoned(run: Run, operator: Operator) -> int:
    """A second signal stopped the play at once: say where the repetitions are (a play has no
    resume), with the first signal's exit code."""
    why = operator.stop.why if operator.stop else "Ctrl-C"
    console.say(f"gaitlab: stopped by {why}; the repetition in flight was abandoned and the robot told to rest; "
                f"every repetition played is in {run.record_path}", sys.stderr)
    return operator.stop.exit_code if operator.stop and operator.stop.exit_code else SIGNAL_EXIT[signal.SIGINT]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gaitlab play", description="Play a run's gait again on any robot.")
    parser.add_argument("run", help="the run's folder (or its trials.mcap)")
    parser.add_argument("overrides", nargs="*", help="key=value or kind=NAME, e.g. robot=serial robot.port=...")
    parser.add_argument("--trial", type=_count, default=None,
                        help="play trial K's policy (K from 1, as the live lines number trials) instead of the "
                             "recommendation")
    parser.add_argument("--repeat", type=_count, default=5, help="repetitions on the robot (0: none)")
    parser.add_argument("--export", default="", help="write one cycle of the joint table the robot would play to FILE (.csv or "
                             ".json): rounded to its resolution, clipped to its joint limits (limits=clip)")
    parser.add_argument("--force", action="store_true", help="let --export replace an existing file")
    parser.add_argument("--out", default="", help="folder of the play record (default RUN/play/DATE_TIME)")
    return parser


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is negative; give 0 or more")
    return value


def choose_policy(record: Record, trial: int | None) -> tuple[np.ndarray, str]:
    """The policy to play and where it came from: trial K, the recommendation, or the best trial."""
    if trial is not None:
        found = [t.event for t in record.trials if t.event.number == trial]
        if not found:
            last = record.trials[-1].event.number if record.trials else 0
            raise ConfigError(f"--trial {trial} is not in the record; it holds trials 1 to {last}")
        return np.asarray(found[0].policy, dtype=float), f"trial {trial}"
    if record.recommendation is not None:
        return np.asarray(record.recommendation.policy, dtype=float), "the recommendation"
    best = best_told([t.event for t in record.trials])
    if best is None:
        raise ConfigError("the record holds no trial told as measured, so there is no gait to play; "
                          "give --trial K")
    console.say(f"gaitlab: the run has no recommendation (it was cut off); playing its best trial, #{best.number}",
                sys.stderr)
    return np.asarray(best.policy, dtype=float), f"trial {best.number} (best observed)"


def check_new_file(path: Path, force: bool, option: str) -> None:
    """``path`` can be written as a new file (or replaced with ``force``), else a one-line error."""
    if path.is_dir():
        raise ConfigError(f"{option} {path} is a folder; give a file name")
    if path.exists() and not force:
        raise ConfigError(f"{option} {path} exists; give another file name, or --force to replace it")
    if not path.parent.is_dir():
        raise ConfigError(f"{option} {path}: the folder {path.parent} does not exist")


def check_new_folder(folder: Path, option: str) -> None:
    """``folder`` is a new folder (or an empty one) for a record, else a one-line error."""
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"{option} {folder} is a file; give a folder for the play record")
    if folder.is_dir() and any(folder.iterdir()):
        raise ConfigError(f"{option} {folder} already holds files; give a new folder so no record is overwritten")


def export_table(run: Run, policy: np.ndarray, path: Path) -> None:
    """One cycle of the joint table the robot would play, as CSV (a row per step) or JSON: the
    trial pipeline's own table (rounded to the robot's resolution, clipped to its joint limits
    under ``limits=clip``), so the file holds what a repetition sends, not the gait's raw angles."""
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".json"):
        raise ConfigError(f"--export {path}: give a file ending in .csv or .json")
    try:
        table = run.executor.table_to_play(policy)
    except ConfigError as refused:   # limits=refuse: there is no table to export
        raise ConfigError(f"--export {path}: {refused}") from None
    period = run.plan.protocol.step_period_s
    try:
        if suffix == ".json":
            path.write_text(json.dumps(_table_json(run, policy, table, period), indent=1) + "\n")
        else:
            _write_csv(path, table, period)
    except OSError as exc:
        raise ConfigError(f"--export {path}: cannot write it ({exc.strerror})") from None


def export_line(run: Run, policy: np.ndarray, source: str, path: str) -> str:
    """What was exported: whose table, for which robot, and where the limits changed it."""
    robot = run.plan.choices["robot"].info.name
    clipped = run.executor.clipped(policy)
    changed = f" ({'; '.join(clipped)})" if clipped else ""
    return f"joint table of {source} as robot {robot} would play it{changed}: {path}"


def _write_csv(path: Path, table: Any, period: float) -> None:
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["step", "t_s", *(f"{j}_deg" for j in table.joints)])
        for i, row in enumerate(table.angles):
            writer.writerow([i, f"{i * period:.6g}", *(f"{a:.4f}" for a in row)])


def _table_json(run: Run, policy: np.ndarray, table: Any, period: float) -> dict[str, Any]:
    return {"gait": run.gait.name, "policy": policy.tolist(), "physical": run.executor.physical(policy),
            "steps": table.steps, "step_period_s": period, "joints": list(table.joints),
            "angles_deg": np.round(table.angles, 4).tolist(), "resolution_deg": run.robot.resolution_deg,
            "limits": run.plan.settings.limits, "clipped": run.executor.clipped(policy)}


def summary_line(played: list[Measured], source: str, plan: RunPlan) -> str:
    """How many repetitions were measured, the mean and spread of the ok ones' fitness (of the
    flagged ones when none is ok, and said so), or why none was measured."""
    robot = plan.choices["robot"].info.name
    measured = [m.event for m in played if m.event.measured]
    others = [m.event for m in played if m.event.outcome is not Outcome.OK]
    tail = f"; {len(others)} not ok ({others[0].outcome.value}: {others[0].reason})" if others else ""
    if not measured:
        return f"gaitlab: {source} was not played on robot {robot}{tail}"
    ok = np.array([e.fitness for e in measured if e.outcome is Outcome.OK])
    which = "fitness" if len(ok) else "fitness of the flagged ones"
    values = ok if len(ok) else np.array([e.fitness for e in measured])
    spread = float(values.std(ddof=1)) if len(values) > 1 else 0.0
    return (f"gaitlab: {source} played {len(measured)} times on robot {robot}: {which} mean {values.mean():.1f}, "
            f"sd {spread:.1f} (min {values.min():.1f}, max {values.max():.1f}){tail}")


def measured_any(played: list[Measured]) -> bool:
    """Whether any repetition was measured (a flagged one was: the robot played it)."""
    return any(m.event.measured for m in played)
