"""The framework's own cost per trial, next to the physics it wraps.

Runs whole gaitlab runs (real composition, real recording to MCAP) on the built-in simulator and
splits each trial's wall time into the robot's share (run_trial + rest: the physics) and the
rest: asking, rendering the table, scoring, telling, recording. Prints a Markdown table.

    python benchmarks/overhead.py [--trials 30] [--optimiser random hillclimb]

Target: overhead under 5% of a simulated trial.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from hydra import compose, initialize_config_module

from gaitlab import composition, runner
from gaitlab.registry import Registry


def timed(method, bucket: list[float]):
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return method(*args, **kwargs)
        finally:
            bucket.append(time.perf_counter() - t0)
    return wrapper


def measure(registry: Registry, overrides: list[str], trials: int) -> dict[str, float]:
    with initialize_config_module(config_module=composition.CONFIG_MODULE, version_base=None):
        cfg = compose(config_name=composition.CONFIG_NAME, overrides=[*overrides, f"budget={trials}", "live=false"])
    with tempfile.TemporaryDirectory() as folder:
        run = runner.Run(runner.plan(cfg, registry), Path(folder))
        physics: list[float] = []
        run.robot.run_trial = timed(run.robot.run_trial, physics)
        run.robot.rest = timed(run.robot.rest, physics)
        t0 = time.perf_counter()
        run.execute()
        total = time.perf_counter() - t0
    sim_s = trials * run.plan.protocol.trial_s
    robot_s = sum(physics)
    return {"trial_ms": 1e3 * total / trials, "physics_ms": 1e3 * robot_s / trials,
            "overhead_ms": 1e3 * (total - robot_s) / trials, "overhead_pct": 100 * (total - robot_s) / robot_s,
            "realtime_x": sim_s / robot_s}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--optimiser", nargs="+", default=["random", "hillclimb"])
    parser.add_argument("--gait", nargs="+", default=["interp4", "osc"])
    args = parser.parse_args()
    registry = Registry.load()
    composition.store_schemas(registry)
    print(f"{args.trials} trials a row, default protocol (200 steps x 0.025 s x 3 cycles + 3 s rest = 18 s)\n")
    print("| optimiser | gait | wall ms/trial | physics ms/trial | overhead ms/trial | overhead % | physics x real time |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for optimiser in args.optimiser:
        for gait in args.gait:
            m = measure(registry, [f"optimiser={optimiser}", f"gait={gait}"], args.trials)
            print(f"| {optimiser} | {gait} | {m['trial_ms']:.1f} | {m['physics_ms']:.1f} | {m['overhead_ms']:.2f} "
                  f"| {m['overhead_pct']:.1f} | {m['realtime_x']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
