"""The framework's own cost per trial, next to the physics it wraps.

Runs whole gaitlab runs (real composition, real recording to MCAP) on the built-in simulator
and, interleaved with them, the bare physics of the same trials: a fresh robot of the same
config running the same joint tables with the same trial indices (so the same seeded noise),
with nothing else. Overhead = run wall time - bare physics wall time, per trial: asking,
rendering, scoring, the exploit check, recording, telling, and the record's start and finish.

The machine is shared, so each row is measured ``--repeats`` times in alternation and reports
the minimum (the least disturbed) and the median of each; compare ratios within one table.
A second table splits the overhead of one instrumented run by phase.

    python benchmarks/overhead.py [--trials 60] [--repeats 7] [--optimiser random hillclimb]

Target: overhead under 5% of a simulated trial.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any, Callable

from hydra import compose, initialize_config_module

from gaitlab import composition, recording, runner
from gaitlab.contracts import JointTable
from gaitlab.registry import Registry


def _plan(registry: Registry, overrides: list[str], trials: int) -> runner.RunPlan:
    with initialize_config_module(config_module=composition.CONFIG_MODULE, version_base=None):
        cfg = compose(config_name=composition.CONFIG_NAME, overrides=[*overrides, f"budget={trials}", "live=false"])
    return runner.plan(cfg, registry)


def _wrap(owner: Any, name: str, before: Callable[..., None] | None = None,
          bucket: list[float] | None = None) -> None:
    method = getattr(owner, name)

    def wrapper(*args, **kwargs):
        if before:
            before(*args, **kwargs)
        t0 = time.perf_counter()
        try:
            return method(*args, **kwargs)
        finally:
            if bucket is not None:
                bucket.append(time.perf_counter() - t0)
    setattr(owner, name, wrapper)


def full_run(plan: runner.RunPlan) -> tuple[float, list[tuple[JointTable, int]]]:
    """Wall seconds of a whole run, and the (table, trial index) of each trial it ran."""
    trials: list[tuple[JointTable, int]] = []
    with tempfile.TemporaryDirectory() as folder:
        run = runner.Run(plan, Path(folder))
        _wrap(run.robot, "run_trial", before=lambda table, protocol, index: trials.append((table, index)))
        t0 = time.perf_counter()
        run.execute()
        return time.perf_counter() - t0, trials


def bare_physics(plan: runner.RunPlan, trials: list[tuple[JointTable, int]]) -> float:
    """Wall seconds of the same trials on a fresh robot of the same config: run_trial + rest only."""
    run = runner.Run(plan, Path(tempfile.gettempdir()))  # builds the plugins; nothing is recorded
    robot, protocol = run.robot, plan.protocol
    robot.connect()
    robot.rest(0.0)
    t0 = time.perf_counter()
    for table, index in trials:
        robot.run_trial(table, protocol, index)
        robot.rest(protocol.rest_s)
    elapsed = time.perf_counter() - t0
    robot.close()
    return elapsed


def phases(plan: runner.RunPlan) -> dict[str, float]:
    """Seconds per trial of each phase of one instrumented run (the rest of the loop is 'other')."""
    buckets: dict[str, list[float]] = defaultdict(list)
    write = recording.Recorder.write
    with tempfile.TemporaryDirectory() as folder:
        run = runner.Run(plan, Path(folder))
        for owner, name, key in ((run.robot, "run_trial", "physics"), (run.robot, "rest", "physics"),
                                 (run.optimiser, "ask", "ask + tell"), (run.optimiser, "tell", "ask + tell"),
                                 (run.gait, "render", "render"), (run.plugins.fitness, "score", "fitness"),
                                 (run.executor, "_classify", "exploit check"),
                                 (recording.Recorder, "write", "write to MCAP")):
            _wrap(owner, name, bucket=buckets[key])
        t0 = time.perf_counter()
        try:
            run.execute()
        finally:
            recording.Recorder.write = write
        total = time.perf_counter() - t0
    per = {key: sum(values) / plan.budget for key, values in buckets.items()}
    per["other (loop, record start/finish)"] = total / plan.budget - sum(per.values())
    return per


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--optimiser", nargs="+", default=["random", "hillclimb"])
    parser.add_argument("--gait", nargs="+", default=["interp4", "osc"])
    args = parser.parse_args()
    registry = Registry.load()
    composition.store_schemas(registry)
    print(f"{args.trials} trials a run, {args.repeats} alternating repeats; default protocol "
          f"(200 steps x 0.025 s x 3 cycles + 3 s rest = 18 s simulated)\n")
    print("| optimiser | gait | bare physics ms/trial (min, median) | gaitlab run ms/trial (min, median) "
          "| overhead ms/trial (min, median) | overhead % of physics (min, median) |")
    print("|---|---|---:|---:|---:|---:|")
    rows = []
    for optimiser in args.optimiser:
        for gait in args.gait:
            plan = _plan(registry, [f"optimiser={optimiser}", f"gait={gait}"], args.trials)
            runs, bares = [], []
            for _ in range(args.repeats):
                wall, trials = full_run(plan)
                runs.append(1e3 * wall / args.trials)
                bares.append(1e3 * bare_physics(plan, trials) / args.trials)
            best = (min(bares), min(runs))
            middle = (statistics.median(bares), statistics.median(runs))
            print(f"| {optimiser} | {gait} | {best[0]:.1f}, {middle[0]:.1f} | {best[1]:.1f}, {middle[1]:.1f} "
                  f"| {best[1] - best[0]:.2f}, {middle[1] - middle[0]:.2f} "
                  f"| {100 * (best[1] - best[0]) / best[0]:.1f}, {100 * (middle[1] - middle[0]) / middle[0]:.1f} |",
                  flush=True)
            rows.append(plan)
    print("\nWhere the time goes, one instrumented run per row (ms/trial; the timers add a little):\n")
    split = [phases(plan) for plan in rows]
    keys = [k for k in split[0] if k != "physics"]
    names = [f"{p.choices['optimiser'].info.name} {p.choices['gait'].info.name}" for p in rows]
    print("| phase | " + " | ".join(names) + " |")
    print("|---|" + "---:|" * len(names))
    for key in ["physics", *keys]:
        print(f"| {key} | " + " | ".join(f"{1e3 * s.get(key, 0.0):.3f}" for s in split) + " |")


if __name__ == "__main__":
    main()
