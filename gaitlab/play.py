"""``gaitlab play RUN``: play a run's recommended gait (or one of its trials) again, on any robot.

    gaitlab play outputs/DATE/TIME                          # the recommendation, 5 times, same robot
    gaitlab play RUN --trial 37 --repeat 10 robot=serial robot.port=/dev/ttyUSB0
    gaitlab play RUN --export gait.csv --repeat 0           # the joint table only, no robot

The gait, fitness and protocol are the run's own (from its record); overrides change them or the
robot. Each repetition is a recorded trial (``RUN/play/DATE-TIME/trials.mcap``), numbered from 0,
so a simulator's per-trial noise differs between repetitions; the summary is their mean and
spread. The exported table is one cycle: a row per step, a column per joint, in degrees.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab import runner
from gaitlab.errors import ConfigError
from gaitlab.recording import Record
from gaitlab.registry import Registry
from gaitlab.resume import find_record, load_run


def main(argv: list[str]) -> int:
    """The ``gaitlab play`` command."""
    args = _parser().parse_intermixed_args(argv)
    registry = Registry.load()
    registry.warn_failures()
    path = find_record(args.run)
    record, plan = load_run(path, registry, args.overrides)
    policy, source = choose_policy(record, args.trial)
    out_dir = Path(args.out) if args.out else path.parent / "play" / time.strftime("%Y-%m-%d_%H-%M-%S")
    plan.record = "trials.mcap"
    run = runner.Run(plan, out_dir, progress=_line)
    if args.export:
        export_table(run, policy, Path(args.export))
        print(f"joint table of {source}: {args.export}")
    if args.repeat:
        results = run.play(policy, args.repeat, {"source": str(path), "policy_of": source})
        print(summary_line(results, source, plan), flush=True)
        print(f"record: {run.record_path}")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gaitlab play", description="Play a run's gait again on any robot.")
    parser.add_argument("run", help="the run's folder (or its trials.mcap)")
    parser.add_argument("overrides", nargs="*", help="key=value or kind=NAME, e.g. robot=serial robot.port=...")
    parser.add_argument("--trial", type=int, default=None, help="play trial K's policy instead of the recommendation")
    parser.add_argument("--repeat", type=_count, default=5, help="repetitions on the robot (0: none)")
    parser.add_argument("--export", default="", help="write the joint table to FILE (.csv or .json)")
    parser.add_argument("--out", default="", help="folder of the play record (default RUN/play/DATE_TIME)")
    return parser


def _count(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} is negative; give 0 or more")
    return value


def choose_policy(record: Record, trial: int | None) -> tuple[np.ndarray, str]:
    """The policy to play and where it came from: trial K, the recommendation, or the best trial."""
    if trial is not None:
        found = [t for t in record.trials if t.record.index == trial]
        if not found:
            last = record.trials[-1].record.index if record.trials else -1
            raise ConfigError(f"--trial {trial} is not in the record; it holds trials 0 to {last}")
        return np.asarray(found[0].record.policy, dtype=float), f"trial {trial}"
    if record.recommendation is not None:
        return np.asarray(record.recommendation["policy"], dtype=float), "the recommendation"
    if not record.trials:
        raise ConfigError("the record holds no finished trial, so there is no gait to play")
    best = max(record.trials, key=lambda t: t.record.fitness).record
    print(f"gaitlab: the run has no recommendation (it was cut off); playing its best trial, #{best.index}",
          file=sys.stderr)
    return np.asarray(best.policy, dtype=float), f"trial {best.index} (best observed)"


def export_table(run: runner.Run, policy: np.ndarray, path: Path) -> None:
    """One cycle of the gait's joint table as CSV (a row per step) or JSON."""
    steps, period = run.plan.protocol.steps, run.plan.protocol.step_period_s
    table = run.gait.render(policy, steps)
    if path.suffix.lower() == ".json":
        path.write_text(json.dumps(_table_json(run, policy, table, period), indent=1) + "\n")
    elif path.suffix.lower() == ".csv":
        with open(path, "w", newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow(["step", "t_s", *(f"{j}_deg" for j in table.joints)])
            for i, row in enumerate(table.angles):
                writer.writerow([i, f"{i * period:.6g}", *(f"{a:.4f}" for a in row)])
    else:
        raise ConfigError(f"--export {path}: give a file ending in .csv or .json")


def _table_json(run: runner.Run, policy: np.ndarray, table: Any, period: float) -> dict[str, Any]:
    return {"gait": run.gait.name, "policy": policy.tolist(), "physical": run.physical(policy),
            "steps": table.steps, "step_period_s": period, "joints": list(table.joints),
            "angles_deg": np.round(table.angles, 4).tolist()}


def _line(run: runner.Run, result: runner.TrialResult) -> None:
    print(f"repeat {result.record.index + 1}  fitness {result.score.value:10.1f}", flush=True)


def summary_line(results: list[runner.TrialResult], source: str, plan: runner.RunPlan) -> str:
    """Mean and spread of the repetitions' fitness."""
    values = np.array([r.score.value for r in results])
    spread = float(values.std(ddof=1)) if len(values) > 1 else 0.0
    robot = plan.choices["robot"].info.name
    return (f"gaitlab: {source} played {len(values)} times on robot {robot}: fitness mean {values.mean():.1f}, "
            f"sd {spread:.1f} (min {values.min():.1f}, max {values.max():.1f})")
